"""skinlod inside Blender: Blender's meshes, armatures and actions as skinlod's arrays, and back.

- :mod:`skinlod.blender.asset` (numpy only, no Blender): the arrays read from Blender -> a skinlod
  :class:`~skinlod.io.Asset`, so the whole-file pipeline (seams, attributes, pose specs, importance)
  runs on Blender data unchanged; the add-on's settings as :func:`~skinlod.pipeline.simplify_asset`
  arguments.
- :mod:`skinlod.blender.scene` (imports ``bpy``): reads objects into those arrays through
  ``foreach_get`` and writes ``<object>_LODi`` objects bound to the same armature.
- :mod:`skinlod.blender.lods` (imports ``bpy``): read, simplify, write, the steps of the add-on's operator.
- :mod:`skinlod.blender.fbx` (imports ``bpy``): FBX files in the command line, through Blender.

Only the last three need Blender's Python module (``pip install 'skinlod[blender]'``, Python 3.11); this
package's ``__init__`` imports neither, so ``skinlod.blender.asset`` works without Blender.
"""

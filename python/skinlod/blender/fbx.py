"""FBX files through Blender (imports ``bpy``): what ``skinlod simplify/lod in.fbx -o out.fbx`` run.

The file is imported into an empty Blender scene, every armature-deformed mesh gets its levels
(:mod:`skinlod.blender.lods`, each mesh its own share of the budget), and the armature, the levels and
the file's other objects are exported again with their actions. Blender's own helper objects (bone
custom shapes) are left out, and so are the leaf bones Blender's exporter would add.
"""
from __future__ import annotations

import contextlib
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import bpy

from skinlod.errors import InputError, SkinlodError

from .asset import LodSettings
from .lods import LodJob, Progress, unity_name
from .scene import deformed_meshes

# Export options shared by every file: actions baked per armature, no extra "_end" leaf bones.
EXPORT_OPTIONS = dict(use_selection=True, object_types={"ARMATURE", "MESH", "EMPTY"}, add_leaf_bones=False,
                      bake_anim=True, bake_anim_use_all_actions=True, bake_anim_use_nla_strips=False,
                      bake_anim_force_startend_keying=True, path_mode="AUTO")


@contextlib.contextmanager
def _quiet():
    """Blender's importers and exporters print to stdout and, on failure, a traceback to stderr (from Python
    and from C): not on ours. stderr goes to a file in memory (memfd: a full disk cannot fail it); the
    error reaches the caller as the RuntimeError Blender raises."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    sink = os.memfd_create("skinlod-blender-stderr")
    try:
        with open(os.devnull, "w") as null, contextlib.redirect_stdout(null):
            os.dup2(null.fileno(), 1)
            os.dup2(sink, 2)
            yield
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, sink):
            os.close(fd)


def _reason(exc: RuntimeError) -> str:
    """The last line of Blender's error text (e.g. ``OSError: [Errno 28] No space left on device``)."""
    lines = [line.strip() for line in str(exc).strip().splitlines()
             if line.strip() and not line.strip().startswith("Location:")]  # where in bpy's own code
    return lines[-1] if lines else "unknown error"


@dataclass
class FbxRun:
    """What an FBX run made: per level (LOD0 first when asked) the triangles over the simplified meshes."""

    outputs: list[Path]
    triangles: list[int]
    targets: list[int]
    jobs: list[LodJob]
    report: list[str] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)


def import_fbx(path: Path) -> None:
    """An empty scene holding the FBX file's objects; InputError if Blender cannot read it."""
    try:
        with _quiet():
            bpy.ops.wm.read_factory_settings(use_empty=True)
            result = bpy.ops.import_scene.fbx(filepath=str(path))
    except RuntimeError as exc:  # Blender reports importer errors as RuntimeError with its own text
        raise InputError(f"{path}: Blender could not import it as FBX ({_reason(exc)})") from None
    if "FINISHED" not in result:
        raise InputError(f"{path}: Blender could not import it as FBX")


def helper_objects(scene) -> set:
    """Objects that are Blender's helpers, not content: bone custom shapes of any armature."""
    shapes = set()
    for obj in scene.objects:
        if obj.type == "ARMATURE" and obj.pose is not None:
            shapes.update(b.custom_shape for b in obj.pose.bones if b.custom_shape is not None)
    return shapes


def undo_take_prefixes(scene) -> None:
    """Action names as they were before the FBX round trip: Blender's exporter names each take
    ``<object>|<action>`` and its importer each action ``<object>|<take>``, so without this every pass
    through skinlod would add two ``Armature|`` prefixes (the re-imported names would not match)."""
    prefixes = [f"{o.name}|" for o in scene.objects if o.type == "ARMATURE"]
    for action in bpy.data.actions:
        for _ in range(2):
            prefix = next((p for p in prefixes if action.name.startswith(p) and len(action.name) > len(p)), None)
            if prefix is not None:
                action.name = action.name[len(prefix):]


def export_fbx(path: Path, objects: Sequence) -> None:
    for obj in bpy.context.scene.objects:
        obj.select_set(False)
    for obj in objects:
        obj.hide_set(False)
        obj.select_set(True)
    path.parent.mkdir(parents=True, exist_ok=True)
    # Written next to the target and renamed over it: a failed export (a full disk) leaves no truncated
    # file under the output's name. The name ends in .fbx, which the exporter would otherwise append.
    temporary = path.with_name(f".{path.name[:64]}.{os.urandom(8).hex()}.tmp.fbx")
    try:
        with _quiet():
            bpy.ops.export_scene.fbx(filepath=str(temporary), **EXPORT_OPTIONS)
        os.replace(temporary, path)
    except RuntimeError as exc:
        raise SkinlodError(f"{path}: Blender's FBX exporter failed ({_reason(exc)})") from None
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temporary)


def _shares(levels: Sequence[float | int], faces: Sequence[int]) -> list[list[float | int]]:
    """Per mesh, its levels: a ratio is every mesh's ratio, a triangle count is split by triangles."""
    total = max(sum(faces), 1)
    return [[lv if isinstance(lv, float) else max(int(round(lv * f / total)), 1) for lv in levels] for f in faces]


def lod_fbx(input_path: Path, outputs: Sequence[Path], levels: Sequence[float | int], settings: LodSettings,
            layout: str = "files", naming: Callable[[str, int], str] = unity_name,
            progress: Progress | None = None) -> FbxRun:
    """Simplify an FBX file: level i of ``levels`` (ratios in (0, 1] or triangle counts; a leading 1.0 is
    LOD0, the input with the influence cap) goes to ``outputs[i]`` (``layout="files"``, each mesh under
    its own name), or all levels to ``outputs[0]`` as ``naming(mesh, i)`` siblings (``"single"``:
    Unity's ``_LOD0.._LODn`` groups)."""
    input_path, outputs = Path(input_path), [Path(p) for p in outputs]
    import_fbx(input_path)
    scene = bpy.context.scene
    sources = deformed_meshes(list(scene.objects))
    if not sources:
        raise InputError(f"{input_path}: no mesh deformed by an armature in the file")
    helpers = helper_objects(scene)
    others = [o for o in scene.objects if o not in sources and o not in helpers and o.type in ("ARMATURE", "MESH", "EMPTY")]
    first = 0 if levels and levels[0] == 1.0 else 1
    jobs = []
    for obj in sources:
        job_settings = LodSettings(**{**settings.__dict__, "levels": list(levels)})
        jobs.append(LodJob.read(obj, job_settings, scene, progress))
    faces = [len(j.asset.meshes[0].faces) for j in jobs]
    for job, share in zip(jobs, _shares(list(levels), faces)):
        job.settings.levels = share
        job.simplify(progress, evaluate=False)
        job.write(scene, collection_name="skinlod LODs", naming=lambda base, i: naming(base, i - 1 + first))
    run = FbxRun(outputs=outputs, triangles=[sum(t) for t in zip(*[j.triangles for j in jobs])],
                 targets=[sum(t) for t in zip(*[j.targets for j in jobs])], jobs=jobs)
    run.report = [line for j in jobs for line in j.report]
    level_objects = [[bpy.data.objects[j.lod_names[i]] for j in jobs] for i in range(len(levels))]
    undo_take_prefixes(scene)
    if layout == "single":
        export_fbx(outputs[0], others + [o for row in level_objects for o in row])
        return run
    names = {obj.name: obj for obj in sources}
    for name, obj in names.items():  # the sources step aside so that each level takes their names
        obj.name = f"{name} (source)"
    for path, row in zip(outputs, level_objects):
        taken = {}
        for job, obj in zip(jobs, row):
            taken[obj] = obj.name
            obj.name = job.object_name
        export_fbx(path, others + row)
        for obj, old in taken.items():
            obj.name = old
    return run

"""Whether Blender's Python module is there, and FBX files through it for any caller (no ``bpy`` import here).

``bpy`` is optional and heavy (hundreds of MB, seconds to import), so this module only looks for it
(``importlib.util.find_spec``) and loads :mod:`skinlod.blender.fbx` when an FBX file is actually given;
without it, :func:`fbx_lods` raises one InputError saying what to install. :func:`fbx_lods` is the entry
point for the command line and for other commands (``batch``).
"""
from __future__ import annotations

import importlib
import importlib.util
import sys
from pathlib import Path
from typing import Callable, Sequence

from skinlod.errors import InputError

from .asset import LodSettings

FBX_SUFFIX = ".fbx"
INSTALL_HINT = ("FBX files are read and written through Blender's Python module, which is not installed: "
                "pip install 'skinlod[blender]' (needs Python 3.11)")


def is_fbx(path: Path) -> bool:
    return Path(path).suffix.lower() == FBX_SUFFIX


def blender_available() -> bool:
    return importlib.util.find_spec("bpy") is not None and sys.version_info[:2] == (3, 11)


def fbx_lods(input_path: Path, outputs: Sequence[Path], levels: Sequence[float | int], *,
             layout: str = "files", naming: Callable[[str, int], str] | None = None, max_influences: int | None = 4,
             poses: str = "auto", method: str = "skinlod", seams: bool = True, crease_angle: float | None = None,
             importance: dict[str, float] | None = None, normals: str = "recompute", progress=None):
    """LODs of an FBX file (see :func:`skinlod.blender.fbx.lod_fbx`); InputError without Blender.

    ``levels``: ratios in (0, 1] or triangle counts, a leading 1.0 meaning LOD0 (the input with the
    influence cap); ``naming(mesh_name, level)`` names the levels of ``layout="single"`` (default
    Unity's ``<mesh>_LOD<i>``). Returns the :class:`~skinlod.blender.fbx.FbxRun`."""
    if not blender_available():
        raise InputError(INSTALL_HINT)
    blender_fbx = importlib.import_module("skinlod.blender.fbx")  # the optional bpy, loaded when used
    settings = LodSettings(levels=list(levels), max_influences=max_influences, poses=poses,
                           importance=dict(importance or {}), seams=seams, crease_angle=crease_angle,
                           normals=normals, method=method)
    kwargs = {} if naming is None else {"naming": naming}
    return blender_fbx.lod_fbx(Path(input_path), [Path(p) for p in outputs], list(levels), settings, layout=layout,
                               progress=progress, **kwargs)

"""skinlod: levels of detail for skinned characters (Landreneau & Schaefer 2009).

    import skinlod
    lod = skinlod.simplify(vertices, faces, joints, weights, poses, ratio=0.1)

The compiled core lives in ``skinlod._core``; the pure-Python parts (``skinlod.io``,
``skinlod.poses``) import without it, so attributes are resolved on first use.
"""
from __future__ import annotations

import importlib

from skinlod._version import __version__

_LAZY = {
    "simplify": "skinlod.api",
    "SimplifyResult": "skinlod.api",
    "Level": "skinlod.api",
    "SkinlodError": "skinlod.errors",
    "set_threads": "skinlod.threads",
    "get_threads": "skinlod.threads",
    "InputError": "skinlod.errors",
}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'skinlod' has no attribute {name!r}")


__all__ = sorted(_LAZY)

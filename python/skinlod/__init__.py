"""skinlod: levels of detail for skinned characters (Landreneau & Schaefer 2009).

    import skinlod
    chain = skinlod.lod("hero.glb", ratios=[0.5, 0.25, 0.1])   # LOD0 (the input) .. LOD3
    chain.save("out/hero.glb")                                  # out/hero_LOD0.glb .. _LOD3.glb

    result = skinlod.simplify(vertices, faces, joints, weights, poses, ratio=0.1)   # your own arrays

The options come in four groups, with the command line's names: :class:`Sampling`, :class:`Seams`,
:class:`Skinning`, :class:`Limits`. Every error skinlod raises on purpose is a :class:`SkinlodError`;
a wrong argument is an :class:`ArgumentError` naming it.

The compiled core lives in ``skinlod._core``; the pure-Python parts (``skinlod.io``,
``skinlod.poses``) import without it, so attributes are resolved on first use.
"""
from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from skinlod._version import __version__

if TYPE_CHECKING:  # what the lazy attributes are, for type checkers and editors
    from skinlod.api import Level as Level, SimplifyResult as SimplifyResult
    from skinlod.arrays import simplify as simplify
    from skinlod.chain import LodChain as LodChain, lod as lod
    from skinlod.errors import ArgumentError as ArgumentError, InputError as InputError, SkinlodError as SkinlodError
    from skinlod.options import Limits as Limits, Sampling as Sampling, Seams as Seams, Skinning as Skinning
    from skinlod.threads import get_threads as get_threads, set_threads as set_threads

_LAZY = {
    "lod": "skinlod.chain",
    "LodChain": "skinlod.chain",
    "Sampling": "skinlod.options",
    "Seams": "skinlod.options",
    "Skinning": "skinlod.options",
    "Limits": "skinlod.options",
    "simplify": "skinlod.arrays",
    "SimplifyResult": "skinlod.api",
    "Level": "skinlod.api",
    "SkinlodError": "skinlod.errors",
    "InputError": "skinlod.errors",
    "ArgumentError": "skinlod.errors",
    "set_threads": "skinlod.threads",
    "get_threads": "skinlod.threads",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'skinlod' has no attribute {name!r}")


__all__ = sorted([*_LAZY, "__version__"])

"""The arguments of :func:`skinlod.pipeline.simplify_asset`, checked before any work: one
:class:`skinlod.ArgumentError` naming the argument and what it takes, never a raw Python error."""
from __future__ import annotations

import difflib
import inspect
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from skinlod.api import simplify
from skinlod.errors import ArgumentError
from skinlod.io import Asset

# Keywords simplify_asset passes on to skinlod.api.simplify for every mesh (the rest it sets itself).
SET_PER_MESH = ("target_faces", "ratio", "levels", "method", "max_influences", "progress", "corner_groups",
                "corner_attributes", "attribute_weights", "wall_groups", "vertex_importance", "locked",
                "joint_parents", "joint_budgets", "removable_joints", "remove_joints", "joint_removal", "joint_target",
                "joint_probe_poses", "joint_probe_frames")
PASSED_ON = tuple(name for name, p in inspect.signature(simplify).parameters.items()
                  if p.kind is inspect.Parameter.KEYWORD_ONLY and name not in SET_PER_MESH)


def check_run_arguments(asset: Any, ratios: Any, options: Mapping[str, Any], own: Sequence[str]) -> None:
    """``asset`` an Asset, ``ratios`` a list of levels, every extra keyword one the core takes.
    ``own``: simplify_asset's own keyword names (for the message)."""
    if not isinstance(asset, Asset):
        hint = (f"; for a file, skinlod.lod({str(asset)!r}, ratios=[...]) reads it, or "
                f"skinlod.io.read_gltf({str(asset)!r}) gives the Asset") if isinstance(asset, str) else ""
        raise ArgumentError(f"asset must be a skinlod.io.Asset (from skinlod.io.read_gltf), got "
                            f"{type(asset).__name__} {asset!r}{hint}")
    if isinstance(ratios, (str, bytes)) or not isinstance(ratios, (Sequence, np.ndarray)) or len(ratios) == 0:
        raise ArgumentError(f"ratios must be a non-empty list of levels (ratios in (0, 1] or triangle counts), "
                            f"e.g. [1.0, 0.5, 0.25]; got {type(ratios).__name__} {ratios!r}")
    for item in ratios:
        if isinstance(item, (bool, np.bool_)) or not isinstance(item, (int, float, np.integer, np.floating)):
            raise ArgumentError(f"ratios must hold numbers (ratios in (0, 1] or triangle counts), got {item!r} "
                                f"in {list(ratios)!r}")
    for name in options:
        if name not in PASSED_ON:
            allowed = [*own, *PASSED_ON]
            close = difflib.get_close_matches(name, allowed, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ArgumentError(f"simplify_asset() got an unknown keyword {name!r}{hint}; it takes: "
                                f"{', '.join(allowed)}")

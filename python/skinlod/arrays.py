"""``skinlod.simplify``: your own arrays in, levels of detail out, with the option groups of the files' API.

    result = skinlod.simplify(vertices, faces, joints, weights, poses, levels=[0.5, 0.25, 0.1],
                              skinning=skinlod.Skinning(max_influences=4))
    for level in result.levels: level.vertices, level.faces, level.joints, level.weights

The groups' fields that make sense for bare arrays apply (``Skinning.max_influences``, ``max_joints``,
``joint_removal``; ``Seams.free_borders``, ``no_relax_seams``; ``Limits.max_memory``); the others name
things of a file (joint names, texture sets, pose specs) and are refused here with the array keyword
to use instead. The arrays of seams, attributes, importance and joint trees, and the expert tuning of
the core, are keywords of :func:`skinlod.api.simplify`, taken as they are.
"""
from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping, Sequence
from dataclasses import fields
from typing import Any

from skinlod.api import SimplifyResult
from skinlod.api import simplify as simplify_arrays
from skinlod.errors import ArgumentError

from .options import Limits, Seams, Skinning, option_group, unknown_keyword

__all__ = ["simplify", "ARRAY_KEYWORDS"]

# The keywords of skinlod.api.simplify a caller may pass through (everything but the arrays and levels).
ARRAY_KEYWORDS = tuple(name for name, p in inspect.signature(simplify_arrays).parameters.items()
                       if p.kind is inspect.Parameter.KEYWORD_ONLY
                       and name not in ("target_faces", "ratio", "levels", "method", "progress"))

# Fields of the groups that a bare-arrays run takes, and the api keyword each becomes.
_APPLIES = {"Skinning": {"max_influences": "max_influences", "max_joints": "joint_budgets",
                         "joint_removal": "joint_removal"},
            "Seams": {"free_borders": "keep_borders", "no_relax_seams": "relax_seams"},
            "Limits": {"max_memory": "max_memory"}}
# What to pass instead of a field that names things of a file.
_INSTEAD = {"importance": "vertex_importance=", "lock_joints": "locked=", "remove_joints": "remove_joints= (a mask)",
            "keep_joints": "removable_joints=", "importance_color": "vertex_importance=",
            "keep_seams": "corner_groups=", "hard_seams": "wall_groups=", "hard_creases": "wall_groups=", "ignore_seams": "no corner_groups",
            "crease_angle": "corner_groups=", "attributes": "corner_attributes=",
            "attribute_weight": "attribute_weights=", "normals": "(normals are the writer's: skinlod.lod)",
            "max_error": "max_error= (in quadric units)", "error_floor": "(files of several meshes only)",
            "strict": "(files only)", "allow_path": "(files only)"}


def _group_keywords(group: Skinning | Seams | Limits, n_levels: int) -> dict[str, Any]:
    name = type(group).__name__
    default = type(group)()
    out: dict[str, Any] = {}
    for f in fields(group):
        value = getattr(group, f.name)
        target = _APPLIES[name].get(f.name)
        if target is None:
            if value != getattr(default, f.name):
                raise ArgumentError(f"{name}.{f.name} is for files (skinlod.lod); skinlod.simplify takes "
                                    f"{_INSTEAD.get(f.name, 'no such option')}")
            continue
        if f.name == "max_joints":
            if value is None:
                continue
            values = list(value) if isinstance(value, Sequence) else [value]
            if len(values) not in (1, n_levels):
                raise ArgumentError(f"Skinning.max_joints needs one value or one per level ({n_levels}), "
                                    f"got {len(values)}")
            value = values * n_levels if len(values) == 1 else values
        elif f.name in ("free_borders", "no_relax_seams"):
            value = not value
        out[target] = value
    return out


def simplify(vertices: Any, faces: Any, joints: Any, weights: Any, poses: Any, *,
             ratio: float | None = None, target_faces: int | None = None,
             levels: Sequence[float | int] | None = None, method: str = "skinlod",
             skinning: Skinning | Mapping[str, Any] | None = None, seams: Seams | Mapping[str, Any] | None = None,
             limits: Limits | Mapping[str, Any] | None = None,
             progress: Callable[[int, int], None] | None = None, **keywords: Any) -> SimplifyResult:
    """Simplify a skinned mesh given as arrays so that it stays close to the original in the example poses.

    Parameters
    ----------
    vertices, faces
        (n, 3) float rest positions; (m, 3) int triangles.
    joints, weights
        (n, k) bone indices and skin weights of each vertex.
    poses
        (P, B, 4, 4) or (P, B, 3, 4) bone matrices of P example poses (glTF: a joint's global matrix
        times its inverse bind matrix).
    ratio, target_faces, levels
        Exactly one; ``levels`` (ratios in (0, 1] or face counts) gives every level from ONE
        decimation run.
    method
        ``"skinlod"`` or a baseline (``"static"``, ``"static-optimal"``, ``"mohr-gleicher"``, ``"decoro"``).
    skinning, seams, limits
        Option groups (see the module docstring for the fields that apply to arrays).
    progress
        ``progress(done, expected)`` collapses, every few thousand.
    **keywords
        The arrays and expert options of :func:`skinlod.api.simplify` (``corner_groups``,
        ``corner_attributes``, ``vertex_importance``, ``locked``, ``joint_parents``...), as they are.

    Returns
    -------
    SimplifyResult
        ``.levels``, largest first. Wrong arguments raise :class:`skinlod.errors.ArgumentError`,
        malformed arrays :class:`skinlod.errors.InputError`, naming them.
    """
    for name in keywords:
        if name not in ARRAY_KEYWORDS:
            raise unknown_keyword("skinlod.simplify()", name,
                                  ["ratio", "target_faces", "levels", "method", "skinning", "seams", "limits",
                                   "progress", *ARRAY_KEYWORDS])
    n_levels = len(levels) if isinstance(levels, Sequence) and not isinstance(levels, str) else 1
    grouped: dict[str, Any] = {}
    groups: list[tuple[str, Skinning | Seams | Limits]] = []
    if skinning is not None:
        groups.append(("skinning", option_group("skinning", skinning, Skinning)))
    if seams is not None:
        groups.append(("seams", option_group("seams", seams, Seams)))
    if limits is not None:
        groups.append(("limits", option_group("limits", limits, Limits)))
    for argument, group in groups:
        given = _group_keywords(group, n_levels)
        for key in given:
            if key in keywords:
                raise ArgumentError(f"{key} is given twice: as a keyword and through {argument}=")
        grouped.update(given)
    return simplify_arrays(vertices, faces, joints, weights, poses, ratio=ratio, target_faces=target_faces,
                           levels=levels, method=method, progress=progress, **grouped, **keywords)

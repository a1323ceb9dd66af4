"""Importance masks: where the artist wants more triangles kept (joints, painted colours) or none moved.

Owns the per-vertex factors that :func:`skinlod.simplify` takes as ``vertex_importance`` and ``locked``,
made from skeleton joints (:func:`joint_importance`, :func:`joint_weight`) or a vertex-colour channel
(:func:`color_importance`, :func:`parse_color_mask`).
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Sequence

import numpy as np

from skinlod.errors import InputError
from skinlod.io import Asset, SkinnedMesh


def _joint_bones(asset: Asset, mesh: SkinnedMesh, names: Sequence[str], descendants: bool) -> np.ndarray:
    """Bone indices of the skin's joints named in ``names`` (and the joints below them)."""
    skeleton = asset.skeletons[mesh.skin_index]
    known = {name: b for b, name in enumerate(skeleton.joint_names)}
    missing = [n for n in names if n not in known]
    if missing:
        raise InputError(f"{asset.path.name}: mesh {mesh.name!r} has no joint named {', '.join(map(repr, missing))} "
                         f"(joints: {', '.join(skeleton.joint_names[:12])}{', ...' if len(known) > 12 else ''})")
    bones = {known[n] for n in names}
    if descendants:
        parent = asset.node_graph.parent
        bone_of_node = {int(node): b for b, node in enumerate(skeleton.joint_nodes)}
        for node, b in bone_of_node.items():
            walk = node
            while walk >= 0:
                if bone_of_node.get(walk) in bones:
                    bones.add(b)
                    break
                walk = int(parent[walk])
    return np.array(sorted(bones), dtype=np.int64)


def joint_weight(asset: Asset, mesh: SkinnedMesh, names: Sequence[str], descendants: bool = True) -> np.ndarray:
    """(n,) the skin weight every vertex of ``mesh`` gives to the named joints (and, by default, every
    joint below them: "Head" takes the jaw and the eyes too). A vertex group from the skeleton."""
    if not mesh.is_skinned:
        raise InputError(f"mesh {mesh.name!r} is rigid: it has no joints to weight")
    bones = _joint_bones(asset, mesh, names, descendants)
    return np.where(np.isin(mesh.joints, bones), mesh.weights, 0.0).sum(axis=1)


def joint_importance(asset: Asset, mesh: SkinnedMesh, factors: dict[str, float], descendants: bool = True) -> np.ndarray:
    """(n,) ``vertex_importance`` for :func:`skinlod.simplify` from joints: 1 everywhere, blending to
    ``factor`` with the vertex's weight on that joint, e.g. ``{"Head": 8, "LeftHand": 4, "RightHand": 4}``."""
    importance = np.ones(len(mesh.vertices))
    for name, factor in factors.items():
        if not (np.isfinite(factor) and factor >= 0):
            raise InputError(f"importance of joint {name!r} must be a number >= 0, got {factor!r}")
        importance += (float(factor) - 1.0) * joint_weight(asset, mesh, [name], descendants)
    return np.maximum(importance, 0.0)


def color_importance(mesh: SkinnedMesh, attribute: str = "COLOR_0", channel: int = 0, scale: float = 9.0) -> np.ndarray:
    """(n,) ``vertex_importance`` from a vertex colour channel painted by the artist: 1 + scale x value
    (values in [0, 1]; a welded vertex takes the largest value of its wedges)."""
    table = mesh.wedge_attributes.get(attribute)
    if table is None:
        raise InputError(f"mesh {mesh.name!r} has no {attribute} attribute")
    if not 0 <= channel < table.shape[1]:
        raise InputError(f"{attribute} has {table.shape[1]} channels, not channel {channel}")
    value = np.zeros(len(mesh.vertices))
    np.maximum.at(value, mesh.wedge_vertex, np.nan_to_num(table[:, channel]))
    return 1.0 + float(scale) * np.clip(value, 0.0, 1.0)


COLOR_CHANNELS = {"r": 0, "g": 1, "b": 2, "a": 3}


def parse_color_mask(text: str) -> tuple[str, int, float]:
    """``"ATTR[:CHANNEL][=FACTOR]"`` -> (attribute, channel, scale) for :func:`color_importance`: channel
    r/g/b/a or 0-3 (default r), FACTOR > 0 the importance at full paint (default 10, scale FACTOR - 1;
    below 1 the painted region goes first)."""
    head, sep, factor_text = text.partition("=")
    name, _, channel_text = head.partition(":")
    if not name.startswith("COLOR_"):
        raise InputError(f"importance colour: expected ATTR[:CHANNEL][=FACTOR] with ATTR a COLOR_n attribute, got {text!r}")
    channel_text = channel_text.strip().lower() or "r"
    channel = COLOR_CHANNELS.get(channel_text)
    if channel is None and channel_text.isdigit() and int(channel_text) < 4:
        channel = int(channel_text)
    if channel is None:
        raise InputError(f"importance colour: channel must be r, g, b, a or 0-3, got {channel_text!r}")
    try:
        factor = float(factor_text) if sep else 10.0
    except ValueError:
        factor = float("nan")
    if not (np.isfinite(factor) and factor > 0.0):
        raise InputError(f"importance colour: FACTOR must be a number > 0, got {factor_text!r}")
    return name, channel, factor - 1.0


def checked_importance(importance) -> dict[str, float] | None:
    """``importance`` (None, or a mapping joint name -> factor >= 0) as a dict; InputError (a ValueError)
    naming the argument otherwise (e.g. the CLI's text ``"head=4"`` passed as is)."""
    if importance is None:
        return None
    if not isinstance(importance, Mapping):
        raise InputError(f"importance must be a mapping of joint name -> factor, e.g. {{'head': 4.0}}; "
                         f"got {type(importance).__name__} {str(importance)[:60]!r}")
    out = {}
    for name, factor in importance.items():
        try:
            value = float(factor)
        except (TypeError, ValueError):
            value = math.nan
        if not isinstance(name, str) or not math.isfinite(value) or value < 0:
            raise InputError(f"importance: expected joint name -> finite factor >= 0, got {name!r}: {factor!r}")
        out[name] = value
    return out


def checked_joint_names(names, argument: str) -> list[str] | None:
    """A sequence of joint names (not one string, whose letters would be taken as names) as a list."""
    if names is None:
        return None
    if isinstance(names, str) or not all(isinstance(n, str) for n in names):
        raise InputError(f"{argument} must be a list of joint names, e.g. ['head'], got {str(names)[:60]!r}")
    return list(names)

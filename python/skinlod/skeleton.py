"""The joints of a glTF skin as a tree, and joints named by glob patterns: what bone LOD
(:mod:`skinlod.bone_lod`) needs from a file.

    parents = joint_parents(asset, skin_index)                 # (B,) parent bone, -1 for a root
    fingers = joints_matching(asset, skin_index, ["*Finger*"])  # (B,) bool
"""
from __future__ import annotations

import fnmatch
from typing import Sequence

import numpy as np

from skinlod.errors import InputError
from skinlod.io import Asset

__all__ = ["joint_parents", "joints_matching"]


def joint_parents(asset: Asset, skin_index: int) -> np.ndarray:
    """(B,) int64: each joint's parent joint in the node hierarchy (the nearest ancestor node that is
    a joint of the same skin; nodes in between are skipped), -1 when it has none."""
    skeleton = asset.skeletons[skin_index]
    parent_node = asset.node_graph.parent
    bone_of_node = {int(node): b for b, node in enumerate(skeleton.joint_nodes)}
    out = np.full(skeleton.bone_count, -1, dtype=np.int64)
    for b, node in enumerate(skeleton.joint_nodes):
        walk = int(parent_node[int(node)])
        while walk >= 0 and walk not in bone_of_node:
            walk = int(parent_node[walk])
        out[b] = bone_of_node.get(walk, -1)
    return out


def joints_matching(asset: Asset, skin_index: int, patterns: Sequence[str], *, strict: bool = True) -> np.ndarray:
    """(B,) bool: joints whose name matches one of ``patterns`` (exact names or globs such as
    ``*Finger*``, case-sensitive). With ``strict`` a pattern that matches no joint is an InputError
    naming some of the skin's joints (a typo would silently remove nothing)."""
    skeleton = asset.skeletons[skin_index]
    names = skeleton.joint_names
    out = np.zeros(len(names), dtype=bool)
    for pattern in patterns:
        hits = np.array([fnmatch.fnmatchcase(name, pattern) for name in names], dtype=bool)
        if strict and not hits.any():
            shown = ", ".join(names[:10]) + (", ..." if len(names) > 10 else "")
            raise InputError(f"{asset.path.name}: no joint of skin {skin_index} matches {pattern!r} (joints: {shown})")
        out |= hits
    return out

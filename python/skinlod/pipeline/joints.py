"""Bone LOD for a file: joint budgets and joint name patterns -> :func:`skinlod.simplify`'s joint
options for each skinned mesh (with the skin's probe poses, :data:`skinlod.bone_lod.PROBE_POSES`),
and the report of the joints every level keeps."""
from __future__ import annotations

from typing import Sequence

import numpy as np

from skinlod.api import SimplifyResult
from skinlod.bone_lod import PROBE_FRAMES, PROBE_POSES, joint_plan
from skinlod.errors import InputError
from skinlod.io import Asset, SkinnedMesh
from skinlod.poses import probe_frames, random_poses
from skinlod.skeleton import joint_parents, joints_matching

__all__ = ["joint_options", "kept_joint_names", "joint_notes"]


def joint_options(asset: Asset, meshes: Sequence[SkinnedMesh], n_levels: int, joint_budgets=None,
                  remove_joints: Sequence[tuple[int, str]] | None = None, keep_joints: Sequence[str] | None = None,
                  joint_removal: str = "solve", joint_target: str = "reduced") -> dict[int, dict]:
    """mesh_index -> the joint keyword arguments of :func:`skinlod.simplify` for each skinned mesh.

    ``joint_budgets``: per level (of ``simplify_asset``'s ratios) a joint count, a fraction of the skin's
    joints or None. ``remove_joints``: (level, pattern) pairs, the joints matching the name or glob gone
    from that level index on. ``keep_joints``: names or globs never removed. A pattern that matches no
    joint of any skinned mesh is an InputError (a typo would remove nothing). Each skin's removals
    are also measured on random joint rotations (:data:`skinlod.bone_lod.PROBE_POSES`), so that a
    joint the example poses never move is not free to remove; a skin with animation also gets clip
    frames that are not example poses (:func:`skinlod.poses.probe_frames`), for the choice of
    :mod:`skinlod.joint_choice`.
    """
    if joint_budgets is None and not remove_joints:
        if keep_joints:
            raise InputError("keep_joints protects joints from joint_budgets / remove_joints; give one of those")
        return {}
    if joint_budgets is not None and len(joint_budgets) != n_levels:
        raise InputError(f"joint_budgets must have one entry per level ({n_levels}), got {list(joint_budgets)}")
    for level, _ in remove_joints or []:
        if not 0 <= level < n_levels:
            raise InputError(f"remove_joints: level {level} is not one of the {n_levels} levels")
    skins = sorted({m.skin_index for m in meshes if m.is_skinned})
    for pattern in [*(p for _, p in remove_joints or []), *(keep_joints or [])]:
        if not any(joints_matching(asset, s, [pattern], strict=False).any() for s in skins):
            names = asset.skeletons[skins[0]].joint_names if skins else []
            shown = ", ".join(names[:10]) + (", ..." if len(names) > 10 else "")
            raise InputError(f"{asset.path.name}: no joint matches {pattern!r} (joints: {shown})")
    out = {}
    probes: dict[int, tuple[np.ndarray, np.ndarray | None]] = {}
    for mesh in meshes:
        if not mesh.is_skinned:
            continue
        skin = mesh.skin_index
        n_bones = asset.skeletons[skin].bone_count
        removed = np.zeros((n_levels, n_bones), dtype=bool)
        for level, pattern in remove_joints or []:
            removed[level] |= joints_matching(asset, skin, [pattern], strict=False)
        protected = joints_matching(asset, skin, list(keep_joints or []), strict=False)
        parents = joint_parents(asset, skin)
        if remove_joints:
            _check_removals(asset, mesh, parents, removed, protected)
        if skin not in probes:
            count, angle, seed = PROBE_POSES
            frames = probe_frames(asset, skin, PROBE_FRAMES)
            probes[skin] = (random_poses(asset, skin, count, angle, seed).matrices,
                            None if frames is None else frames.matrices)
        out[mesh.mesh_index] = {"joint_parents": parents, "joint_budgets": joint_budgets,
                                "joint_probe_poses": probes[skin][0], "joint_probe_frames": probes[skin][1],
                                "removable_joints": ~protected, "remove_joints": removed if remove_joints else None,
                                "joint_removal": joint_removal, "joint_target": joint_target}
    return out


def _check_removals(asset: Asset, mesh: SkinnedMesh, parents: np.ndarray, removed: np.ndarray,
                    protected: np.ndarray) -> None:
    """A named removal must leave every weighted joint a kept ancestor to take its weight (named here,
    where the names are known; the core would only give a bone index)."""
    plan = joint_plan(len(removed), len(parents), range(len(removed)), parents, removable_joints=~protected,
                      remove_joints=removed)
    weighted = np.zeros(len(parents), dtype=bool)
    weighted[np.unique(mesh.joints[mesh.weights > 0])] = True
    names = asset.skeletons[mesh.skin_index].joint_names
    for level, gone in enumerate(plan.removed.astype(bool)):
        for b in np.flatnonzero(gone & weighted):
            p = parents[b]
            while p >= 0 and gone[p]:
                p = parents[p]
            if p < 0:
                raise InputError(f"{asset.path.name}: level {level} would remove joint {names[b]!r} and every joint "
                                 "above it, so its vertices have no joint left to follow (keep the root, e.g. "
                                 "--keep-joints)")


def kept_joint_names(asset: Asset, mesh: SkinnedMesh, result: SimplifyResult) -> list[list[str]] | None:
    """Per level, the names of the joints it keeps (None: no joint reduction on this mesh)."""
    if not mesh.is_skinned or all(lv.kept_joints is None for lv in result.levels):
        return None
    names = asset.skeletons[mesh.skin_index].joint_names
    return [list(names) if lv.kept_joints is None else [names[b] for b in lv.kept_joints] for lv in result.levels]


def joint_notes(asset: Asset, mesh: SkinnedMesh, result: SimplifyResult, shown: int = 8) -> list[str]:
    """Report lines: joints per level, and which joints each level removes (the first ``shown``)."""
    kept = kept_joint_names(asset, mesh, result)
    if kept is None:
        return []
    all_names = asset.skeletons[mesh.skin_index].joint_names
    lines = [f"joints kept per level: {'/'.join(str(len(k)) for k in kept)} of {len(all_names)}"]
    previous = set(all_names)
    for i, names in enumerate(kept):
        gone = [n for n in all_names if n in previous and n not in set(names)]
        previous = set(names)
        if gone:
            more = f", ... (+{len(gone) - shown})" if len(gone) > shown else ""
            lines.append(f"level {i} removes {len(gone)} joint(s): {', '.join(gone[:shown])}{more}")
    return lines

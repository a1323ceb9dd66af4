"""A level's own glTF skin for bone LOD: only the joints the level keeps, the same joint nodes and the
same inverse bind matrices, so the node hierarchy and the animations (which target nodes) drive
every level; a skinned mesh then uploads only its level's matrices. The writer uses it."""
from __future__ import annotations

import copy
import dataclasses
from typing import Callable

import numpy as np

from skinlod.errors import InputError

from .model import Asset, MeshGeometry, SkinnedMesh

__all__ = ["reduced_skin"]


def reduced_skin(doc: dict, add_accessor: Callable[..., int], asset: Asset, mesh: SkinnedMesh,
                 geometry: MeshGeometry, kept_joints, level: int) -> tuple[MeshGeometry, int]:
    """Appends to ``doc`` a skin listing ``kept_joints`` (bone indices of the mesh's skin, any order:
    written ascending) and returns the geometry with its joints renumbered into it, and the skin's index.
    ``add_accessor(values, type_)`` appends an accessor (the writer's buffer builder)."""
    where = f"mesh {mesh.mesh_index} ({mesh.name!r}) level {level}"
    skeleton = asset.skeletons[mesh.skin_index]
    try:
        kept = np.unique(np.asarray(kept_joints, dtype=np.int64).ravel())
    except (TypeError, ValueError):
        raise InputError(f"{where}: kept joints must be bone indices, got {kept_joints!r}") from None
    if kept.size == 0 or kept[0] < 0 or kept[-1] >= skeleton.bone_count:
        raise InputError(f"{where}: kept joints must be a non-empty set of bones in [0, {skeleton.bone_count})")
    joints = np.asarray(geometry.joints, dtype=np.int64)
    weights = np.asarray(geometry.weights, dtype=np.float64)
    if joints.shape != weights.shape or joints.ndim != 2:
        raise InputError(f"{where}: joints and weights must both be (n, q) arrays")
    index = np.full(skeleton.bone_count, -1, dtype=np.int64)
    index[kept] = np.arange(len(kept))
    weighted = weights > 0
    if joints[weighted].size and (joints[weighted].min() < 0 or joints[weighted].max() >= skeleton.bone_count):
        raise InputError(f"{where}: joint index out of range [0, {skeleton.bone_count})")
    outside = weighted & (index[np.clip(joints, 0, skeleton.bone_count - 1)] < 0)
    if outside.any():
        bone = int(joints[outside][0])
        raise InputError(f"{where}: bone {bone} ({skeleton.joint_names[bone]!r}) carries weight but is not among "
                         "the level's kept joints")
    source = doc["skins"][mesh.skin_index]
    skin = {k: copy.deepcopy(v) for k, v in source.items() if k not in ("joints", "inverseBindMatrices", "name")}
    skin["joints"] = [int(source["joints"][b]) for b in kept]
    skin["name"] = f"{source.get('name') or f'skin{mesh.skin_index}'}_LOD{level}"
    if "inverseBindMatrices" in source:
        # Row-major mathematical matrices back to glTF's column-major MAT4, exactly the stored floats.
        matrices = skeleton.inverse_bind[kept].transpose(0, 2, 1).reshape(-1, 16)
        skin["inverseBindMatrices"] = add_accessor(matrices.astype(np.float32), "MAT4")
    doc["skins"].append(skin)
    renumbered = np.where(weighted, index[np.clip(joints, 0, skeleton.bone_count - 1)], 0)
    return dataclasses.replace(geometry, joints=renumbered, weights=weights), len(doc["skins"]) - 1

"""Skeleton posing: glTF animation sampling and skinning matrices, computed from the data model.

Sits above :mod:`skinlod.io.model` (which holds the data and never calls back here) and
:mod:`skinlod.io.transforms` (quaternions, TRS, the node hierarchy). Everything is vectorised over
poses: a pose is an ``(animation, time)`` pair; local transforms are (P,N,4,4) stacks pushed down the
hierarchy level by level.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from skinlod.errors import InputError

from .model import AnimationChannel, AnimationClip, AnimationRef, Asset
from .transforms import (  # noqa: F401
    NodeGraph,
    compose_trs,
    decompose_trs,
    gltf_matrix,
    matrix_to_quaternion,
    quaternion_multiply,
    quaternion_to_matrix,
    slerp,
)

# ---------------------------------------------------------------------------------------------- sampling

def sample_channel(channel: AnimationChannel, t: np.ndarray) -> np.ndarray:
    """Value of ``channel`` at times (P,) (clamped to its keys) -> (P,c) float64."""
    times, values = channel.times, channel.values
    cubic = channel.interpolation == "CUBICSPLINE"
    keys = values[:, 1] if cubic else values
    if len(times) == 1:
        return np.repeat(keys[:1], len(t), axis=0)
    t = np.clip(t, times[0], times[-1])
    if channel.interpolation == "STEP":
        i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 1)
        return keys[i].copy()
    i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    dt = times[i + 1] - times[i]
    u = np.where(dt > 0, (t - times[i]) / np.where(dt > 0, dt, 1.0), 0.0)
    if cubic:
        # Hermite spline (glTF spec, Appendix C): p0, dt*out-tangent(k), p1, dt*in-tangent(k+1).
        u2, u3 = u * u, u * u * u
        p0, p1 = values[i, 1], values[i + 1, 1]
        m0, m1 = dt[:, None] * values[i, 2], dt[:, None] * values[i + 1, 0]
        out = ((2 * u3 - 3 * u2 + 1)[:, None] * p0 + (u3 - 2 * u2 + u)[:, None] * m0
               + (-2 * u3 + 3 * u2)[:, None] * p1 + (u3 - u2)[:, None] * m1)
        if channel.path == "rotation":
            out /= np.linalg.norm(out, axis=-1, keepdims=True)
        return out
    if channel.path == "rotation":
        return slerp(keys[i], keys[i + 1], u)
    return keys[i] + u[:, None] * (keys[i + 1] - keys[i])


def find_animation(asset: Asset, ref: AnimationRef) -> AnimationClip:
    """A clip by index or by name (the first of that name): :meth:`Asset.animation`."""
    return asset.animation(ref)


def bone_matrices(asset: Asset, skin_index: int, animation: AnimationRef = None, time: float | None = None) -> np.ndarray:
    """(B,4,4) float64 skinning matrices ``global(joint) @ inverse_bind`` of skin ``skin_index``.

    ``animation`` None gives the rest pose (node transforms as stored); ``time`` (s, glTF clip time)
    is clamped to the clip's range, None meaning its start.
    """
    return skin_matrices(asset, skin_index, [(animation, time)])[0]


def _skeleton_subset(asset: Asset, skin_index: int):
    if skin_index not in asset.skeletons:
        raise InputError(f"{asset.path.name}: skin {skin_index} is not used by a skinned mesh "
                         f"(skins: {sorted(asset.skeletons)})")
    skeleton = asset.skeletons[skin_index]
    graph: NodeGraph = asset.node_graph
    subset = graph.ancestors_closure(skeleton.joint_nodes)
    position = np.full(len(graph.parent), -1, dtype=np.int64)
    position[subset] = np.arange(len(subset))
    return skeleton, graph, subset, position


def _rest_trs(graph: NodeGraph, subset: np.ndarray, count: int):
    return (np.broadcast_to(graph.translation[subset], (count, len(subset), 3)).copy(),
            np.broadcast_to(graph.rotation[subset], (count, len(subset), 4)).copy(),
            np.broadcast_to(graph.scale[subset], (count, len(subset), 3)).copy())


def _skinning(skeleton, graph: NodeGraph, subset, position, translation, rotation, scale, changed) -> np.ndarray:
    """(P,B,4,4) from per-pose local TRS of ``subset``; ``changed`` (P,len(subset)) marks posed nodes."""
    local = compose_trs(translation, rotation, scale)
    # Stored matrices are used exactly (a TRS decomposition would lose shear) where nothing changes them.
    keep_matrix = graph.has_matrix[subset][None, :] & ~changed
    if keep_matrix.any():
        local = np.where(keep_matrix[..., None, None], graph.matrix[subset][None], local)
    world = graph.global_matrices(local, subset)
    out = world[:, position[skeleton.joint_nodes]] @ skeleton.inverse_bind[None]
    if not np.all(np.isfinite(out)):  # finite inputs overflowing, e.g. huge scales multiplied down a chain
        raise InputError(f"skin {skeleton.skin_index}: posing produced non-finite matrices (degenerate transforms)")
    return out


def skin_matrices(asset: Asset, skin_index: int,
                  poses: Sequence[tuple[AnimationRef, float | None]]) -> np.ndarray:
    """(P,B,4,4) float64 ``global(joint_b) @ inverse_bind_b`` for each (animation, time)."""
    skeleton, graph, subset, position = _skeleton_subset(asset, skin_index)
    poses = list(poses)
    count = len(poses)
    translation, rotation, scale = _rest_trs(graph, subset, count)
    animated = np.zeros((count, len(subset)), dtype=bool)
    groups: dict[int, list[int]] = {}
    times = np.zeros(count)
    for p, pose in enumerate(poses):
        try:
            ref, t = pose
        except (TypeError, ValueError):
            raise InputError(f"pose {p} must be an (animation, time) pair, got {pose!r}") from None
        if ref is None:
            continue
        clip = find_animation(asset, ref)
        groups.setdefault(clip.index, []).append(p)
        times[p] = clip.start if t is None else float(t)
        if not np.isfinite(times[p]):
            raise InputError(f"pose {p}: time {t!r} is not finite")
    targets = {"translation": translation, "rotation": rotation, "scale": scale}
    for clip_index, members in groups.items():
        rows = np.asarray(members)
        for channel in asset.animations[clip_index].channels:
            if channel.path not in targets or position[channel.node] < 0:
                continue  # morph weights do not move bones; nodes off the skeleton do not matter
            column = position[channel.node]
            targets[channel.path][rows, column] = sample_channel(channel, times[rows])
            animated[rows, column] = True
    return _skinning(skeleton, graph, subset, position, translation, rotation, scale, animated)


def skin_matrices_with_joint_rotations(asset: Asset, skin_index: int, rotations: np.ndarray) -> np.ndarray:
    """(P,B,4,4) skinning matrices with each joint's rest local rotation followed by ``rotations``
    (P,B,4) (x,y,z,w) in the joint's own frame: ``local = T * R_rest * R_extra * S``."""
    skeleton, graph, subset, position = _skeleton_subset(asset, skin_index)
    rotations = np.asarray(rotations, dtype=np.float64)
    if rotations.ndim != 3 or rotations.shape[1:] != (skeleton.bone_count, 4):
        raise InputError(f"joint rotations must be (P, {skeleton.bone_count}, 4), got {rotations.shape}")
    count = len(rotations)
    translation, rotation, scale = _rest_trs(graph, subset, count)
    columns = position[skeleton.joint_nodes]
    rotation[:, columns] = quaternion_multiply(rotation[:, columns], rotations)
    changed = np.zeros((count, len(subset)), dtype=bool)
    changed[:, columns] = True
    return _skinning(skeleton, graph, subset, position, translation, rotation, scale, changed)



# ---------------------------------------------------------------------------------------------- rigid parts

def rest_world_matrices(asset: Asset, nodes: Sequence[int]) -> np.ndarray:
    """(len(nodes),4,4) world matrices of ``nodes`` in the rest pose (node transforms as stored)."""
    graph = asset.node_graph
    nodes = np.asarray(nodes, dtype=np.int64)
    subset = graph.ancestors_closure(nodes)
    translation, rotation, scale = _rest_trs(graph, subset, 1)
    local = compose_trs(translation, rotation, scale)
    local = np.where(graph.has_matrix[subset][None, :, None, None], graph.matrix[subset][None], local)
    position = np.full(len(graph.parent), -1, dtype=np.int64)
    position[subset] = np.arange(len(subset))
    return graph.global_matrices(local, subset)[0][position[nodes]]


def attached_joint(asset: Asset, node: int) -> tuple[int, int] | None:
    """(skin index, bone) of the nearest joint at or above ``node`` among the skins of skinned meshes, or
    None when no joint carries it (a static part). What a rigid part parented to a bone moves with."""
    bone_of = {int(n): (skin, b) for skin, skeleton in sorted(asset.skeletons.items())
               for b, n in enumerate(skeleton.joint_nodes)}
    parent = asset.node_graph.parent
    walk = int(node)
    while walk >= 0:
        if walk in bone_of:
            return bone_of[walk]
        walk = int(parent[walk])
    return None


def rigid_pose_matrices(asset: Asset, node: int, skin_poses: np.ndarray, skin_index: int, bone: int) -> np.ndarray:
    """(P,4,4) world matrices of ``node`` in the poses ``skin_poses`` (P,B,4,4) of skin ``skin_index``,
    carried by its joint ``bone`` (:func:`attached_joint`): the joint's posed world matrix
    ``skin_poses[:, bone] @ inverse_bind[bone]^-1`` times the node's rest offset from the joint (the
    nodes between them keep their rest transforms, as example and test poses move joints only)."""
    skeleton = asset.skeletons[skin_index]
    joint_rest, node_rest = rest_world_matrices(asset, [int(skeleton.joint_nodes[bone]), int(node)])
    offset = np.linalg.solve(joint_rest, node_rest)
    joint_world = np.asarray(skin_poses)[:, bone] @ np.linalg.inv(skeleton.inverse_bind[bone])
    return joint_world @ offset

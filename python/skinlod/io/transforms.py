"""Transforms and the node hierarchy: quaternions, TRS matrices, and the scene graph's rest state.

Quaternions are glTF's (x, y, z, w). :class:`NodeGraph` holds every node's parent and rest TRS (data
read from the glTF JSON) and pushes local transforms down the hierarchy; :mod:`skinlod.io.posing`
builds animation sampling and skinning on top of it. Nothing here knows meshes, skins or animations.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from skinlod.errors import InputError

from ._container import GltfSource

# ---------------------------------------------------------------------------------------------- quaternions

def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    """(...,4) quaternions (x,y,z,w), any norm -> (...,3,3) rotation matrices."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = np.moveaxis(q, -1, 0)
    out = np.empty(q.shape[:-1] + (3, 3))
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - z * w)
    out[..., 0, 2] = 2 * (x * z + y * w)
    out[..., 1, 0] = 2 * (x * y + z * w)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - x * w)
    out[..., 2, 0] = 2 * (x * z - y * w)
    out[..., 2, 1] = 2 * (y * z + x * w)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def matrix_to_quaternion(m: np.ndarray) -> np.ndarray:
    """(...,3,3) rotation matrices -> (...,4) unit quaternions (x,y,z,w), w >= 0 (Shepperd's method)."""
    m = np.asarray(m, dtype=np.float64)
    trace = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    candidates = np.stack([
        np.stack([m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1],
                  1 + trace], -1),
        np.stack([1 + m[..., 0, 0] - m[..., 1, 1] - m[..., 2, 2], m[..., 0, 1] + m[..., 1, 0],
                  m[..., 0, 2] + m[..., 2, 0], m[..., 2, 1] - m[..., 1, 2]], -1),
        np.stack([m[..., 0, 1] + m[..., 1, 0], 1 + m[..., 1, 1] - m[..., 0, 0] - m[..., 2, 2],
                  m[..., 1, 2] + m[..., 2, 1], m[..., 0, 2] - m[..., 2, 0]], -1),
        np.stack([m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1],
                  1 + m[..., 2, 2] - m[..., 0, 0] - m[..., 1, 1], m[..., 1, 0] - m[..., 0, 1]], -1),
    ], -2)
    # Pick the numerically largest of the four formulas per matrix.
    choice = np.argmax(np.stack([trace, m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]], -1), axis=-1)
    q = np.take_along_axis(candidates, choice[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., 3:4] < 0, -q, q)


def quaternion_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a*b of (...,4) quaternions (x,y,z,w): rotate by b, then by a."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz], -1)


def slerp(q0: np.ndarray, q1: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Shortest-path spherical interpolation of (...,4) unit quaternions at (...) fractions ``u``."""
    q0 = q0 / np.linalg.norm(q0, axis=-1, keepdims=True)
    q1 = q1 / np.linalg.norm(q1, axis=-1, keepdims=True)
    dot = np.sum(q0 * q1, axis=-1)
    q1 = np.where(dot[..., None] < 0, -q1, q1)
    dot = np.abs(dot)
    u = u[..., None]
    theta = np.arccos(np.clip(dot, -1.0, 1.0))[..., None]
    sin_theta = np.sin(theta)
    near = sin_theta < 1e-6  # nearly equal rotations: linear interpolation is exact to rounding
    safe = np.where(near, 1.0, sin_theta)
    w0 = np.where(near, 1 - u, np.sin((1 - u) * theta) / safe)
    w1 = np.where(near, u, np.sin(u * theta) / safe)
    q = w0 * q0 + w1 * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def compose_trs(translation: np.ndarray, rotation: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """(...,3), (...,4), (...,3) -> (...,4,4) matrices T * R * S."""
    shape = translation.shape[:-1]
    out = np.zeros(shape + (4, 4))
    out[..., :3, :3] = quaternion_to_matrix(rotation) * scale[..., None, :]
    out[..., :3, 3] = translation
    out[..., 3, 3] = 1.0
    return out


def decompose_trs(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(4,4) affine matrix -> translation (3,), rotation (4,), scale (3,) (shear is lost)."""
    linear = matrix[:3, :3]
    scale = np.linalg.norm(linear, axis=0)
    if np.linalg.det(linear) < 0:
        scale[0] = -scale[0]
    safe = np.where(scale == 0, 1.0, scale)
    rotation = matrix_to_quaternion(linear / safe) if np.all(scale != 0) else np.array([0.0, 0, 0, 1])
    return matrix[:3, 3].copy(), rotation, scale


def gltf_matrix(values: Sequence[float]) -> np.ndarray:
    """glTF's 16 column-major numbers -> (4,4) row-major matrix."""
    return np.asarray(values, dtype=np.float64).reshape(4, 4).T


# ---------------------------------------------------------------------------------------------- hierarchy

@dataclass
class NodeGraph:
    """Rest transforms and parents of every node."""

    parent: np.ndarray        # (N,) int64, -1 for roots
    translation: np.ndarray   # (N,3) rest
    rotation: np.ndarray      # (N,4) rest (x,y,z,w)
    scale: np.ndarray         # (N,3) rest
    has_matrix: np.ndarray    # (N,) bool: the node stores ``matrix`` (used as is unless animated)
    matrix: np.ndarray        # (N,4,4) rest local matrix
    depth: np.ndarray         # (N,) int64, 0 for roots

    @classmethod
    def from_gltf(cls, source: GltfSource) -> "NodeGraph":
        nodes = source.gltf.get("nodes", [])
        n = len(nodes)
        name = source.path.name
        parent = np.full(n, -1, dtype=np.int64)
        translation = np.zeros((n, 3))
        rotation = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
        scale = np.ones((n, 3))
        has_matrix = np.zeros(n, dtype=bool)
        matrix = np.tile(np.eye(4), (n, 1, 1))
        for i, node in enumerate(nodes):
            for child in node.get("children", []) or []:
                if not isinstance(child, int) or not 0 <= child < n:
                    raise InputError(f"{name}: node {i} has child {child!r}, which is not a node index")
                if parent[child] != -1 or child == i:
                    raise InputError(f"{name}: node {child} has more than one parent (invalid node hierarchy)")
                parent[child] = i
            try:
                if node.get("matrix") is not None:
                    has_matrix[i] = True
                    matrix[i] = gltf_matrix(node["matrix"])
                    translation[i], rotation[i], scale[i] = decompose_trs(matrix[i])
                else:
                    if node.get("translation") is not None:
                        translation[i] = node["translation"]
                    if node.get("rotation") is not None:
                        rotation[i] = node["rotation"]
                    if node.get("scale") is not None:
                        scale[i] = node["scale"]
                    matrix[i] = compose_trs(translation[i], rotation[i], scale[i])
            except (ValueError, TypeError):
                raise InputError(f"{name}: node {i} has a malformed matrix/translation/rotation/scale") from None
        zero_rotation = np.linalg.norm(rotation, axis=1) < 1e-12
        if zero_rotation.any():
            raise InputError(f"{name}: node {int(np.argmax(zero_rotation))} has a zero-length rotation quaternion")
        if not (np.all(np.isfinite(matrix))):
            bad = int(np.nonzero(~np.isfinite(matrix).all(axis=(1, 2)))[0][0])
            raise InputError(f"{name}: node {bad} has a non-finite transform")
        depth = np.full(n, -1, dtype=np.int64)
        for i in range(n):  # iterative walk up; a cycle would never reach a root
            chain = []
            j = i
            while j != -1 and depth[j] == -1:
                chain.append(j)
                if len(chain) > n:
                    raise InputError(f"{name}: the node hierarchy has a cycle through node {i}")
                j = parent[j]
            base = -1 if j == -1 else depth[j]
            for k, node_index in enumerate(reversed(chain)):
                depth[node_index] = base + 1 + k
        return cls(parent, translation, rotation, scale, has_matrix, matrix, depth)

    def ancestors_closure(self, nodes: np.ndarray) -> np.ndarray:
        """Sorted node indices of ``nodes`` and all their ancestors."""
        keep = np.zeros(len(self.parent), dtype=bool)
        frontier = np.unique(np.asarray(nodes, dtype=np.int64))
        while frontier.size:
            frontier = frontier[~keep[frontier]]
            keep[frontier] = True
            frontier = self.parent[frontier]
            frontier = frontier[frontier >= 0]
        return np.nonzero(keep)[0]

    def global_matrices(self, local: np.ndarray, subset: np.ndarray) -> np.ndarray:
        """(P,len(subset),4,4) world matrices of ``subset`` (closed under ancestors) from (P,len(subset),4,4)."""
        position = np.full(len(self.parent), -1, dtype=np.int64)
        position[subset] = np.arange(len(subset))
        world = local.copy()
        depths = self.depth[subset]
        for level in range(1, int(depths.max(initial=0)) + 1):
            here = np.nonzero(depths == level)[0]
            parents = position[self.parent[subset[here]]]
            world[:, here] = world[:, parents] @ local[:, here]
        return world



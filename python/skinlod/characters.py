"""Procedural skinned characters: the project's own test and demo assets (no third-party data).

A character is a set of closed tubes, each following a chain of bones, with smooth linear-blend
weights that cross-fade between consecutive bones around every joint. Shapes:

- :func:`bent_cylinder` -- one capped tube on a 2-3 bone chain (the classic LBS test).
- :func:`creature` -- a four-legged animal with spine, neck, head and tail (about 20 bones,
  a few thousand triangles), whose body parts are separate closed tubes, as in many game assets.

Bones have identity rest orientation; bone ``b``'s rest head is ``heads[b]``. A pose gives every bone
a local rotation about its head; :meth:`Character.pose_matrices` turns local rotations into the bone
matrices ``M_b = G_b(pose) @ inverse(G_b(rest))`` of method.md.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Character", "bent_cylinder", "creature", "rotation_matrices"]


@dataclass
class Character:
    name: str
    vertices: np.ndarray  # (n, 3) float64 rest positions
    faces: np.ndarray  # (m, 3) int64, outward-facing, closed components
    joints: np.ndarray  # (n, 4) int64 bone indices, zero-padded
    weights: np.ndarray  # (n, 4) float64, rows sum to one
    corner_uvs: np.ndarray  # (m, 3, 2) float64 texture coordinates per face corner (seams split)
    bone_names: list[str]
    parents: np.ndarray  # (B,) int64, -1 for the root
    heads: np.ndarray  # (B, 3) float64 rest positions of the bone heads (joints)
    # Per bone: the axis its animation clip swings about and the amplitude (radians).
    swing_axes: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    swing_amplitude: np.ndarray = field(default_factory=lambda: np.zeros(0))
    swing_phase: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def n_bones(self) -> int:
        return len(self.bone_names)

    def global_transforms(self, local_rotations: np.ndarray) -> np.ndarray:
        """(P, B, 3, 3) local rotations -> (P, B, 4, 4) global bone transforms (parents first)."""
        rot = np.asarray(local_rotations, dtype=np.float64)
        P, B = rot.shape[:2]
        glob = np.zeros((P, B, 4, 4))
        for b in range(B):
            local = np.zeros((P, 4, 4))
            local[:, :3, :3] = rot[:, b]
            local[:, 3, 3] = 1.0
            parent = self.parents[b]
            offset = self.heads[b] - (self.heads[parent] if parent >= 0 else 0.0)
            local[:, :3, 3] = offset
            glob[:, b] = local if parent < 0 else glob[:, parent] @ local
        return glob

    def pose_matrices(self, local_rotations: np.ndarray) -> np.ndarray:
        """Bone matrices (P, B, 4, 4) for local rotations (P, B, 3, 3)."""
        inv_rest = np.tile(np.eye(4), (self.n_bones, 1, 1))
        inv_rest[:, :3, 3] = -self.heads
        return self.global_transforms(local_rotations) @ inv_rest

    def random_poses(self, count: int, max_angle_deg: float = 40.0, seed: int = 0) -> np.ndarray:
        """(count, B, 4, 4) bone matrices of seeded random joint rotations up to max_angle_deg."""
        rng = np.random.default_rng(seed)
        axes = rng.normal(size=(count, self.n_bones, 3))
        angles = np.radians(max_angle_deg) * rng.uniform(0.0, 1.0, size=(count, self.n_bones))
        rot = rotation_matrices(axes, angles)
        rot[:, 0] = np.eye(3)  # keep the root still: only articulation matters here
        return self.pose_matrices(rot)

    def swing_rotations(self, phases: np.ndarray) -> np.ndarray:
        """(T, B, 3, 3) local rotations of the character's own cyclic motion at phases (T,) in [0, 1)."""
        phases = np.asarray(phases, dtype=np.float64)
        angles = self.swing_amplitude[None, :] * np.sin(
            2.0 * np.pi * (phases[:, None] + self.swing_phase[None, :])
        )
        axes = np.broadcast_to(self.swing_axes, (len(phases), self.n_bones, 3))
        return rotation_matrices(axes, angles)

    def skin(self, matrices: np.ndarray) -> np.ndarray:
        """Linear blend skinning of the rest vertices: (P, B, 4, 4) -> (P, n, 3)."""
        m = np.asarray(matrices)[:, :, :3, :]  # (P, B, 3, 4)
        hom = np.concatenate([self.vertices, np.ones((len(self.vertices), 1))], axis=1)
        blended = np.einsum("nk,pnkij->pnij", self.weights, m[:, self.joints])
        return np.einsum("pnij,nj->pni", blended, hom)


def rotation_matrices(axes: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Rodrigues: axes (..., 3) (any length, normalised here) and angles (...) -> (..., 3, 3)."""
    axes = np.asarray(axes, dtype=np.float64)
    norm = np.linalg.norm(axes, axis=-1, keepdims=True)
    k = np.divide(axes, norm, out=np.zeros_like(axes), where=norm > 0)
    theta = np.asarray(angles, dtype=np.float64)[..., None, None]
    K = np.zeros(axes.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2] = -k[..., 2], k[..., 1]
    K[..., 1, 0], K[..., 1, 2] = k[..., 2], -k[..., 0]
    K[..., 2, 0], K[..., 2, 1] = -k[..., 1], k[..., 0]
    eye = np.broadcast_to(np.eye(3), K.shape)
    return eye + np.sin(theta) * K + (1.0 - np.cos(theta)) * (K @ K)


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _tube(
    points: np.ndarray,
    radii: np.ndarray,
    bones: list[int],
    parent_bone: int | None,
    rings_per_segment: int,
    around: int,
    blend: float = 0.35,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A closed tube along the polyline ``points`` (c, 3) with radius ``radii`` (c,) at each point.

    Segment i is driven by ``bones[i]``; weights cross-fade over ``blend`` of a segment on each
    side of every inner joint, and from ``parent_bone`` at the start when given (a limb's root).
    Returns vertices, faces, joints (n, 2), weights (n, 2), corner texture coordinates (m, 3, 2).
    """
    points = np.asarray(points, dtype=np.float64)
    n_seg = len(points) - 1
    # Samples along the chain: (segment, local t) for every ring.
    seg_idx, seg_t = [], []
    for i in range(n_seg):
        ts = np.arange(rings_per_segment) / rings_per_segment
        seg_idx += [i] * rings_per_segment
        seg_t += list(ts)
    seg_idx.append(n_seg - 1)
    seg_t.append(1.0)
    seg_idx = np.array(seg_idx)
    seg_t = np.array(seg_t)
    centers = points[seg_idx] + seg_t[:, None] * (points[seg_idx + 1] - points[seg_idx])
    r = radii[seg_idx] + seg_t * (radii[seg_idx + 1] - radii[seg_idx])

    # A rotation-minimising-ish frame: project a fixed helper vector off each tangent.
    tangents = points[seg_idx + 1] - points[seg_idx]
    tangents /= np.linalg.norm(tangents, axis=1, keepdims=True)
    helper = np.where(np.abs(tangents[:, [1]]) < 0.9, [[0.0, 1.0, 0.0]], [[1.0, 0.0, 0.0]])
    u = np.cross(tangents, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(tangents, u)
    phi = 2.0 * np.pi * np.arange(around) / around
    ring = (
        centers[:, None, :]
        + r[:, None, None] * (np.cos(phi)[None, :, None] * u[:, None, :] + np.sin(phi)[None, :, None] * v[:, None, :])
    )
    n_rings = len(centers)
    verts = np.concatenate([ring.reshape(-1, 3), points[[0]], points[[-1]]])
    start_cap, end_cap = n_rings * around, n_rings * around + 1

    # Texture coordinates per corner: u around (a seam where j wraps to 0), v along the tube;
    # the caps get a planar disc in their own corner of the texture.
    faces, uvs = [], []
    vs = np.linspace(0.0, 1.0, n_rings)
    for i in range(n_rings - 1):
        for j in range(around):
            a = i * around + j
            b = i * around + (j + 1) % around
            c = (i + 1) * around + (j + 1) % around
            d = (i + 1) * around + j
            ua, ub = j / around, (j + 1) / around
            faces += [(a, b, c), (a, c, d)]
            uvs += [((ua, vs[i]), (ub, vs[i]), (ub, vs[i + 1])), ((ua, vs[i]), (ub, vs[i + 1]), (ua, vs[i + 1]))]
    disc = 0.1 * np.stack([np.cos(phi), np.sin(phi)], axis=1)
    last = (n_rings - 1) * around
    for j in range(around):
        jn = (j + 1) % around
        faces.append((start_cap, jn, j))
        uvs.append(((0.1, 0.1), tuple(disc[jn] + 0.1), tuple(disc[j] + 0.1)))
        faces.append((end_cap, last + j, last + jn))
        uvs.append(((0.9, 0.9), tuple(disc[j] + 0.9), tuple(disc[jn] + 0.9)))
    faces = np.array(faces, dtype=np.int64)
    uvs = np.array(uvs, dtype=np.float64)
    # Orient outward: the tube frame's handedness decides; flip all if the first face points in.
    a, b, c = verts[faces[0, 0]], verts[faces[0, 1]], verts[faces[0, 2]]
    if np.dot(np.cross(b - a, c - a), a - centers[0]) < 0:
        faces = faces[:, ::-1].copy()
        uvs = uvs[:, ::-1].copy()

    # Weights per ring: own bone, blended with the neighbour across the nearest joint.
    ring_joints = np.zeros((n_rings, 2), dtype=np.int64)
    ring_weights = np.zeros((n_rings, 2))
    for k in range(n_rings):
        i, t = seg_idx[k], seg_t[k]
        own = bones[i]
        if t >= 0.5 and i + 1 < n_seg:
            other, s = bones[i + 1], (t - (1.0 - blend)) / (2.0 * blend)
        elif t < 0.5 and i > 0:
            other, s = bones[i - 1], (blend - t) / (2.0 * blend)
        elif t < 0.5 and parent_bone is not None:
            other, s = parent_bone, (blend - t) / (2.0 * blend)
        else:
            other, s = own, 0.0
        w_other = float(_smoothstep(np.array(s))) if other != own else 0.0
        ring_joints[k] = (own, other if w_other > 0 else 0)
        ring_weights[k] = (1.0 - w_other, w_other)
    joints = np.concatenate([np.repeat(ring_joints, around, axis=0), ring_joints[[0, -1]]])
    weights = np.concatenate([np.repeat(ring_weights, around, axis=0), ring_weights[[0, -1]]])
    return verts, faces, joints, weights, uvs


def _assemble(name, parts, bone_names, parents, heads, swing_axes, swing_amp, swing_phase) -> Character:
    verts, faces, joints, weights, uvs = [], [], [], [], []
    offset = 0
    for v, f, j, w, uv in parts:
        uvs.append(uv)
        verts.append(v)
        faces.append(f + offset)
        joints.append(np.pad(j, ((0, 0), (0, 4 - j.shape[1]))))
        weights.append(np.pad(w, ((0, 0), (0, 4 - w.shape[1]))))
        offset += len(v)
    return Character(
        name=name,
        vertices=np.concatenate(verts),
        faces=np.concatenate(faces),
        joints=np.concatenate(joints),
        weights=np.concatenate(weights),
        corner_uvs=np.concatenate(uvs),
        bone_names=list(bone_names),
        parents=np.asarray(parents, dtype=np.int64),
        heads=np.asarray(heads, dtype=np.float64),
        swing_axes=np.asarray(swing_axes, dtype=np.float64),
        swing_amplitude=np.asarray(swing_amp, dtype=np.float64),
        swing_phase=np.asarray(swing_phase, dtype=np.float64),
    )


def bent_cylinder(bones: int = 3, length: float = 3.0, radius: float = 0.25, rings_per_bone: int = 12,
                  around: int = 16) -> Character:
    """A capped cylinder along +x on a chain of ``bones`` (2 or 3) equal bones."""
    if bones < 1:
        raise ValueError("bones must be at least 1")
    heads = np.zeros((bones, 3))
    heads[:, 0] = np.arange(bones) * length / bones
    points = np.zeros((bones + 1, 3))
    points[:, 0] = np.arange(bones + 1) * length / bones
    part = _tube(points, np.full(bones + 1, radius), list(range(bones)), None, rings_per_bone, around)
    names = [f"bone{i}" for i in range(bones)]
    axes = np.tile([0.0, 0.0, 1.0], (bones, 1))
    amp = np.full(bones, np.radians(50.0))
    amp[0] = 0.0
    return _assemble("bent_cylinder", [part], names, np.arange(bones) - 1, heads, axes, amp, np.zeros(bones))


def creature(detail: float = 1, claws: bool = False) -> Character:
    """A procedural quadruped (spine, neck, head, tail, four 3-bone legs); ``detail`` scales density.

    About 7,000 triangles at detail 1, 27,000 at detail 2, 1,100 at detail 0.4 (a low-poly game asset).
    ``claws``: every leg ends in a long thin point (tip radius 0.004 of a 3.2-long body) instead of a
    blunt foot: the thin tips that greedy decimation tends to cut short.
    """
    rings = max(1, int(round(5 * detail)))
    around = max(8, int(round(16 * detail)))
    names, parents, heads = [], [], []
    axes, amps, phases = [], [], []

    def bone(name, parent, head, axis=(0, 0, 1), amp=0.0, phase=0.0):
        names.append(name)
        parents.append(parent)
        heads.append(head)
        axes.append(axis)
        amps.append(np.radians(amp))
        phases.append(phase)
        return len(names) - 1

    hips = bone("hips", -1, (0.0, 1.0, 0.0))
    spine = bone("spine", hips, (0.45, 1.02, 0.0), (0, 0, 1), 12, 0.25)
    chest = bone("chest", spine, (0.9, 1.05, 0.0), (0, 1, 0), 15, 0.0)
    neck = bone("neck", chest, (1.25, 1.15, 0.0), (0, 0, 1), 30, 0.1)
    head = bone("head", neck, (1.55, 1.45, 0.0), (0, 1, 0), 35, 0.3)
    tail = [bone("tail1", hips, (-0.15, 1.02, 0.0), (0, 1, 0), 35, 0.0)]
    tail.append(bone("tail2", tail[-1], (-0.5, 1.1, 0.0), (0, 1, 0), 50, 0.1))
    tail.append(bone("tail3", tail[-1], (-0.85, 1.25, 0.0), (0, 1, 0), 60, 0.2))

    parts = []
    body_pts = np.array([heads[hips], heads[spine], heads[chest], heads[neck]])
    parts.append(_tube(body_pts, np.array([0.28, 0.32, 0.3, 0.2]), [hips, spine, chest], None, rings * 2, around * 2))
    neck_pts = np.array([np.add(heads[neck], (-0.05, -0.02, 0.0)), heads[head], (1.95, 1.35, 0.0)])
    parts.append(_tube(neck_pts, np.array([0.14, 0.16, 0.08]), [neck, head], chest, rings * 2, around))
    tail_pts = np.array([heads[tail[0]], heads[tail[1]], heads[tail[2]], (-1.2, 1.45, 0.0)])
    parts.append(_tube(tail_pts, np.array([0.09, 0.07, 0.05, 0.02]), tail, hips, rings, around // 2 + 2))

    for side, z in (("L", 0.2), ("R", -0.2)):
        for end, x, parent, phase in (("front", 0.85, chest, 0.0), ("hind", 0.05, hips, 0.5)):
            ph = phase + (0.5 if side == "R" else 0.0)
            upper = bone(f"{end}_upper_{side}", parent, (x, 0.95, z), (0, 0, 1), 45, ph)
            lower = bone(f"{end}_lower_{side}", upper, (x + 0.05, 0.55, z), (0, 0, 1), 60, ph + 0.2)
            foot = bone(f"{end}_foot_{side}", lower, (x - 0.05, 0.12, z), (0, 0, 1), 40, ph + 0.35)
            tip, tip_radius = ((x + 0.37, 0.02, z), 0.004) if claws else ((x + 0.12, 0.02, z), 0.05)
            pts = np.array([heads[upper], heads[lower], heads[foot], tip])
            parts.append(_tube(pts, np.array([0.11, 0.08, 0.06, tip_radius]), [upper, lower, foot], parent,
                               rings * 2, around))
    return _assemble("creature", parts, names, parents, heads, axes, amps, phases)

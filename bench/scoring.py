"""Held-out scoring of whole files: every mesh, skinned or rigid, posed together, against each level.

    scene = file_scene(asset)                       # the held-out poses of every skin and every rigid part
    original = soup(asset_parts(scene, asset))      # the whole file as one skinned surface
    scores = Scorer(scene, original).score({"default@0.1": soup(...), ...})
    scores["default@0.1"]["rms"], ["hausdorff"]      # (P,) per pose, % of the rest diagonal

A file is scored as one skinned surface over "channels": the skinning matrices of every skin
(``global(joint) @ inverse_bind``), then one channel per joint node, ``M_p[b] @ M_rest[b]^-1``, the
joint's motion away from its rest place, which carries the rigid parts parented at or below it (their
vertices are taken to world space with their node's rest transform, as skinlod.io.posing.rigid_pose_matrices
poses them and as ``skinlod evaluate`` scores them), and last the identity, for a part no joint carries.
Every level (skinlod's, a peer's) is expressed in the same channels, so the same poses move every
method's meshes the same way.

Held-out poses (never example poses): 10 frames per clip at (i + 0.25) / 10 of the clip (a clip of one
key, zero duration, is one pose), the frames that move no skin dropped, plus 10 random poses of up to
30 degrees per joint (seed 7). The random rotations are drawn per joint NODE, so skins that share joints
(the Kenney character's two skins) get the same pose; with one skin they are skinlod.poses.random_poses'.

Per pose both surfaces get area-uniform samples (stratified, on the POSED surface) plus their vertices,
and the exact point-triangle distance of each to the other (skinlod._core.closest_points): two-sided
RMS (both sides weighted by area, as skinlod.evaluate.surface_distance) and the two-sided Hausdorff
distance (max over both sides' samples and vertices), in % of the whole file's rest bounding-box
diagonal. The posed original and its samples are made once per pose for all levels, and all levels'
samples are measured against the posed original in one query per pose.
"""
from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np

from skinlod import _core
from skinlod.evaluate import sample_surface
from skinlod.io import posing

FRAMES_PER_CLIP = 10
RANDOM_POSES, RANDOM_ANGLE, RANDOM_SEED = 10, 30.0, 7
POSE_CHUNK = 16  # poses skinned at once (memory: POSE_CHUNK x vertices x influences x 12 doubles)

Arrays = tuple  # (vertices (n,3) float64, faces (m,3) int64, joints (n,k) int64, weights (n,k) float64)


@dataclass
class Scene:
    """The held-out poses of a file as channel matrices (see the module's docstring)."""

    labels: list[str]
    channels: np.ndarray          # (P, C, 3, 4)
    rest: np.ndarray              # (C, 3, 4)
    skin_offset: dict[int, int]   # skin index -> its first channel
    joint_channel: dict[int, int]  # joint node -> the channel of its motion
    identity: int                 # the channel of static parts

    @property
    def n_poses(self) -> int:
        return len(self.labels)


def _affine(m: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(m[..., :3, :])


def held_out_skin_poses(asset) -> tuple[list[str], dict[int, np.ndarray]]:
    """(labels, skin -> (P, B, 4, 4)) held-out poses, the same P poses for every skin."""
    skins = sorted(asset.skeletons)
    pairs = []
    for c in asset.animations:
        steps = range(FRAMES_PER_CLIP) if c.duration > 0 else [0]
        pairs += [(c.index, c.start + (i + 0.25) / FRAMES_PER_CLIP * c.duration) for i in steps]
    labels: list[str] = []
    parts: dict[int, list[np.ndarray]] = {s: [] for s in skins}
    if pairs:
        frames = {s: posing.skin_matrices(asset, s, pairs) for s in skins}
        moving = np.zeros(len(pairs), dtype=bool)
        for s in skins:
            rest = posing.bone_matrices(asset, s)
            moving |= np.abs(frames[s] - rest[None]).max(axis=(1, 2, 3)) > 1e-9
        labels += [f"{asset.animations[c].name or c}@{t:.3f}s" for (c, t), keep in zip(pairs, moving) if keep]
        for s in skins:
            parts[s].append(frames[s][moving])
    # Random rotations per joint node: the first skin's bones in order (skinlod.poses.random_poses' draw),
    # then the other skins' new joints.
    nodes = list(dict.fromkeys(int(n) for s in skins for n in asset.skeletons[s].joint_nodes))
    rng = np.random.default_rng(RANDOM_SEED)
    axes = rng.normal(size=(RANDOM_POSES, len(nodes), 3))
    axes /= np.maximum(np.linalg.norm(axes, axis=-1, keepdims=True), 1e-12)
    half = np.radians(rng.uniform(0.0, RANDOM_ANGLE, size=(RANDOM_POSES, len(nodes)))) / 2
    rotations = np.concatenate([axes * np.sin(half)[..., None], np.cos(half)[..., None]], axis=-1)
    column = {n: i for i, n in enumerate(nodes)}
    for s in skins:
        cols = [column[int(n)] for n in asset.skeletons[s].joint_nodes]
        parts[s].append(posing.skin_matrices_with_joint_rotations(asset, s, rotations[:, cols]))
    labels += [f"random#{i}" for i in range(RANDOM_POSES)]
    return labels, {s: np.concatenate(parts[s]) for s in skins}


def file_scene(asset) -> Scene:
    labels, skin_poses = held_out_skin_poses(asset)
    n = len(labels)
    channels, rest, skin_offset, joint_channel, at = [], [], {}, {}, 0
    for s, poses in skin_poses.items():
        skin_offset[s] = at
        channels.append(poses)
        rest.append(posing.bone_matrices(asset, s))
        at += poses.shape[1]
    motions, motion_rest = [], []
    for s, poses in skin_poses.items():
        bind_rest = posing.bone_matrices(asset, s)
        for b, node in enumerate(asset.skeletons[s].joint_nodes):
            if int(node) in joint_channel:
                continue
            joint_channel[int(node)] = at + len(motions)
            motions.append(poses[:, b] @ np.linalg.inv(bind_rest[b]))
            motion_rest.append(np.eye(4))
    motions.append(np.broadcast_to(np.eye(4), (n, 4, 4)))
    motion_rest.append(np.eye(4))
    channels.append(np.stack(motions, axis=1))
    rest.append(np.stack(motion_rest))
    return Scene(labels, _affine(np.concatenate(channels, axis=1)), _affine(np.concatenate(rest)), skin_offset,
                 joint_channel, at + len(motions) - 1)


def carrier_channel(scene: Scene, asset, node: int, joint_node_of=None) -> int:
    """The channel that moves a rigid part at ``node`` of ``asset``: its carrying joint's motion.
    ``joint_node_of`` maps the carrier joint node of ``asset`` to the scene's (a peer's file)."""
    carrier = posing.attached_joint(asset, int(node))
    if carrier is None:
        return scene.identity
    joint = int(asset.skeletons[carrier[0]].joint_nodes[carrier[1]])
    joint = joint if joint_node_of is None else joint_node_of(joint)
    return scene.identity if joint is None else scene.joint_channel.get(joint, scene.identity)


def rigid_instance(scene: Scene, asset, node: int, vertices, faces, joint_node_of=None) -> Arrays:
    """A rigid part's instance at ``node``: its local vertices in world rest space, one channel."""
    world = posing.rest_world_matrices(asset, [int(node)])[0]
    v = np.asarray(vertices, dtype=np.float64) @ world[:3, :3].T + world[:3, 3]
    n = len(v)
    channel = carrier_channel(scene, asset, node, joint_node_of)
    return v, np.asarray(faces, dtype=np.int64), np.full((n, 1), channel, np.int64), np.ones((n, 1))


def asset_parts(scene: Scene, asset, levels: dict | None = None) -> list[Arrays]:
    """Every mesh of ``asset`` in the scene's channels; ``levels``: ("skinned" | "rigid", mesh index) ->
    (vertices, faces, joints, weights) of a level that replaces that mesh (rigid: local vertices, joints
    and weights ignored); a mesh not in ``levels`` counts as it is. A skinned mesh counts once, a rigid
    one at each node that instances it."""
    levels = levels or {}
    parts = []
    for m in asset.meshes:
        v, f, j, w = levels.get(("skinned", m.mesh_index), (m.vertices, m.faces, m.joints, m.weights))
        if len(f):
            parts.append((np.asarray(v, np.float64), np.asarray(f, np.int64),
                          np.asarray(j, np.int64) + scene.skin_offset[m.skin_index], np.asarray(w, np.float64)))
    for m in asset.rigid_meshes:
        v, f = levels.get(("rigid", m.mesh_index), (m.vertices, m.faces))[:2]
        if len(f):
            parts += [rigid_instance(scene, asset, node, v, f) for node in m.node_indices]
    return parts


def soup(parts: list[Arrays]) -> Arrays:
    """One (vertices, faces, joints, weights) of several parts (influence columns padded with weight 0)."""
    width = max(p[2].shape[1] for p in parts)
    offsets = np.cumsum([0] + [len(p[0]) for p in parts[:-1]])
    return (np.concatenate([p[0] for p in parts]),
            np.concatenate([p[1] + o for p, o in zip(parts, offsets)]),
            np.concatenate([np.pad(p[2], ((0, 0), (0, width - p[2].shape[1]))) for p in parts]),
            np.concatenate([np.pad(p[3], ((0, 0), (0, width - p[3].shape[1]))) for p in parts]))


def pose_points(vertices: np.ndarray, joints: np.ndarray, weights: np.ndarray, mats: np.ndarray) -> np.ndarray:
    """Linear blend skinning of (n, 3) rest points by (Pc, C, 3, 4) channel matrices -> (Pc, n, 3)."""
    blended = np.einsum("nk,pnkij->pnij", weights, mats[:, joints])
    return np.einsum("pnij,nj->pni", blended[..., :3], vertices) + blended[..., 3]


def _areas(v: np.ndarray, f: np.ndarray) -> float:
    t = v[f]
    return float(0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum())


def diagonal(scene: Scene, surface: Arrays) -> float:
    """The rest bounding-box diagonal of ``surface`` (its vertices used by a face, in the rest pose)."""
    v, f, j, w = surface
    used = np.unique(f)
    rest = pose_points(v[used], j[used], w[used], scene.rest[None])[0]
    return float(np.linalg.norm(rest.max(axis=0) - rest.min(axis=0)))


class Scorer:
    """Two-sided RMS and Hausdorff distance of many levels to one original, per held-out pose."""

    def __init__(self, scene: Scene, original: Arrays, samples: int = 10_000, seed: int = 1):
        self.scene, self.original, self.samples, self.seed = scene, original, samples, seed
        self.diagonal = diagonal(scene, original)

    def score(self, levels: dict[str, Arrays], progress=None) -> dict[str, dict[str, np.ndarray]]:
        """name -> {"rms": (P,), "hausdorff": (P,)} in % of the original's rest diagonal."""
        va, fa, ja, wa = self.original
        used_a = np.unique(fa)
        names = list(levels)
        used = {k: np.unique(levels[k][1]) for k in names}
        keys = {k: zlib.crc32(k.encode()) for k in names}
        count = self.scene.n_poses
        out = {k: {"rms": np.zeros(count), "hausdorff": np.zeros(count)} for k in names}
        s = self.samples
        for start in range(0, count, POSE_CHUNK):
            mats = self.scene.channels[start:start + POSE_CHUNK]
            xa_all = pose_points(va, ja, wa, mats)
            xb_all = {k: pose_points(levels[k][0], levels[k][2], levels[k][3], mats) for k in names}
            for i in range(len(mats)):
                p = start + i
                xa = xa_all[i]
                area_a = _areas(xa, fa)
                pa = np.concatenate([sample_surface(xa, fa, s, np.random.default_rng([self.seed, p])), xa[used_a]])
                back, sides = [], {}
                for k in names:
                    xb, fb = xb_all[k][i], levels[k][1]
                    sq, _, _ = _core.closest_points(xb, fb, pa)
                    sq = np.maximum(sq, 0.0)
                    pb = np.concatenate([sample_surface(xb, fb, s, np.random.default_rng([self.seed, p, keys[k]])),
                                         xb[used[k]]])
                    back.append(pb)
                    sides[k] = (float(sq[:s].mean()), float(sq.max()), _areas(xb, fb), len(pb))
                sq_back, _, _ = _core.closest_points(xa, fa, np.concatenate(back))
                sq_back = np.maximum(sq_back, 0.0)
                at = 0
                for k in names:
                    ms_ab, max_ab, area_b, n_b = sides[k]
                    part = sq_back[at:at + n_b]
                    at += n_b
                    ms_ba = float(part[:s].mean())
                    rms = np.sqrt((area_a * ms_ab + area_b * ms_ba) / (area_a + area_b))
                    out[k]["rms"][p] = 100.0 * rms / self.diagonal
                    out[k]["hausdorff"][p] = 100.0 * np.sqrt(max(max_ab, float(part.max()))) / self.diagonal
            if progress:
                progress(min(start + POSE_CHUNK, count), count)
        return out

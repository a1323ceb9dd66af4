"""What the report shows, measured in Python: the levels' table, the clips' frames, per-vertex error of
each level in every measured frame (for the page's colouring) and the two-sided error over time.

Distances are in percent of the original file's rest bounding-box diagonal (all its meshes), as the
whole-file rows of :func:`skinlod.file_errors.evaluate_files`. Levels are matched to the original's
meshes by name (``<name>`` or ``<name>_LOD<i>``, or the only skinned mesh) and rigged to its skeleton
by joint names.
"""
from __future__ import annotations

import os
import re
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from skinlod import _core
from skinlod.errors import InputError
from skinlod.evaluate import pose_errors, skin
from skinlod.io import Asset, SkinnedMesh
from skinlod.io import posing
from skinlod.io.posing import bone_matrices, skin_matrices, skin_matrices_with_joint_rotations
from skinlod.io.transforms import quaternion_multiply, slerp

__all__ = ["Clip", "LevelRow", "MeshErrors", "level_row", "clip_frames", "random_pose_clip", "matched_meshes",
           "frame_plan", "frame_matrices", "frame_errors", "file_diagonal", "FRAMES_PER_SECOND", "MAX_FRAMES", "TIME_PLOT_SAMPLES"]

# Error frames per second of clip, and at most this many over all clips (long or many clips get fewer
# per second): the page interpolates between them, colours do not need the file's key rate.
FRAMES_PER_SECOND = 20.0
MAX_FRAMES = 400
# The error-over-time plot measures a subset of those frames two-sided (evaluate's metric), at most
# this many over all clips and at least PLOT_MIN_FRAMES per clip, with this many area samples per
# surface and frame (evaluate's default is 10,000 for the table; 2,000 keeps the per-frame RMS within
# about 1.5 % and costs a fifth). Big originals get fewer frames (frame_plan).
PLOT_FRAMES = 60
PLOT_MIN_FRAMES = 6
PLOT_FRAMES_PER_SECOND = 10.0
FRAME_TRIANGLES = 20_000_000
PLOT_TRIANGLES = 4_000_000
TIME_PLOT_SAMPLES = 2_000


@dataclass
class Clip:
    """One clip of the original as the page plays it; ``times`` (s, glTF clip time) are its measured frames."""

    index: int
    name: str
    start: float
    end: float
    times: np.ndarray  # (K,) float64
    plot: np.ndarray   # (k,) int64: the frames (indices into times) of the error-over-time plot
    # A clip the file does not have (test poses for a file without animation): joint node -> (K, 4)
    # local rotations (rest rotation, then a random one; x, y, z, w) at key_times, slerped in between.
    key_times: np.ndarray | None = None
    key_rotations: dict[int, np.ndarray] | None = None
    key_extra: np.ndarray | None = None  # (K, J, 4) the random rotations alone, joints in key_rotations order


@dataclass
class LevelRow:
    """One row of the levels table."""

    label: str
    file: str
    triangles: int
    vertices: int
    joints: int        # joints with a non-zero weight somewhere (over all skins)
    influences: int    # most non-zero weights on one vertex
    heldout_rms: float | None = None   # mean over held-out poses of the whole file's RMS, % of its diagonal
    heldout_max: float | None = None   # largest max over held-out poses, % of the file's diagonal
    seconds: float | None = None


@dataclass
class MeshErrors:
    """A level's skinned mesh against the original's, in every measured frame."""

    mesh_index: int                   # glTF mesh index in the LEVEL's file
    vertex_percent: np.ndarray        # (F, n) float32: each welded vertex's distance to the deformed original
    #                                   (F = 1 for a rigid part: its distances are the same in every pose)
    wedge_vertex: np.ndarray          # (w,) int64: stored vertex (primitives in order) -> welded vertex
    primitives: dict[int, tuple[int, int]]  # glTF primitive index -> (offset, count) in wedge_vertex
    # (sum of k,) two-sided RMS and max per plot frame; None for a rigid part (the plot shows skinned meshes)
    rms: np.ndarray | None = None
    max: np.ndarray | None = None


def level_row(label: str, file: str, asset: Asset) -> LevelRow:
    """Triangles, vertices, joints used and most influences of every triangle mesh in ``asset``."""
    meshes = asset.all_meshes
    joints_used: set[tuple[int, int]] = set()
    influences = 0
    for mesh in asset.meshes:
        live = mesh.weights > 0
        joints_used.update((mesh.skin_index, int(j)) for j in np.unique(mesh.joints[live]))
        if len(live):
            influences = max(influences, int(live.sum(axis=1).max()))
    return LevelRow(label=label, file=file, triangles=int(sum(len(m.faces) for m in meshes)),
                    vertices=int(sum(len(m.vertices) for m in meshes)), joints=len(joints_used),
                    influences=influences)


def frame_plan(durations: list[float], triangles: int) -> list[tuple[int, int]]:
    """Per clip of ``durations`` seconds: (measured frames, plot frames) for an original of ``triangles``
    skinned triangles. FRAMES_PER_SECOND and PLOT_FRAMES_PER_SECOND, within MAX_FRAMES and PLOT_FRAMES
    over all clips shared by duration, and fewer on big originals (each frame builds a tree of the
    deformed original: at most FRAME_TRIANGLES and PLOT_TRIANGLES triangles' worth of them)."""
    n, total = len(durations), sum(d for d in durations if d > 0)
    frame_cap = min(MAX_FRAMES, max(4 * n, FRAME_TRIANGLES // max(triangles, 1)))
    plot_cap = min(PLOT_FRAMES, max(3 * n, PLOT_TRIANGLES // max(triangles, 1)))
    out = []
    for d in durations:
        if not d > 0:
            out.append((1, 1))
            continue
        share = d / total
        count = max(2, min(int(round(d * FRAMES_PER_SECOND)) + 1, int(frame_cap * share)))
        shown = max(2, min(count, int(round(d * PLOT_FRAMES_PER_SECOND)) + 1,
                           max(int(plot_cap * share), min(PLOT_MIN_FRAMES, plot_cap // n))))
        out.append((count, shown))
    return out


def _plot_indices(count: int, shown: int) -> np.ndarray:
    return np.unique(np.rint(np.linspace(0, count - 1, shown)).astype(np.int64))


def _skinned_triangles(asset: Asset) -> int:
    return int(sum(len(m.faces) for m in asset.meshes))


def clip_frames(asset: Asset) -> list[Clip]:
    """The original's clips with measured frame times, uniform in each clip (see :func:`frame_plan`)."""
    clips = [c for c in asset.animations if c.channels]
    out = []
    for clip, (count, shown) in zip(clips, frame_plan([c.duration for c in clips], _skinned_triangles(asset))):
        out.append(Clip(index=clip.index, name=clip.name or f"clip {clip.index}", start=float(clip.start),
                        end=float(clip.end), times=np.linspace(clip.start, clip.end, count),
                        plot=_plot_indices(count, shown)))
    return out


TEST_CLIP_POSES = 6        # random poses in the clip made for a file without animation (rest at both ends)
TEST_CLIP_SECONDS = 1.0    # between two of them
TEST_CLIP_DEGREES = 45.0   # largest random joint rotation, as skinlod's default random poses
TEST_CLIP_SEED = 7         # (the table's held-out random poses are evaluate's own, seed 1000)


def random_pose_clip(asset: Asset, poses: int = TEST_CLIP_POSES, seconds: float = TEST_CLIP_SECONDS,
                   max_angle_deg: float = TEST_CLIP_DEGREES, seed: int = TEST_CLIP_SEED) -> Clip:
    """A looping clip through ``poses`` seeded random poses of every skin's joints (each rotated by a
    random axis and an angle up to ``max_angle_deg`` after its rest rotation), starting and ending in
    the rest pose: what the page plays for a file without animation."""
    joints = np.unique(np.concatenate([s.joint_nodes for s in asset.skeletons.values()]))
    rng = np.random.default_rng(seed)
    axes = rng.normal(size=(poses, len(joints), 3))
    axes /= np.maximum(np.linalg.norm(axes, axis=-1, keepdims=True), 1e-12)
    half = np.radians(rng.uniform(0.0, max_angle_deg, size=(poses, len(joints)))) / 2
    random = np.concatenate([axes * np.sin(half)[..., None], np.cos(half)[..., None]], axis=-1)
    identity = np.tile([0.0, 0.0, 0.0, 1.0], (1, len(joints), 1))
    extra = np.concatenate([identity, random, identity])
    key_times = np.arange(len(extra)) * float(seconds)
    rest = asset.node_graph.rotation[joints]
    local = quaternion_multiply(np.broadcast_to(rest, extra.shape), extra)
    [(count, shown)] = frame_plan([float(key_times[-1])], _skinned_triangles(asset))
    return Clip(index=-1, name="test poses (the file has no animation)", start=0.0, end=float(key_times[-1]),
                times=np.linspace(0.0, key_times[-1], count),
                plot=_plot_indices(count, shown), key_times=key_times, key_rotations={int(j): local[:, i] for i, j in enumerate(joints)},
                key_extra=extra)


def _test_clip_matrices(asset: Asset, skin_index: int, clip: Clip) -> np.ndarray:
    """(K, B, 4, 4) skinning matrices at ``clip.times``: the key rotations slerped, as three.js does."""
    spacing = clip.key_times[1] - clip.key_times[0]
    k = np.minimum((clip.times / spacing).astype(np.int64), len(clip.key_times) - 2)
    u = clip.times / spacing - k
    joints = list(clip.key_rotations)
    columns = [joints.index(int(n)) for n in asset.skeletons[skin_index].joint_nodes]
    extra = clip.key_extra[:, columns]
    rotations = slerp(extra[k], extra[k + 1], np.broadcast_to(u[:, None], extra[k].shape[:2]))
    return skin_matrices_with_joint_rotations(asset, skin_index, rotations)


def matched_meshes(original: SkinnedMesh, level: Asset | list[SkinnedMesh]) -> list[SkinnedMesh]:
    """The level's meshes standing for ``original`` (same name, ``<name>_LOD<i>``, or the only one): its
    skinned meshes for an Asset, else the meshes listed."""
    pool = level.meshes if isinstance(level, Asset) else list(level)
    same = [m for m in pool if m.name == original.name]
    lods = [m for m in pool if re.fullmatch(re.escape(original.name) + r"_LOD\d+", m.name or "")]
    return (same + lods) or ([pool[0]] if len(pool) == 1 and isinstance(level, Asset) else [])


def _remapped_joints(original_asset: Asset, original: SkinnedMesh, level_asset: Asset, mesh: SkinnedMesh) -> np.ndarray:
    names = original_asset.skeletons[original.skin_index].joint_names
    theirs = level_asset.skeletons[mesh.skin_index].joint_names
    if sorted(theirs) != sorted(names):
        raise InputError(f"{level_asset.path.name}: mesh '{mesh.name}' is skinned to a different skeleton than "
                         f"'{original.name}' in {original_asset.path.name}")
    index = {n: i for i, n in enumerate(names)}
    return np.array([index[n] for n in theirs], dtype=np.int64)[mesh.joints]


def file_diagonal(asset: Asset) -> float:
    """The rest bounding-box diagonal of every mesh of ``asset`` together (skinned meshes in the skin's
    rest pose, rigid parts where their nodes put them), as skinlod evaluate's whole-file rows use it."""
    points = []
    for mesh in asset.meshes:
        rest = bone_matrices(asset, mesh.skin_index)
        points.append(skin(mesh.vertices, mesh.joints, mesh.weights, rest[None])[0][np.unique(mesh.faces)])
    for mesh in asset.rigid_meshes:
        if len(mesh.faces):
            rest = posing.rest_world_matrices(asset, [int(mesh.node_indices[0])])[0]
            points.append(_moved(rest, mesh.vertices[np.unique(mesh.faces)]))
    if not points:
        raise InputError(f"{asset.path.name}: no triangle mesh to measure")
    points = np.concatenate(points)
    diagonal = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))
    if not diagonal > 0:
        raise InputError(f"{asset.path.name}: zero bounding-box diagonal in the rest pose")
    return diagonal


def frame_matrices(asset: Asset, skin_index: int, clips: list[Clip]) -> np.ndarray:
    """(F, B, 4, 4) skinning matrices at every measured frame of ``clips`` in order; the rest pose alone
    when there is no clip."""
    if not clips:
        return skin_matrices(asset, skin_index, [(None, None)])
    parts = [_test_clip_matrices(asset, skin_index, clip) if clip.key_times is not None
             else skin_matrices(asset, skin_index, [(clip.index, float(t)) for t in clip.times]) for clip in clips]
    return np.concatenate(parts)


def frame_errors(original_asset: Asset, levels: list[Asset], clips: list[Clip], *,
                 time_plot_samples: int = TIME_PLOT_SAMPLES) -> list[list[MeshErrors]]:
    """Per level, for each of its meshes: every welded vertex's distance to the deformed original in every
    measured frame (one frame for rigid parts), and for skinned meshes the two-sided RMS and max in the plot frames
    (:func:`skinlod.evaluate.pose_errors` with ``time_plot_samples`` samples)."""
    out: list[list[MeshErrors]] = [[] for _ in levels]
    diagonal = file_diagonal(original_asset)
    scale = 100.0 / diagonal
    plot = np.concatenate([c.plot + offset for c, offset in zip(clips, np.cumsum([0] + [len(c.times) for c in clips]))]) \
        if clips else np.zeros(1, dtype=np.int64)
    for original in original_asset.meshes:
        matrices = frame_matrices(original_asset, original.skin_index, clips)
        rest = bone_matrices(original_asset, original.skin_index)
        parts = []  # (level, mesh, joints, posed vertices (F, n, 3))
        for level_index, level in enumerate(levels):
            for mesh in matched_meshes(original, level):
                joints = _remapped_joints(original_asset, original, level, mesh)
                parts.append((level_index, mesh, joints, skin(mesh.vertices, joints, mesh.weights, matrices)))
        if not parts:
            continue
        sizes = np.cumsum([0] + [len(p[1].vertices) for p in parts])
        distances = np.empty((len(matrices), sizes[-1]), dtype=np.float32)
        for f in range(len(matrices)):  # one tree of the deformed original per frame, for every level
            # posed one frame at a time: all frames of a 214k-vertex original would take 240 MB
            posed_original = skin(original.vertices, original.joints, original.weights, matrices[f:f + 1])[0]
            sq, _, _ = _core.closest_points(posed_original, original.faces,
                                            np.concatenate([p[3][f] for p in parts]))
            distances[f] = np.sqrt(np.maximum(sq, 0.0)) * scale
        with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:  # the C++ queries release the GIL
            plotted = list(pool.map(lambda part: pose_errors(
                original, (part[1].vertices, part[1].faces, part[2], part[1].weights), matrices[plot],
                samples_per_pose=time_plot_samples, rest_pose=rest), parts))
        for i, ((level_index, mesh, joints, _), errors) in enumerate(zip(parts, plotted)):
            out[level_index].append(MeshErrors(mesh_index=mesh.mesh_index,
                                               vertex_percent=distances[:, sizes[i]:sizes[i + 1]],
                                               wedge_vertex=mesh.wedge_vertex, primitives=_primitives(mesh),
                                               # pose_errors' percent of this mesh's diagonal -> the file's
                                               rms=errors.rms * (errors.diagonal / diagonal),
                                               max=errors.max * (errors.diagonal / diagonal)))
    for original in original_asset.rigid_meshes:  # a rigid motion keeps distances: one frame, at rest
        if not len(original.faces):
            continue
        rest = posing.rest_world_matrices(original_asset, [int(original.node_indices[0])])[0]
        posed_original = _moved(rest, original.vertices)
        for level_index, level in enumerate(levels):
            for mesh in matched_meshes(original, level.rigid_meshes):
                sq, _, _ = _core.closest_points(posed_original, original.faces, _moved(rest, mesh.vertices))
                percent = (np.sqrt(np.maximum(sq, 0.0)) * scale).astype(np.float32)[None]
                out[level_index].append(MeshErrors(mesh_index=mesh.mesh_index, vertex_percent=percent,
                                                   wedge_vertex=mesh.wedge_vertex, primitives=_primitives(mesh)))
    return out


def _primitives(mesh: SkinnedMesh) -> dict[int, tuple[int, int]]:
    """glTF primitive index -> (first stored vertex, count): a primitive's vertices are contiguous."""
    out = {}
    for prim in np.unique(mesh.wedge_primitive):
        where = np.flatnonzero(mesh.wedge_primitive == prim)
        out[int(prim)] = (int(where[0]), len(where))
    return out


def _moved(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ matrix[:3, :3].T + matrix[:3, 3]

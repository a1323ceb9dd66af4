"""File-level simplification: a read glTF asset -> LOD geometry for every skinned mesh, timed.

This is the glue the CLI and the benchmarks share: pose sampling per skin, one decimation run per
mesh for all levels, and the mapping of every output corner to the input wedge (glTF vertex) whose
attributes it carries (UVs, colours, morph deltas), so that the writer can emit real primitives.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from skinlod.api import Level, SimplifyResult, simplify
from skinlod.io import Asset, MeshGeometry, SkinnedMesh

__all__ = ["MeshLods", "LodRun", "simplify_asset", "corner_wedges", "uv_charts"]


@dataclass
class MeshLods:
    mesh: SkinnedMesh
    result: SimplifyResult
    geometries: list[MeshGeometry]  # one per level, largest first


@dataclass
class LodRun:
    meshes: list[MeshLods]
    ratios: list[float]
    pose_labels: dict[int, list[str]]  # skin index -> labels of the example poses used
    seconds: dict[str, float] = field(default_factory=dict)  # poses, decimate
    report: list[str] = field(default_factory=list)

    def replacements(self) -> dict[int, list[MeshGeometry]]:
        """What :func:`skinlod.io.write_gltf` takes: mesh index -> levels."""
        return {m.mesh.mesh_index: m.geometries for m in self.meshes}

    def triangle_counts(self) -> list[int]:
        """Triangles of each level summed over the simplified meshes."""
        return [sum(len(m.geometries[i].faces) for m in self.meshes) for i in range(len(self.ratios))]


def uv_charts(mesh: SkinnedMesh) -> np.ndarray:
    """(m,) chart id per face: faces joined across edges where both corners share their wedges.

    A chart is a region whose glTF vertices are shared, i.e. bounded by UV/normal seams and by
    material borders. Returned ids are 0..n_charts-1.
    """
    faces, wedges = mesh.faces, mesh.face_wedges
    m = len(faces)
    k0, k1 = np.array([0, 1, 2]), np.array([1, 2, 0])
    a, b = faces[:, k0].ravel(), faces[:, k1].ravel()
    wa, wb = wedges[:, k0].ravel(), wedges[:, k1].ravel()
    swap = a > b
    lo_w = np.where(swap, wb, wa)
    hi_w = np.where(swap, wa, wb)
    # Faces meeting at an edge with the same wedge pair are in one chart (wedges imply the vertices).
    keys = np.stack([lo_w, hi_w], axis=1)
    _, group = np.unique(keys, axis=0, return_inverse=True)
    face_of = np.repeat(np.arange(m), 3)
    order = np.argsort(group, kind="stable")
    g_sorted, f_sorted = group.ravel()[order], face_of[order]
    same = g_sorted[1:] == g_sorted[:-1]
    pairs = np.stack([f_sorted[:-1][same], f_sorted[1:][same]], axis=1)
    parent = np.arange(m)

    def find(x: int) -> int:
        root = x
        while parent[root] != root:
            root = parent[root]
        while parent[x] != root:
            parent[x], x = root, parent[x]
        return root

    for f, g in pairs.tolist():
        rf, rg = find(f), find(g)
        if rf != rg:
            parent[max(rf, rg)] = min(rf, rg)
    roots = np.array([find(f) for f in range(m)], dtype=np.int64)
    return np.unique(roots, return_inverse=True)[1].ravel()


def corner_wedges(mesh: SkinnedMesh, level: Level, charts: np.ndarray | None = None) -> np.ndarray:
    """(m', 3) input wedge for every corner of the level's faces.

    An output face is an input face whose corners moved to the surviving vertices. Each corner takes
    the surviving vertex's wedge in the same chart as the face (so UVs stay continuous inside a chart
    and seams stay seams); where the survivor has no wedge in that chart, the face's own original
    corner wedge.
    """
    if charts is None:
        charts = uv_charts(mesh)
    n_charts = int(charts.max()) + 1 if len(charts) else 1
    # (vertex, chart) -> a wedge of that vertex in that chart.
    corner_key = mesh.faces.ravel() * n_charts + np.repeat(charts, 3)
    keys, first = np.unique(corner_key, return_index=True)
    key_wedge = mesh.face_wedges.ravel()[first]

    src_face = level.source_face
    survivor = level.source_vertex[level.faces]  # (m', 3) input vertex of each output corner
    want = survivor * n_charts + charts[src_face][:, None]
    pos = np.clip(np.searchsorted(keys, want), 0, len(keys) - 1)
    found = keys[pos] == want
    return np.where(found, key_wedge[pos], mesh.face_wedges[src_face])


def level_geometry(mesh: SkinnedMesh, level: Level, charts: np.ndarray) -> MeshGeometry:
    return MeshGeometry(
        vertices=level.vertices,
        faces=level.faces,
        joints=level.joints,
        weights=level.weights,
        face_primitive=mesh.face_primitive[level.source_face],
        face_wedges=corner_wedges(mesh, level, charts),
    )


def simplify_asset(
    asset: Asset,
    ratios: Sequence[float],
    *,
    poses: str = "auto",
    method: str = "skinlod",
    max_influences: int | None = 4,
    progress: Callable[[str, int, int], None] | None = None,
    **options,
) -> LodRun:
    """Simplify every skinned mesh of ``asset`` to each ratio in ONE decimation run per mesh.

    ``poses`` is a pose spec (see :func:`skinlod.poses.parse_pose_spec`); "auto" takes 16 frames of the
    file's animations, or 16 seeded random poses (45 degrees) when it has none.
    ``progress(mesh_name, done, expected)`` is forwarded from the decimater.
    """
    from skinlod.poses import parse_pose_spec

    spec = poses
    if spec == "auto":
        spec = "anim:16" if asset.animations else "random:16:45"
    run = LodRun(meshes=[], ratios=[float(r) for r in ratios], pose_labels={})
    t0 = time.perf_counter()
    pose_sets = {}
    for mesh in asset.meshes:
        if mesh.skin_index not in pose_sets:
            pose_sets[mesh.skin_index] = parse_pose_spec(spec, asset, mesh.skin_index)
            run.pose_labels[mesh.skin_index] = list(pose_sets[mesh.skin_index].labels)
    run.seconds["poses"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    for mesh in asset.meshes:
        callback = None
        if progress is not None:
            callback = lambda done, expected, name=mesh.name: progress(name, done, expected)  # noqa: E731
        result = simplify(
            mesh.vertices, mesh.faces, mesh.joints, mesh.weights, pose_sets[mesh.skin_index].matrices,
            levels=list(run.ratios), method=method, max_influences=max_influences, progress=callback, **options,
        )
        charts = uv_charts(mesh)
        geometries = [level_geometry(mesh, lv, charts) for lv in result.levels]
        run.meshes.append(MeshLods(mesh=mesh, result=result, geometries=geometries))
        run.report += [f"{mesh.name}: {line}" for line in mesh.report + result.report]
    run.seconds["decimate"] = time.perf_counter() - t0
    return run

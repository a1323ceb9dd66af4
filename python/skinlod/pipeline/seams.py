"""Seams and wedges: which corners of the input share their attributes, and where the charts end.

Owns the corner groups (a glTF vertex's attribute set up to duplicates, split at hard normal edges on
request), the charts they bound (UV islands and material regions), the adjacency inside a chart, and the
mapping of a level's corners back to input wedges (:func:`corner_wedges`).
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from skinlod.api import Level
from skinlod.components import connected_components
from skinlod.io import SkinnedMesh
from skinlod.rows import unique_rows

# Wedge attributes that do not make seams by default: the writer recomputes normals (and rebuilds
# tangents) from the simplified geometry, so their splits need not survive; see corner_groups.
SHADING_ATTRIBUTES = ("NORMAL", "TANGENT")


def corner_groups(mesh: SkinnedMesh, normal_crease_deg: float | None = None,
                  ignore: dict[str, np.ndarray] | None = None, exclude: Sequence[str] = ()) -> np.ndarray:
    """(m, 3) int64 label per face corner: its wedge up to duplicates, what ``simplify(corner_groups=)`` takes.

    Two wedges (glTF vertices) of one welded vertex get the same label when they are in the same
    primitive (material) and carry the same values of every attribute that matters: UVs, colours and
    other custom attributes, and the deltas of every morph target. Exporters store duplicates (the Fox
    stores every corner as its own vertex), which would otherwise make every edge a seam. Normals and
    tangents are left out (the writer recomputes them), unless ``normal_crease_deg`` is given: then
    wedges whose normals differ by more than that angle are kept apart too (hard edges stay seams).
    ``ignore``: attribute name -> (w,) bool, wedges whose value of that attribute does not matter (a UV
    set no texture of their material reads, see :mod:`.seam_sets`); ``exclude``: attributes left out
    altogether (the priced ones, for the walls of a priced-seam run).
    """
    columns = [mesh.wedge_vertex[:, None].astype(np.float64), mesh.wedge_primitive[:, None].astype(np.float64)]
    for name in sorted(mesh.wedge_attributes):
        if name in SHADING_ATTRIBUTES or name in exclude:
            continue
        values = np.nan_to_num(mesh.wedge_attributes[name], nan=np.inf)
        unused = (ignore or {}).get(name)
        columns.append(values if unused is None else np.where(unused[:, None], 0.0, values))
    for target in mesh.morph_targets:
        for name in sorted(target):
            if name not in SHADING_ATTRIBUTES:
                columns.append(np.asarray(target[name], dtype=np.float64))
    keys = np.concatenate(columns, axis=1)
    _, label = unique_rows(keys, return_inverse=True)
    label = label.ravel().astype(np.int64)
    normals = mesh.wedge_attributes.get("NORMAL")
    if normal_crease_deg is not None and normals is not None:
        label = _split_by_normal(label, normals, float(normal_crease_deg))
    return label[mesh.face_wedges]


def _split_by_normal(label: np.ndarray, normals: np.ndarray, crease_deg: float) -> np.ndarray:
    """Labels split further where a group's normals differ by more than the crease angle (greedy)."""
    cos_limit = np.cos(np.radians(crease_deg))
    unit = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-30)
    unit = np.nan_to_num(unit)
    out = label.copy()
    next_label = int(label.max()) + 1 if len(label) else 0
    order = np.argsort(label, kind="stable")
    starts = np.flatnonzero(np.r_[True, label[order][1:] != label[order][:-1]])
    for start, end in zip(starts, np.r_[starts[1:], len(order)]):
        members = order[start:end]
        if len(members) < 2:
            continue
        representatives: list[tuple[np.ndarray, int]] = [(unit[members[0]], int(label[members[0]]))]
        for w in members[1:]:
            for normal, lab in representatives:
                if normal @ unit[w] >= cos_limit:
                    out[w] = lab
                    break
            else:
                representatives.append((unit[w], next_label))
                out[w] = next_label
                next_label += 1
    return out


def uv_charts(mesh: SkinnedMesh, groups: np.ndarray | None = None) -> np.ndarray:
    """(m,) chart id per face: faces joined across edges where both corners share their wedges.

    A chart is a region whose glTF vertices are shared, i.e. bounded by UV seams and by material
    borders. ``groups`` are the corner labels that decide "shared" (default :func:`corner_groups`,
    so that duplicated glTF vertices do not split charts). Returned ids are 0..n_charts-1.
    """
    faces = mesh.faces
    wedges = corner_groups(mesh) if groups is None else groups
    m = len(faces)
    k0, k1 = np.array([0, 1, 2]), np.array([1, 2, 0])
    a, b = faces[:, k0].ravel(), faces[:, k1].ravel()
    wa, wb = wedges[:, k0].ravel(), wedges[:, k1].ravel()
    swap = a > b
    lo_w = np.where(swap, wb, wa)
    hi_w = np.where(swap, wa, wb)
    # Faces meeting at an edge with the same wedge pair are in one chart (wedges imply the vertices).
    keys = np.stack([lo_w, hi_w], axis=1)
    _, group = unique_rows(keys, return_inverse=True)
    face_of = np.repeat(np.arange(m), 3)
    order = np.argsort(group, kind="stable")
    g_sorted, f_sorted = group.ravel()[order], face_of[order]
    same = g_sorted[1:] == g_sorted[:-1]
    pairs = np.stack([f_sorted[:-1][same], f_sorted[1:][same]], axis=1)
    roots = connected_components(m, pairs)
    return np.unique(roots, return_inverse=True)[1].ravel()


def corner_wedges(mesh: SkinnedMesh, level: Level, charts: np.ndarray | None = None) -> np.ndarray:
    """(m', 3) input wedge for every corner of the level's faces.

    An output face is an input face whose corners moved to the surviving vertices. Each output vertex
    stands for the input vertices merged into it (``level.vertex_map``); a corner takes, among those
    that have a wedge in the face's chart, the wedge of the one NEAREST to the output vertex's (new)
    position. So UVs stay continuous inside a chart (one wedge per output vertex and chart), seams
    stay seams, and a vertex that optimal placement moved onto where another input vertex was takes
    that vertex's UV rather than the UV of the vertex it grew from. Where no merged vertex has a wedge
    in the chart (only after non-manifold splits), the survivor's wedge in the chart, else the face's
    own original corner wedge.
    """
    if charts is None:
        charts = uv_charts(mesh)
    n_charts = int(charts.max()) + 1 if len(charts) else 1
    corner_vertex = mesh.faces.ravel()
    corner_chart = np.repeat(charts, 3)
    corner_wedge = mesh.face_wedges.ravel()
    src_face = level.source_face
    want = level.faces * n_charts + charts[src_face][:, None]

    # (output vertex, chart) -> wedge of the nearest merged input vertex with a corner in that chart.
    out_vertex = level.vertex_map[corner_vertex]
    merged = out_vertex >= 0
    distance = np.linalg.norm(mesh.vertices[corner_vertex[merged]] - level.vertices[out_vertex[merged]], axis=1)
    key = out_vertex[merged] * n_charts + corner_chart[merged]
    order = np.lexsort((distance, key))
    key_sorted = key[order]
    first = np.concatenate([[True], key_sorted[1:] != key_sorted[:-1]]) if len(key_sorted) else np.zeros(0, bool)
    near_keys, near_wedge = key_sorted[first], corner_wedge[merged][order][first]

    # Fallback: (input vertex, chart) -> a wedge of that vertex in that chart, for the survivor.
    input_key = corner_vertex * n_charts + corner_chart
    keys, first_corner = np.unique(input_key, return_index=True)
    key_wedge = corner_wedge[first_corner]
    survivor_want = level.source_vertex[level.faces] * n_charts + charts[src_face][:, None]
    pos = np.clip(np.searchsorted(keys, survivor_want), 0, len(keys) - 1)
    fallback = np.where(keys[pos] == survivor_want, key_wedge[pos], mesh.face_wedges[src_face])

    if len(near_keys) == 0:
        return fallback
    pos = np.clip(np.searchsorted(near_keys, want), 0, len(near_keys) - 1)
    return np.where(near_keys[pos] == want, near_wedge[pos], fallback)


def chart_neighbours(mesh: SkinnedMesh, groups: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Directed pairs (a, b) of input faces sharing an edge whose two ends have the same corner groups
    on both faces (the adjacency :func:`uv_charts` joins; seam edges excluded), both directions."""
    m = len(mesh.faces)
    k0, k1 = np.array([0, 1, 2]), np.array([1, 2, 0])
    ga, gb = groups[:, k0].ravel(), groups[:, k1].ravel()
    keys = np.stack([np.minimum(ga, gb), np.maximum(ga, gb)], axis=1)
    _, edge = unique_rows(keys, return_inverse=True)
    edge = edge.ravel()
    face_of = np.repeat(np.arange(m), 3)
    order = np.argsort(edge, kind="stable")
    e_sorted, f_sorted = edge[order], face_of[order]
    same = (e_sorted[1:] == e_sorted[:-1]) & (f_sorted[1:] != f_sorted[:-1])
    a, b = f_sorted[:-1][same], f_sorted[1:][same]
    return np.concatenate([a, b]), np.concatenate([b, a])


def seam_vertices(faces: np.ndarray, groups: np.ndarray, n_vertices: int) -> np.ndarray:
    """(n,) bool: the vertices on a seam of ``groups`` (corners of one vertex with different labels).
    With the texture's groups, the refit keeps them and their neighbours on each level where they are:
    moving one drags the texture of the charts that meet there."""
    first = np.full(n_vertices, -1, dtype=np.int64)
    flat_v, flat_g = faces.ravel(), groups.ravel()
    first[flat_v[::-1]] = flat_g[::-1]  # one label per vertex (its first corner's)
    on_seam = np.zeros(n_vertices, dtype=bool)
    on_seam[flat_v[flat_g != first[flat_v]]] = True
    return on_seam

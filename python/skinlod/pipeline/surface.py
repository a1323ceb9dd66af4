"""The original surface as the source of attribute values: closest points, per chart and seam sector.

Owns the interpolation of every output corner's UVs, colours and morph-target deltas from the input's
rest surface (:func:`interpolate_corner_attributes`) and the exact point-triangle closest point it is
built on (:func:`closest_on_triangles`, also used by the checks in :mod:`skinlod.attributes`).
"""
from __future__ import annotations

import numpy as np

from skinlod import _core
from skinlod.components import connected_components
from skinlod.io import SkinnedMesh
from skinlod.rows import unique_rows

from .seams import chart_neighbours

# Vertex attributes that are interpolated (besides every morph-target delta); others (NORMAL: recomputed,
# TANGENT: rebuilt, custom "_NAME" attributes, which may be ids) are copied from the corner's wedge.
INTERPOLATED_PREFIXES = ("TEXCOORD_", "COLOR_")
# A corner's sector's closest point is preferred to its chart's unless farther by more than this x the
# bounding-box diagonal (see interpolate_corner_attributes); uv_distortion's tolerance.
SIDE_TOLERANCE = 0.0025


def interpolated_attribute_names(mesh: SkinnedMesh) -> list[str]:
    """The vertex attributes of ``mesh`` that :func:`interpolate_corner_attributes` interpolates."""
    return sorted(n for n in mesh.wedge_attributes if n.startswith(INTERPOLATED_PREFIXES))


def corner_keys(mesh: SkinnedMesh, faces: np.ndarray, source_face: np.ndarray, face_wedges: np.ndarray,
                charts: np.ndarray, groups: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The (output vertex, chart of its face, wedge group of its input wedge) of every output corner:
    ``(key_rows (k, 3), key_of_corner (m' * 3,))``. Corners with one key are one attribute value (the
    same vertex in the same seam sector), so seams stay closed."""
    wedge_group = np.full(len(mesh.wedge_vertex), -1, dtype=np.int64)
    wedge_group[mesh.face_wedges.ravel()] = np.asarray(groups, dtype=np.int64).ravel()
    corner_rows = np.stack([np.asarray(faces, dtype=np.int64).ravel(),
                            np.repeat(np.asarray(charts, dtype=np.int64)[np.asarray(source_face, dtype=np.int64)], 3),
                            wedge_group[np.asarray(face_wedges, dtype=np.int64).ravel()]], axis=1)
    key_rows, key_of_corner = unique_rows(corner_rows, return_inverse=True)
    return key_rows, key_of_corner.ravel()


def closest_in_charts(tri: np.ndarray, face_chart: np.ndarray, points: np.ndarray, point_chart: np.ndarray):
    """Each point's closest point among the triangles ``tri`` (m, 3, 3) of its own chart:
    ``(squared distance, face, barycentrics)`` as ``skinlod._core.closest_points``. One tree for every
    chart: chart k's faces and points are moved k x a spacing of three times the scene's extent along
    x, so that no point can reach another chart."""
    lo = np.minimum(tri.reshape(-1, 3).min(axis=0), points.min(axis=0))
    hi = np.maximum(tri.reshape(-1, 3).max(axis=0), points.max(axis=0))
    extent = float(np.linalg.norm(hi - lo))
    spacing = 3.0 * extent if extent > 0 else 1.0
    soup = tri - lo
    soup[:, :, 0] += (np.asarray(face_chart) * spacing)[:, None]
    query = points - lo
    query[:, 0] += np.asarray(point_chart) * spacing
    return _core.closest_points(soup.reshape(-1, 3), np.arange(3 * len(tri), dtype=np.int64).reshape(-1, 3), query)


def interpolate_corner_attributes(mesh: SkinnedMesh, vertices: np.ndarray, faces: np.ndarray,
                                  source_face: np.ndarray, face_wedges: np.ndarray, charts: np.ndarray,
                                  groups: np.ndarray, vertex_map: np.ndarray | None = None
                                  ) -> tuple[dict[str, np.ndarray], list[dict[str, np.ndarray]] | None]:
    """Per-corner attribute values of a level, interpolated on the input surface.

    ``vertices`` / ``faces`` are the level's, ``source_face`` its input face per output face,
    ``face_wedges`` the input wedge each output corner maps to (its seam sector), ``charts`` /
    ``groups`` the input's :func:`uv_charts` and :func:`corner_groups` (the same labels), ``vertex_map``
    the output vertex each input vertex merged into (``Level.vertex_map``).

    Each output corner takes the input's value at the CLOSEST POINT of the original rest surface to
    its vertex, among the faces of its own chart (the chart of its face: same primitive, same UV
    island), barycentric over that input face's corner wedges: UVs (``TEXCOORD_n``), colours
    (``COLOR_n``) and the deltas of every morph target (POSITION / NORMAL / TANGENT). The question is
    asked once per (output vertex, chart, wedge group of the corner), so the corners of one vertex in
    one seam sector get identical values and seams stay closed.

    The side of a seam. A chart can meet itself along a seam (a sleeve cut open: CesiumMan has 132 such
    edges), where one surface point has a UV on each side, and a vertex on or a hair across such a
    seam would be given the other side's UV by the closest point alone. So the corner's SECTOR decides
    first: the input corners merged into its output vertex with its group, joined through the input
    faces that two merged corners share (the faces along a seam on one side; both sides never share
    a face), and the input faces touching them. The closest point among those faces is taken, unless
    the chart has a point nearer by more than ``SIDE_TOLERANCE`` x the bounding-box diagonal (the vertex
    moved beyond the faces it was made of): then the chart's.

    All charts are answered by ONE closest-point tree (``skinlod._core.closest_points``): each chart's
    faces and queries are translated by their own offset, more than twice the scene's extent apart, so
    no query can reach another chart. Returns ``(corner_attributes, corner_morph_deltas)`` for
    :class:`skinlod.io.MeshGeometry` (name -> (m', 3, c), and per target name -> (m', 3, 3)); ``{}`` and
    None when the mesh has nothing to interpolate.
    """

    names = interpolated_attribute_names(mesh)
    columns: list[np.ndarray] = [mesh.wedge_attributes[n] for n in names]
    morph_names = [sorted(target) for target in mesh.morph_targets]
    columns += [np.asarray(target[n], dtype=np.float64) for target, ns in zip(mesh.morph_targets, morph_names)
                for n in ns]
    if not columns:
        return {}, None
    table = np.concatenate(columns, axis=1)
    faces = np.asarray(faces, dtype=np.int64)
    vertices = np.asarray(vertices, dtype=np.float64)
    charts = np.asarray(charts, dtype=np.int64)
    groups = np.asarray(groups, dtype=np.int64)
    m_out = len(faces)

    key_rows, key_of_corner = corner_keys(mesh, faces, source_face, face_wedges, charts, groups)
    points = vertices[key_rows[:, 0]]

    tri = mesh.vertices[mesh.faces]  # (m, 3, 3)
    sq, face, bary = closest_in_charts(tri, charts, points, key_rows[:, 1])

    # The sector's closest point, where it is not much farther than the chart's.
    if vertex_map is not None:
        # The output vertex of every input corner: its vertex's, or where its face survived, that face's
        # corner (a vertex duplicated to keep non-manifold faces has several).
        corner_out = np.asarray(vertex_map, dtype=np.int64)[mesh.faces.ravel()]
        corner_out.reshape(-1, 3)[np.asarray(source_face)] = faces
        sector_sq, sector_face, sector_bary = _sector_closest(mesh, tri, points, key_rows, charts, groups,
                                                              corner_out)
        diagonal = float(np.linalg.norm(np.ptp(mesh.vertices, axis=0)))
        use = np.sqrt(sector_sq) <= np.sqrt(sq) + SIDE_TOLERANCE * diagonal  # False where no sector face (inf)
        face = np.where(use, sector_face, face)
        bary = np.where(use[:, None], sector_bary, bary)

    values = np.einsum("kj,kjc->kc", bary, table[mesh.face_wedges[face]])[key_of_corner].reshape(m_out, 3, -1)
    corner_attributes: dict[str, np.ndarray] = {}
    start = 0
    for name, column in zip(names, columns):
        corner_attributes[name] = values[:, :, start:start + column.shape[1]]
        start += column.shape[1]
    corner_morph: list[dict[str, np.ndarray]] | None = [] if mesh.morph_targets else None
    for ns in morph_names:
        deltas = {}
        for name in ns:
            deltas[name] = values[:, :, start:start + 3]
            start += 3
        corner_morph.append(deltas)
    return corner_attributes, corner_morph


def _sector_closest(mesh: SkinnedMesh, tri: np.ndarray, points: np.ndarray, key_rows: np.ndarray,
                    charts: np.ndarray, groups: np.ndarray, corner_out: np.ndarray):
    """Per key (output vertex, chart, group): the closest point among the input faces of its sector
    (see :func:`interpolate_corner_attributes`); ``corner_out`` is the output vertex of every input
    corner (-1: none). Returns (squared distance (k,), inf where the sector has no face; face (k,);
    barycentric (k, 3))."""

    count = len(key_rows)
    out_sq = np.full(count, np.inf)
    out_face = np.zeros(count, dtype=np.int64)
    out_bary = np.zeros((count, 3))
    in_v = corner_out
    selected = np.nonzero(in_v >= 0)[0]
    if selected.size == 0:
        return out_sq, out_face, out_bary
    in_rows = np.stack([in_v[selected], charts[selected // 3], groups.ravel()[selected]], axis=1)
    nodes, inverse = unique_rows(np.concatenate([in_rows, key_rows]), return_inverse=True)
    inverse = inverse.ravel()
    node_in, node_key = inverse[:len(selected)], inverse[len(selected):]
    # Two corners of one input face merged into the same output vertex: the same sector.
    position = np.full(3 * len(mesh.faces), -1)
    position[selected] = np.arange(len(selected))
    per_face = position.reshape(-1, 3)
    a_parts, b_parts = [], []
    for i, j in ((0, 1), (1, 2), (2, 0)):
        both = (per_face[:, i] >= 0) & (per_face[:, j] >= 0)
        pa, pb = per_face[both, i], per_face[both, j]
        same = in_v[selected[pa]] == in_v[selected[pb]]
        a_parts.append(node_in[pa[same]])
        b_parts.append(node_in[pb[same]])
    label = connected_components(len(nodes), np.stack([np.concatenate(a_parts), np.concatenate(b_parts)], axis=1))
    # (sector, input face) pairs, grown by one ring of faces across edges that are not seams (so never
    # onto the other side of a seam), then each key's candidates.
    pairs = unique_rows(np.stack([label[node_in], selected // 3], axis=1))
    f_a, f_b = chart_neighbours(mesh, groups)
    order = np.argsort(f_a, kind="stable")
    f_a, f_b = f_a[order], f_b[order]
    lo_n, hi_n = np.searchsorted(f_a, pairs[:, 1], side="left"), np.searchsorted(f_a, pairs[:, 1], side="right")
    grow = np.repeat(np.arange(len(pairs)), hi_n - lo_n)
    step = np.arange(grow.size) - np.repeat(np.cumsum(hi_n - lo_n) - (hi_n - lo_n), hi_n - lo_n)
    grown = np.stack([pairs[grow, 0], f_b[lo_n[grow] + step]], axis=1)
    pairs = unique_rows(np.concatenate([pairs, grown]))
    want = label[node_key]
    starts = np.searchsorted(pairs[:, 0], want, side="left")
    counts = np.searchsorted(pairs[:, 0], want, side="right") - starts
    owner = np.repeat(np.arange(count), counts)
    if owner.size == 0:
        return out_sq, out_face, out_bary
    offsets = np.arange(owner.size) - np.repeat(np.cumsum(counts) - counts, counts)
    candidate = pairs[starts[owner] + offsets, 1]
    d2, bary = closest_on_triangles(points[owner], tri[candidate, 0], tri[candidate, 1], tri[candidate, 2])
    order = np.lexsort((d2, owner))
    keep = order[np.r_[True, owner[order][1:] != owner[order][:-1]]]
    out_sq[owner[keep]] = d2[keep]
    out_face[owner[keep]] = candidate[keep]
    out_bary[owner[keep]] = bary[keep]
    return out_sq, out_face, out_bary


def closest_on_triangles(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest points of p (k, 3) on triangles (a, b, c) (k, 3 each), row by row (Ericson, Real-Time
    Collision Detection 5.1.5): (squared distances (k,), barycentric coordinates (k, 3))."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    k = len(p)
    bary = np.zeros((k, 3))
    done = np.zeros(k, dtype=bool)

    def put(mask, u, v, w):
        nonlocal done
        mask = mask & ~done
        bary[mask] = np.stack([u, v, w], axis=1)[mask]
        done |= mask

    one, zero = np.ones(k), np.zeros(k)
    with np.errstate(divide="ignore", invalid="ignore"):
        put((d1 <= 0) & (d2 <= 0), one, zero, zero)                       # vertex a
        put((d3 >= 0) & (d4 <= d3), zero, one, zero)                      # vertex b
        t = d1 / (d1 - d3)
        put((vc <= 0) & (d1 >= 0) & (d3 <= 0), 1 - t, t, zero)           # edge ab
        put((d6 >= 0) & (d5 <= d6), zero, zero, one)                      # vertex c
        t = d2 / (d2 - d6)
        put((vb <= 0) & (d2 >= 0) & (d6 <= 0), 1 - t, zero, t)           # edge ac
        t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        put((va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0), zero, 1 - t, t)  # edge bc
        denom = va + vb + vc
        v, w = vb / denom, vc / denom
        put(np.ones(k, dtype=bool), 1 - v - w, v, w)                      # inside
    bary = np.nan_to_num(bary, nan=1.0 / 3.0)
    x = bary[:, :1] * a + bary[:, 1:2] * b + bary[:, 2:] * c
    return np.einsum("ij,ij->i", p - x, p - x), bary

"""Shading attributes of a rebuilt primitive: corner normals and MikkTSpace-convention tangents.

Owns the geometry the writer derives from the simplified surface rather than copying from the input:
normals averaged around each vertex (hard edges kept where the source normals differ) and tangents
rebuilt from normals and UVs.
"""
from __future__ import annotations

import numpy as np

from skinlod.rows import row_groups

def recomputed_normals(vertices: np.ndarray, faces: np.ndarray, corner_source_normals: np.ndarray,
                       weighting: str = "area", corner_wedges: np.ndarray | None = None) -> np.ndarray:
    """Corner normals (m*3, 3) averaged over the faces around each vertex, smoothed only among corners
    whose source normals were equal (so hard edges stay hard), each face oriented like its corner's
    source normal. ``corner_source_normals`` (m*3,3) may hold NaN rows (no source normal: the face's
    winding decides). ``weighting``: "area" (face area) or "angle" (the corner's angle: independent of
    how polygons were triangulated; what COLLADA2GLTF and Blender use). ``corner_wedges`` (m*3,) int,
    optional: the source wedge each corner's normal was read from; the same result, sooner."""
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    face_normals = np.cross(b - a, c - a)  # length = twice the area
    if weighting == "angle":
        unit = face_normals / np.maximum(np.sqrt(_dot(face_normals, face_normals))[:, None], 1e-300)
        # Corner k's edges: to the next corner and (negated) the edge arriving from the previous one.
        edges = (b - a, c - b, a - c)
        lengths = [np.sqrt(_dot(e, e)) for e in edges]
        cosine = np.empty((len(faces), 3))
        for k in range(3):
            cosine[:, k] = -_dot(edges[k], edges[k - 1]) / np.maximum(lengths[k] * lengths[k - 1], 1e-300)
        corner_weight = np.arccos(np.clip(cosine, -1.0, 1.0)).ravel()
        corner_face_normals = np.repeat(unit, 3, axis=0) * corner_weight[:, None]
    else:
        corner_face_normals = np.repeat(face_normals, 3, axis=0)
    group = _smoothing_groups(faces.ravel(), corner_source_normals, corner_wedges)
    # A face wound against its corner's source normal (back-to-back double-sided cards, flipped authoring)
    # counts with that normal's orientation, so such contributions do not cancel or flip the result.
    against = _dot(corner_face_normals, np.nan_to_num(corner_source_normals)) < 0
    corner_face_normals[against] *= -1
    # Sums, lengths and unit normals per group (a few times fewer rows than corners), then per corner.
    sums = np.stack([np.bincount(group, weights=corner_face_normals[:, i]) for i in range(3)], axis=1)
    magnitude = np.bincount(group, weights=np.sqrt(_dot(corner_face_normals, corner_face_normals)))
    length = np.sqrt(_dot(sums, sums))
    # Cancelled or degenerate (zero-area) neighbourhoods keep the source normal, else +z.
    usable = (length > 1e-9 * magnitude) & (length > 0)
    group_normal = sums / np.where(length > 0, length, 1.0)[:, None]
    out = group_normal[group]
    lost = np.flatnonzero(~usable[group])
    if lost.size:
        fallback = corner_source_normals[lost]
        fallback = np.where(np.isfinite(fallback), fallback, 0.0)
        fallback[~np.any(fallback != 0, axis=1)] = (0.0, 0.0, 1.0)
        out[lost] = fallback
    return out


def _dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Row-wise dot products of (n, 3) arrays, summed left to right (as ``np.sum(x * y, axis=1)``)."""
    return x[:, 0] * y[:, 0] + x[:, 1] * y[:, 1] + x[:, 2] * y[:, 2]


def _smoothing_groups(corner_vertex: np.ndarray, corner_source_normals: np.ndarray,
                      corner_wedges: np.ndarray | None) -> np.ndarray:
    """(m*3,) labels of the corners grouped by (vertex, source normal); only the partition matters
    (the sums per group run in corner order whatever the labels)."""
    def by_rows(vertex, normals):
        return row_groups(np.column_stack([vertex.astype(np.float64), np.nan_to_num(normals + 0.0, nan=9.0)]))

    wedges = None if corner_wedges is None else np.asarray(corner_wedges, dtype=np.int64)
    if wedges is not None and len(wedges) and wedges.min() >= 0:
        # Corners of one wedge share its normal, and a wedge sits at one vertex (checked: a level's
        # corners could take wedges of a vertex merged elsewhere): group the wedges, a few times
        # fewer rows than corners.
        vertex_of = np.full(int(wedges.max()) + 1, -1, dtype=np.int64)
        vertex_of[wedges] = corner_vertex  # repeated wedges: any of their corners' (checked next)
        if np.array_equal(vertex_of[wedges], corner_vertex):
            some_corner = np.full(len(vertex_of), -1, dtype=np.int64)
            some_corner[wedges] = np.arange(len(wedges))  # any: a wedge's corners share its normal
            used = np.flatnonzero(some_corner >= 0)
            label = np.zeros(len(vertex_of), dtype=np.int64)
            label[used] = by_rows(vertex_of[used], corner_source_normals[some_corner[used]])
            return label[wedges]
    return by_rows(corner_vertex, corner_source_normals)


def face_corner_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(m*3, 3) every corner's own face's unit normal (by its winding); +z for degenerate faces."""
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    normal = np.cross(b - a, c - a)
    length = np.linalg.norm(normal, axis=1, keepdims=True)
    unit = np.where(length > 0, normal / np.where(length > 0, length, 1.0), np.array([0.0, 0.0, 1.0]))
    return np.repeat(unit, 3, axis=0)


def rebuilt_tangents(positions: np.ndarray, faces: np.ndarray, normals: np.ndarray, uvs: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """MikkTSpace-convention tangents of an indexed triangle mesh.

    ``positions`` (n,3), ``faces`` (m,3) into them, ``normals`` (n,3) (the vertex normals the tangents
    go with), ``uvs`` (n,2) glTF texture coordinates (origin at the image's top left). Returns
    ``(tangents (n',4), faces (m,3) into the n' vertices, origin (n',))``: vertex i' is a copy of input
    vertex ``origin[i']``; a vertex used by faces of both handedness (a mirrored UV layout meeting
    itself) is split in two, one per sign, as MikkTSpace does.

    As MikkTSpace (Mikkelsen 2008, mikktspace.c): each face's tangent is its UV derivative dP/du,
    normalised; at each corner it is projected into the plane of the vertex normal, normalised and
    weighted by the corner's angle (between the two edges, also projected); the sum over the faces
    of the vertex with the same handedness is normalised (Gram-Schmidt against the normal). The
    handedness of a face is the sign of its UV area with V pointing up (MikkTSpace's texture space;
    glTF's V points down, so on glTF UVs the sign is that of the negated area: what three.js'
    ``computeMikkTSpaceTangents(negateSign=true)`` and Blender's exporter write), stored in w so that
    ``bitangent = cross(normal, tangent.xyz) * w`` points along -dP/dv, as the glTF spec defines it.

    Where it differs from the reference implementation: (1) MikkTSpace groups the faces around a
    vertex into fans connected through shared edges and gives each fan its own tangent; here all faces
    of one vertex with the same handedness share one, which differs where a vertex's faces of one sign
    are separated by faces of the other (UV fold-overs a simplification left; against mikktspace-wasm
    1.1.1 on the corners of CesiumMan, Rocketbox and the male base mesh as read, and CesiumMan at
    25 %: within 0.04 degrees, same w everywhere; Rocketbox at 25 %: 2 % of corners off by more than a
    degree, p99 3.6, max 26, all but 6 at such vertices); (2) vertices are identified by equal (position, normal, UV), like
    MikkTSpace's own welding, but never merged across the given indices; (3) a face with zero UV area
    or zero UV derivative contributes nothing (MikkTSpace gives such "degenerate" faces the tangent
    of a neighbouring group) and a vertex with no usable face gets any unit vector orthogonal to its
    normal, w = +1; (4) double precision throughout (MikkTSpace: float).
    """
    positions = np.asarray(positions, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    n = len(positions)
    unit_normals = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    st = np.column_stack([uvs[:, 0], -uvs[:, 1]])  # MikkTSpace's texture space: V up
    p = positions[faces]  # (m,3,3)
    t = st[faces]
    d1, d2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    t21, t31 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    area = t21[:, 0] * t31[:, 1] - t21[:, 1] * t31[:, 0]
    v_os = t31[:, 1:2] * d1 - t21[:, 1:2] * d2  # area x dP/ds
    length = np.linalg.norm(v_os, axis=1)
    usable = (area != 0) & (length > 0) & np.isfinite(area)
    face_tangent = np.where(usable[:, None], v_os * (np.sign(area) / np.where(length > 0, length, 1.0))[:, None], 0.0)
    orient = area > 0

    corner_normal = unit_normals[faces].reshape(-1, 3)
    corner_tangent = np.repeat(face_tangent, 3, axis=0)
    corner_tangent -= np.sum(corner_tangent * corner_normal, axis=1, keepdims=True) * corner_normal
    corner_tangent /= np.maximum(np.linalg.norm(corner_tangent, axis=1, keepdims=True), 1e-300)
    to_next = (np.roll(p, -1, axis=1) - p).reshape(-1, 3)
    to_prev = (np.roll(p, 1, axis=1) - p).reshape(-1, 3)
    for edge in (to_next, to_prev):
        edge -= np.sum(edge * corner_normal, axis=1, keepdims=True) * corner_normal
        edge /= np.maximum(np.linalg.norm(edge, axis=1, keepdims=True), 1e-300)
    angle = np.arccos(np.clip(np.sum(to_next * to_prev, axis=1), -1.0, 1.0))

    # Degenerate faces take, per corner, the handedness most usable faces of that vertex have (else +).
    corner_vertex = faces.ravel()
    corner_orient = np.repeat(orient, 3)
    corner_usable = np.repeat(usable, 3)
    votes = np.bincount(corner_vertex[corner_usable], weights=np.where(corner_orient[corner_usable], 1.0, -1.0),
                        minlength=n)
    corner_orient = np.where(corner_usable, corner_orient, votes[corner_vertex] >= 0)

    # Accumulate per (equal position, normal, UV) and handedness; emit per (vertex, handedness).
    identity = row_groups(np.column_stack([positions, unit_normals, uvs[:, :2]]))
    accumulate = identity[corner_vertex] * 2 + corner_orient
    sums = np.zeros((2 * (int(identity.max(initial=0)) + 1), 3))
    np.add.at(sums, accumulate, corner_tangent * (angle * corner_usable)[:, None])
    out_key, new_corner = np.unique(corner_vertex * 2 + corner_orient, return_inverse=True)
    origin = out_key // 2
    first = np.zeros(len(out_key), dtype=np.int64)
    first[new_corner.ravel()] = np.arange(len(corner_vertex))
    tangent = sums[accumulate[first]]
    normal = unit_normals[origin]
    tangent -= np.sum(tangent * normal, axis=1, keepdims=True) * normal
    size = np.linalg.norm(tangent, axis=1)
    lost = ~(size > 1e-12)
    if lost.any():  # no usable face: any direction orthogonal to the normal
        axis = np.eye(3)[np.argmin(np.abs(normal[lost]), axis=1)]
        tangent[lost] = axis - np.sum(axis * normal[lost], axis=1, keepdims=True) * normal[lost]
        size[lost] = np.linalg.norm(tangent[lost], axis=1)
    tangent /= size[:, None]
    w = np.where(out_key % 2 == 1, 1.0, -1.0)
    return np.column_stack([tangent, w]), new_corner.reshape(-1, 3), origin

"""Measuring how a level keeps the input's attributes: seams, charts, UV distortion.

    from skinlod.attributes import seam_check, uv_distortion
    seams = seam_check(mesh, geometry)        # mesh: the input SkinnedMesh; geometry: a MeshGeometry level
    seams.seam_edges, seams.twinned, seams.foreign_corners
    uv = uv_distortion(mesh, geometry)        # UV units (the texture is 1 x 1)
    uv.mean, uv.p95, uv.max

Terms (see :func:`skinlod.pipeline.corner_groups`): a wedge's GROUP is its attribute set up to
duplicates; a CHART is a set of input faces joined across edges where both corners' groups agree
(bounded by UV seams and material borders). An output corner is in the chart of the input face its
face came from (``source`` faces carry that through the writer's MeshGeometry as ``face_wedges``
only, so the chart of an output corner is read from its wedge's group).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skinlod import _core
from skinlod.io import MeshGeometry, SkinnedMesh
from skinlod.pipeline.seams import corner_groups, uv_charts
from skinlod.pipeline.surface import closest_on_triangles

__all__ = ["SeamCheck", "UvDistortion", "seam_check", "uv_distortion", "wedge_charts", "corner_values"]


@dataclass
class SeamCheck:
    seam_edges: int        # output edges whose two faces disagree on the group of an endpoint
    twinned: int           # of those: both sides use wedges of the same two input vertices, on input seams
    border_edges: int      # output edges with one face
    foreign_corners: int   # output corners whose wedge is not in their face's chart (nor a seam of it)
    corners: int

    @property
    def twin_fraction(self) -> float:
        return self.twinned / self.seam_edges if self.seam_edges else 1.0


@dataclass
class UvDistortion:
    mean: float    # over output corners: UV distance to the UV of the nearest input surface point of its chart
    p95: float
    max: float
    corners: int


def _groups(mesh: SkinnedMesh) -> tuple[np.ndarray, np.ndarray]:
    """(wedge group per wedge (w,), corner groups (m, 3))."""
    groups = corner_groups(mesh)
    per_wedge = np.full(len(mesh.wedge_vertex), -1, dtype=np.int64)
    per_wedge[mesh.face_wedges.ravel()] = groups.ravel()
    return per_wedge, groups


def wedge_charts(mesh: SkinnedMesh) -> tuple[np.ndarray, np.ndarray]:
    """(chart per input face (m,), chart per wedge (w,), -1 for wedges no face uses)."""
    _, groups = _groups(mesh)
    charts = uv_charts(mesh, groups)
    per_wedge = np.full(len(mesh.wedge_vertex), -1, dtype=np.int64)
    per_wedge[mesh.face_wedges.ravel()] = np.repeat(charts, 3)
    return charts, per_wedge


def _edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Undirected edges: (pairs (e, 2) sorted, face of each half (3m,), corner index of each end)."""
    m = len(faces)
    a = faces[:, [0, 1, 2]].ravel()
    b = faces[:, [1, 2, 0]].ravel()
    ca = (np.arange(m)[:, None] * 3 + np.array([0, 1, 2])).ravel()
    cb = (np.arange(m)[:, None] * 3 + np.array([1, 2, 0])).ravel()
    swap = a > b
    lo, hi = np.where(swap, b, a), np.where(swap, a, b)
    c_lo, c_hi = np.where(swap, cb, ca), np.where(swap, ca, cb)
    return np.stack([lo, hi], axis=1), c_lo, c_hi


def seam_check(mesh: SkinnedMesh, geometry: MeshGeometry, source_face: np.ndarray | None = None) -> SeamCheck:
    """Do the level's seams still pair up? See :class:`SeamCheck`.

    A seam edge of the output is TWINNED when, on both sides, its two corners carry wedges of the
    same two input vertices (so the two sides' UVs meet at the same surface points), and where the
    sides carry different wedges, the input vertex had several (the seam is an input seam, not a
    new one; a seam may end at a vertex, where both sides share its wedge).
    ``source_face`` (the level's input face per output face) gives each output face its chart; without
    it the chart most of the face's corner wedges are in.
    """
    wedge_group, _ = _groups(mesh)
    charts, wedge_chart = wedge_charts(mesh)
    faces = np.asarray(geometry.faces)
    wedges = np.asarray(geometry.face_wedges).ravel()
    group = wedge_group[wedges]
    pairs, c_lo, c_hi = _edges(faces)
    key = pairs[:, 0] * (faces.max() + 1) + pairs[:, 1]
    order = np.argsort(key, kind="stable")
    key_sorted = key[order]
    starts = np.flatnonzero(np.r_[True, key_sorted[1:] != key_sorted[:-1]])
    counts = np.diff(np.r_[starts, len(key_sorted)])
    border = int((counts == 1).sum())
    two = starts[counts == 2]
    h0, h1 = order[two], order[two + 1]
    seam = (group[c_lo[h0]] != group[c_lo[h1]]) | (group[c_hi[h0]] != group[c_hi[h1]])

    # input seam vertices: vertices with more than one group
    in_groups = np.unique(np.stack([mesh.wedge_vertex[mesh.face_wedges.ravel()], wedge_group[mesh.face_wedges.ravel()]],
                                   axis=1), axis=0)
    per_vertex = np.bincount(in_groups[:, 0], minlength=len(mesh.vertices))
    on_seam = per_vertex > 1
    wv = mesh.wedge_vertex[wedges]
    s0, s1 = h0[seam], h1[seam]
    same_points = (wv[c_lo[s0]] == wv[c_lo[s1]]) & (wv[c_hi[s0]] == wv[c_hi[s1]])
    # where the two sides disagree, the vertex was split by a seam in the input too
    lo_ok = (group[c_lo[s0]] == group[c_lo[s1]]) | on_seam[wv[c_lo[s0]]]
    hi_ok = (group[c_hi[s0]] == group[c_hi[s1]]) | on_seam[wv[c_hi[s0]]]
    twinned = int((same_points & lo_ok & hi_ok).sum())

    # foreign corners: the corner's wedge chart differs from its face's chart
    face_chart = wedge_chart[wedges].reshape(-1, 3)
    if source_face is not None:
        own = charts[np.asarray(source_face)]
    else:  # the chart most of its corners' wedges are in
        own = np.where(face_chart[:, 0] == face_chart[:, 1], face_chart[:, 0], face_chart[:, 2])
    foreign = int((face_chart != own[:, None]).sum())
    return SeamCheck(seam_edges=int(seam.sum()), twinned=twinned, border_edges=border, foreign_corners=foreign,
                     corners=int(faces.size))


def uv_distortion(mesh: SkinnedMesh, geometry: MeshGeometry, attribute: str = "TEXCOORD_0",
                  tolerance: float = 0.0025) -> UvDistortion:
    """UV error of a level, in UV units (the texture is 1 x 1).

    Per output corner: the distance between its UV and the UV the input has at the nearest input
    surface point (rest pose, barycentric interpolation of the input face's corner UVs) among the
    faces of the corner's chart. A chart can meet itself along a seam (a sleeve cut open), where one
    surface point has two UVs, and a vertex placed a hair off such a seam would be compared with the
    wrong side; so every chart face within ``tolerance`` x the bounding-box diagonal of the nearest
    distance is a candidate, and the smallest UV distance counts. 0 when every corner sits where its
    UV came from; a texture that swims along the surface shows as the UV distance it swam. A corner's
    UV is the geometry's ``corner_attributes`` value where given (interpolated), else its wedge's.
    """
    uv = mesh.wedge_attributes[attribute][:, :2]
    charts, wedge_chart = wedge_charts(mesh)
    faces = np.asarray(geometry.faces)
    wedges = np.asarray(geometry.face_wedges).ravel()
    corner_pos = np.asarray(geometry.vertices, dtype=np.float64)[faces.ravel()]
    corner_uv = corner_values(mesh, geometry, attribute)[:, :2]
    corner_chart = wedge_chart[wedges]
    slack = tolerance * float(np.linalg.norm(mesh.vertices.max(axis=0) - mesh.vertices.min(axis=0)))
    tri = mesh.vertices[mesh.faces]  # (m, 3, 3)
    centre = tri.mean(axis=1)
    radius = np.linalg.norm(tri - centre[:, None], axis=2).max(axis=1)
    distance = np.full(len(wedges), np.nan)
    for chart in np.unique(corner_chart):
        sel = np.nonzero(corner_chart == chart)[0]
        chart_faces = np.nonzero(charts == chart)[0]
        sq, _, _ = _core.closest_points(mesh.vertices, mesh.faces[chart_faces], corner_pos[sel])
        reach = np.sqrt(sq) + slack
        for start in range(0, len(sel), 256):
            part = slice(start, start + 256)
            points = corner_pos[sel[part]]
            gap = np.linalg.norm(points[:, None] - centre[chart_faces][None], axis=2) - radius[chart_faces][None]
            pi, fi = np.nonzero(gap <= reach[part][:, None])
            f = chart_faces[fi]
            d2, bary = closest_on_triangles(points[pi], tri[f, 0], tri[f, 1], tri[f, 2])
            ref = np.einsum("ck,ckd->cd", bary, uv[mesh.face_wedges[f]])
            err = np.linalg.norm(corner_uv[sel[part]][pi] - ref, axis=1)
            err[np.sqrt(d2) > reach[part][pi] + 1e-12] = np.inf
            best = np.full(len(points), np.inf)
            np.minimum.at(best, pi, err)
            distance[sel[part]] = best
    ok = np.isfinite(distance)
    d = distance[ok]
    return UvDistortion(mean=float(d.mean()), p95=float(np.percentile(d, 95)), max=float(d.max()), corners=int(ok.sum()))


def corner_values(mesh: SkinnedMesh, geometry: MeshGeometry, attribute: str) -> np.ndarray:
    """(m'*3, c) the value of ``attribute`` each output corner of ``geometry`` is written with: its
    ``corner_attributes`` entry where the geometry has one, else its wedge's (NaN where the corner's
    primitive lacks the attribute)."""
    given = (geometry.corner_attributes or {}).get(attribute)
    if given is not None:
        given = np.asarray(given, dtype=np.float64)
        return given.reshape(-1, given.shape[-1])
    return mesh.wedge_attributes[attribute][np.asarray(geometry.face_wedges).ravel()]

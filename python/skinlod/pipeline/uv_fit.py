"""The texture coordinates of a level, fitted so that its texture lands where the input had it.

A coarse level's surface lies off the input's, and its vertices moved (the collapses, the refit):
a UV taken at one point per vertex (:func:`skinlod.pipeline.surface.interpolate_corner_attributes`, or
a wedge's attribute optimum) leaves the texture between the vertices where linear interpolation puts
it. :func:`fit_corner_uvs` instead asks, for dense area samples of the input's rest surface, where
each lands on the level (its closest point on the level's faces of the same chart) and fits the UVs
of the level's corners in least squares so that the level shows there the input's UV at the sample:
the measure of ``bench/texture_displacement.py``, over samples of its own.

Unknowns are per (level vertex, chart, wedge group), as the interpolation keys them, so the corners
of one vertex in one seam sector keep one value and seams stay closed. A small Tikhonov pull towards
the values given holds the corners few samples reach; samples that land across a seam of their own
chart (far off the UVs given) are left out; each value stays inside the bounding box of
its chart's UVs in the input (an atlas island's texels are not left for a neighbour's). UVs are
dimensionless: the fit has no length scale, so it is the same in any unit of the file.
"""
from __future__ import annotations

import numpy as np

from skinlod.io import SkinnedMesh
from skinlod.rows import unique_rows

from .surface import closest_in_charts, corner_keys

SAMPLES_PER_FACE = 16        # input samples per level face
MAX_SAMPLES = 200_000        # per level: fine levels are close already; it bounds their cost
MIN_SAMPLES = 5_000
REGULARIZATION = 1e-2        # x the mean diagonal of the normal equations
CG_ITERATIONS = 100
CG_TOLERANCE = 1e-10         # relative squared residual
SEED = 11
# A sample is left out where the level's UV at its landing point misses the input's by more than this x
# the median miss and OUTLIER_FLOOR x the extent of the input's UVs of that set, together.
OUTLIER_FACTOR = 8.0
OUTLIER_FLOOR = 0.01


def fit_corner_uvs(mesh: SkinnedMesh, vertices: np.ndarray, faces: np.ndarray, source_face: np.ndarray,
                   face_wedges: np.ndarray, charts: np.ndarray, groups: np.ndarray,
                   corner_attributes: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``corner_attributes`` with every ``TEXCOORD_n`` refitted; the other attributes as given.

    ``vertices`` (n', 3) / ``faces`` (m', 3) int are the level's, ``source_face`` (m',) its input
    face per face, ``face_wedges`` (m', 3) the input wedge of each corner, ``charts`` (m,) /
    ``groups`` (m, 3) the input's :func:`~skinlod.pipeline.uv_charts` / :func:`corner_groups`, and
    ``corner_attributes`` name -> (m', 3, c) float64. Returns a new dict (the arrays given are not
    changed).
    """
    names = [n for n in corner_attributes if n.startswith("TEXCOORD_") and n in mesh.wedge_attributes]
    faces = np.asarray(faces, dtype=np.int64)
    if not names or len(faces) == 0 or len(mesh.faces) == 0:
        return dict(corner_attributes)
    charts = np.asarray(charts, dtype=np.int64)
    level_chart = charts[np.asarray(source_face, dtype=np.int64)]
    key_rows, key_of_corner = corner_keys(mesh, faces, source_face, face_wedges, charts, groups)
    key_of_corner = key_of_corner.reshape(-1, 3)

    sample_face, sample_bary, hit_face, hit_bary = _correspondences(mesh, np.asarray(vertices, np.float64), faces,
                                                                   charts, level_chart)
    keys = key_of_corner[hit_face]  # (s, 3) unknown of each corner of the face each sample lands on
    out = dict(corner_attributes)
    for name in names:
        table = np.asarray(mesh.wedge_attributes[name], dtype=np.float64)
        target = np.einsum("sk,skc->sc", sample_bary, table[mesh.face_wedges[sample_face]])
        given = np.asarray(corner_attributes[name], dtype=np.float64)
        channels = given.shape[2]
        start = np.full((len(key_rows), channels), np.nan)
        start[key_of_corner.ravel()] = given.reshape(-1, channels)
        ok = np.isfinite(start).all(axis=1)
        # One unknown per level vertex and value given: keys of one vertex whose values agree (a crease
        # that splits the charts, input vertices merged into one) stay one value, so no crack opens
        # where the UVs were continuous; keys without a value are never merged and keep theirs.
        ident = np.column_stack([key_rows[:, 0], np.ascontiguousarray(np.where(ok[:, None], start, 0.0)).view(np.int64)])
        ident[~ok, 1] = -1 - np.nonzero(~ok)[0]
        merged_rows, merged_of_key = unique_rows(ident, return_inverse=True)
        merged_of_key = merged_of_key.ravel()
        merged_start = np.zeros((len(merged_rows), channels))
        merged_start[merged_of_key] = np.where(ok[:, None], start, 0.0)
        merged_ok = np.zeros(len(merged_rows), dtype=bool)
        merged_ok[merged_of_key] = ok
        merged_keys = merged_of_key[keys]
        # A chart can meet itself along a seam (a sleeve cut open): a sample near it can land across, on
        # the other side's UVs. Such samples miss by far more than the others and are left out, as are
        # samples of faces without UVs.
        miss = np.linalg.norm(np.einsum("sk,skc->sc", hit_bary, merged_start[merged_keys]) - target, axis=1)
        miss[~merged_ok[merged_keys].all(axis=1)] = np.nan
        finite = np.isfinite(miss)
        typical = float(np.median(miss[finite])) if finite.any() else 0.0
        values = table[np.isfinite(table).all(axis=1)]
        extent = float(np.ptp(values, axis=0).max()) if len(values) else 0.0
        floor = OUTLIER_FLOOR * (extent if extent > 0.0 else 1.0)
        near = finite & (miss <= max(OUTLIER_FACTOR * typical, floor))
        fitted = _solve(merged_keys[near], hit_bary[near], target[near], merged_start, merged_ok)
        key_lo, key_hi = _chart_boxes(table, mesh.face_wedges, charts, key_rows[:, 1])
        lo = np.full_like(merged_start, np.inf)
        hi = np.full_like(merged_start, -np.inf)
        np.minimum.at(lo, merged_of_key, key_lo)  # a merged unknown: the union of its charts' boxes
        np.maximum.at(hi, merged_of_key, key_hi)
        fitted = np.clip(fitted, lo, hi)[merged_of_key]
        out[name] = np.where(ok[:, None], fitted, start)[key_of_corner]
    return out


def _correspondences(mesh: SkinnedMesh, vertices: np.ndarray, faces: np.ndarray, charts: np.ndarray,
                     level_chart: np.ndarray):
    """Area samples of the input's rest surface (face, barycentrics) and the closest point of each on
    the level's faces of the same chart (face, barycentrics); samples whose chart has no level face
    are left out."""
    tri = mesh.vertices[mesh.faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    area = np.where(np.isfinite(area), area, 0.0)
    present = np.zeros(int(charts.max()) + 1, dtype=bool)
    present[level_chart] = True
    area = np.where(present[charts], area, 0.0)
    if not area.sum() > 0.0:
        empty = np.zeros((0, 3))
        return np.zeros(0, np.int64), empty, np.zeros(0, np.int64), empty
    count = int(np.clip(SAMPLES_PER_FACE * len(faces), MIN_SAMPLES, MAX_SAMPLES))
    rng = np.random.default_rng(SEED)
    sample_face = rng.choice(len(tri), size=count, p=area / area.sum())
    r1, r2 = np.sqrt(rng.random(count)), rng.random(count)
    sample_bary = np.stack([1.0 - r1, r1 * (1.0 - r2), r1 * r2], axis=1)
    points = np.einsum("sk,skd->sd", sample_bary, tri[sample_face])

    _, hit_face, hit_bary = closest_in_charts(vertices[faces], level_chart, points, charts[sample_face])
    return sample_face, sample_bary, np.asarray(hit_face, np.int64), np.asarray(hit_bary, np.float64)


def _solve(keys: np.ndarray, bary: np.ndarray, target: np.ndarray, start: np.ndarray, free: np.ndarray) -> np.ndarray:
    """argmin_x sum_s |sum_k bary[s, k] x[keys[s, k]] - target[s]|^2 + lam sum_i |x_i - start_i|^2 over the
    ``free`` unknowns (the others stay at ``start``), by conjugate gradients with a Jacobi preconditioner."""
    n = len(start)
    use = free[keys].all(axis=1)
    keys, bary, target = keys[use], bary[use], target[use]
    diagonal = np.bincount(keys.ravel(), weights=(bary ** 2).ravel(), minlength=n)
    lam = REGULARIZATION * (diagonal[diagonal > 0].mean() if (diagonal > 0).any() else 1.0)

    def normal(x: np.ndarray) -> np.ndarray:
        at_sample = np.einsum("sk,skc->sc", bary, x[keys])
        result = lam * x
        for c in range(x.shape[1]):
            result[:, c] += np.bincount(keys.ravel(), weights=(bary * at_sample[:, c:c + 1]).ravel(), minlength=n)
        return result

    rhs = lam * start
    for c in range(start.shape[1]):
        rhs[:, c] += np.bincount(keys.ravel(), weights=(bary * target[:, c:c + 1]).ravel(), minlength=n)
    precondition = 1.0 / (diagonal + lam)[:, None]
    x = start.copy()
    residual = rhs - normal(x)
    z = precondition * residual
    direction = z.copy()
    rz = float((residual * z).sum())
    first = rz
    for _ in range(CG_ITERATIONS):
        if not rz > CG_TOLERANCE * first:
            break
        step = normal(direction)
        alpha = rz / float((direction * step).sum())
        x += alpha * direction
        residual -= alpha * step
        z = precondition * residual
        rz_next = float((residual * z).sum())
        direction = z + (rz_next / rz) * direction
        rz = rz_next
    return np.where(free[:, None], x, start)


def _chart_boxes(table: np.ndarray, face_wedges: np.ndarray, charts: np.ndarray, key_chart: np.ndarray):
    """(lo, hi), each (keys, c): the bounding box of the UVs of each key's chart in the input."""
    n_charts = int(charts.max()) + 1
    c = table.shape[1]
    values = table[face_wedges].reshape(-1, c)
    chart_of = np.repeat(charts, 3)
    lo = np.full((n_charts, c), np.inf)
    hi = np.full((n_charts, c), -np.inf)
    finite = np.isfinite(values).all(axis=1)
    np.minimum.at(lo, chart_of[finite], values[finite])
    np.maximum.at(hi, chart_of[finite], values[finite])
    empty = ~(lo <= hi)  # a chart without a finite value: no box
    lo[empty], hi[empty] = -np.inf, np.inf
    return lo[key_chart], hi[key_chart]

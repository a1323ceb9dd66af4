"""Measuring a level of detail: Metro-style two-sided surface distance, in every pose.

    from skinlod.evaluate import pose_errors
    err = pose_errors(original, simplified, poses)   # each (vertices, faces, joints, weights)
    err.rms, err.max              # (P,) percent of the original rest mesh's bounding-box diagonal
    err.mean_rms, err.mean_max    # their means over the poses

Both surfaces are deformed with THEIR OWN weights (linear blend skinning) in each pose and compared
with :func:`surface_distance`: area-uniform samples on each surface plus its vertices, and the exact
distance of each to the other surface (point-to-triangle, ``skinlod._core.closest_points``, a C++
AABB tree). Shapes: n vertices, m faces, k influences per vertex, P poses, B bones.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from skinlod import _core
from skinlod.checks import as_array
from skinlod.errors import InputError
from skinlod.io.shading import face_corner_normals, recomputed_normals
from skinlod.limits import MAX_SAMPLES, check_count

__all__ = [
    "area_samples",
    "SkinnedSurface",
    "PoseErrors",
    "skin",
    "sample_surface",
    "surface_distance",
    "pose_errors",
    "shading_deviation",
    "DEFAULT_SAMPLES",
]

# Area-uniform samples per surface (per pose in pose_errors), on top of the surface's vertices.
# Measured on creature() (3,486 vertices, 6,944 faces) against rest-QEM levels with transferred
# weights (694 and 1,736 faces) in 8 random poses, 12 seeds each, 2 cores:
#   samples   ms/pose   per-pose RMS spread   spread of the mean RMS over 8 poses
#    2,000      11-13        1.3-1.6 %               0.5-0.6 %
#    5,000      14-18        0.7-0.9 %               0.2-0.3 %
#   10,000      19-22        0.5 %                   0.16 %
#   20,000      25-31        0.4 %                   0.1 %
# (spread = standard deviation between seeds / mean). The max over samples and vertices is a lower
# bound of the Hausdorff distance: exact where the farthest point is a vertex, otherwise it creeps up
# with more samples (+4 % from 2,000 to 50,000 samples on the 694-face level).
DEFAULT_SAMPLES = 10_000


# ---------------------------------------------------------------------------------------------------
# Validation


def _mesh(name: str, vertices, faces) -> tuple[np.ndarray, np.ndarray]:
    v = as_array(f"{name} vertices", vertices, np.float64, (None, 3))
    f = as_array(f"{name} faces", faces, np.int64, (None, 3))
    if len(v) == 0 or len(f) == 0:
        raise InputError(f"the {name} mesh is empty (no vertices or no faces)")
    if f.min() < 0 or f.max() >= len(v):
        bad = int(np.argmax((f < 0).any(axis=1) | (f >= len(v)).any(axis=1)))
        raise InputError(f"{name} faces[{bad}] = {f[bad].tolist()} refers to a vertex outside 0..{len(v) - 1}")
    return v, f


def _poses(poses) -> np.ndarray:
    """(P, B, 4, 4) or (P, B, 3, 4) -> (P, B, 3, 4) float64."""
    p = as_array("poses", poses, np.float64, (None, None, None, 4))
    if p.shape[0] < 1 or p.shape[1] < 1 or p.shape[2] not in (3, 4):
        raise InputError(f"poses must have shape (P, B, 4, 4) or (P, B, 3, 4) with P, B >= 1, got {p.shape}")
    return np.ascontiguousarray(p[:, :, :3, :])


def _skin_arrays(name: str, joints, weights, n_vertices: int, n_bones: int) -> tuple[np.ndarray, np.ndarray]:
    j = as_array(f"{name} joints", joints, np.int64, (n_vertices, None))
    w = as_array(f"{name} weights", weights, np.float64, j.shape)
    if j.shape[1] == 0:
        raise InputError(f"{name} joints and weights have no influence columns (k = 0)")
    live = w != 0
    if (live & (j < 0)).any():
        row = int(np.argmax((live & (j < 0)).any(axis=1)))
        raise InputError(f"{name} joints[{row}] has a negative bone index: {j[row].tolist()}")
    if (live & (j >= n_bones)).any():
        row = int(np.argmax((live & (j >= n_bones)).any(axis=1)))
        raise InputError(
            f"{name} joints[{row}] = {j[row].tolist()} refers to bone {int(j[row][live[row]].max())}, "
            f"but the poses have {n_bones} bones (poses.shape[1]): both surfaces must use the poses' skeleton"
        )
    return np.where(live, j, 0), w


# ---------------------------------------------------------------------------------------------------
# Skinning and sampling


def skin(vertices, joints, weights, poses) -> np.ndarray:
    """Linear blend skinning: x_p = sum_i weights[i] * M_p[joints[i]] @ [v; 1] for every pose p.

    Parameters
    ----------
    vertices : (n, 3) float -- rest positions.
    joints : (n, k) int, weights : (n, k) float -- sparse skin; weights are used as given (not
        renormalised), slots with weight 0 are ignored whatever their joint.
    poses : (P, B, 4, 4) or (P, B, 3, 4) float -- bone matrices (global transform times inverse bind).

    Returns
    -------
    (P, n, 3) float64 posed positions. InputError when a weighted joint is outside 0..B-1.
    """
    v = as_array("vertices", vertices, np.float64, (None, 3))
    m = _poses(poses)
    j, w = _skin_arrays("the", joints, weights, len(v), m.shape[1])
    out = np.empty((m.shape[0], len(v), 3))
    for p in range(m.shape[0]):
        out[p] = _skin_pose(v, j, w, m[p])
    return out


def _skin_pose(v: np.ndarray, j: np.ndarray, w: np.ndarray, m: np.ndarray) -> np.ndarray:
    """One pose: m (B, 3, 4). Blends the matrices per vertex (n, 3, 4), then applies them once."""
    blended = np.zeros((len(v), 3, 4))
    for col in range(j.shape[1]):
        wc = w[:, col]
        if not wc.any():
            continue
        blended += wc[:, None, None] * m[j[:, col]]
    return np.einsum("nij,nj->ni", blended[:, :, :3], v) + blended[:, :, 3]


def _rng(rng) -> np.random.Generator:
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)


def _face_areas(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    t = v[f]
    return 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)


def area_samples(areas: np.ndarray, count: int, rng: np.random.Generator,
                 stratified: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """``count`` area-uniform points on faces of the given ``areas`` (m,): their faces (count,) int64
    and barycentric coordinates (count, 3), so that the same points can be followed through poses."""
    total = areas.sum()
    if not total > 0:
        raise InputError("the surface has zero area: it cannot be sampled")
    cum = np.cumsum(areas)
    if stratified:  # one uniform draw in each of `count` equal slices of the total area
        u = (np.arange(count) + rng.random(count)) * (total / count)
    else:
        u = rng.random(count) * total
    face = np.minimum(np.searchsorted(cum, u, side="right"), len(areas) - 1)
    r1, r2 = rng.random(count), rng.random(count)
    s = np.sqrt(r1)
    return face, np.stack([1.0 - s, s * (1.0 - r2), s * r2], axis=1)


def _sample(v: np.ndarray, f: np.ndarray, areas: np.ndarray, count: int, rng: np.random.Generator,
            stratified: bool) -> np.ndarray:
    face, bary = area_samples(areas, count, rng, stratified)
    t = v[f[face]]
    return bary[:, 0, None] * t[:, 0] + bary[:, 1, None] * t[:, 1] + bary[:, 2, None] * t[:, 2]


def sample_surface(vertices, faces, count: int, rng: np.random.Generator | int | None = None, *,
                   stratified: bool = True) -> np.ndarray:
    """``count`` points distributed uniformly by area on the triangle mesh: (count, 3).

    A triangle is picked with probability proportional to its area and a point uniformly inside it
    (sqrt-warped barycentric coordinates). ``stratified`` (default) cuts the cumulative area into
    ``count`` equal slices and draws one point in each: every sample is still area-uniform, but the
    counts per region are exact, which lowers the variance of averages over the samples. ``rng`` is a
    numpy Generator or a seed.
    """
    v, f = _mesh("sampled", vertices, faces)
    if isinstance(count, (bool, np.bool_)) or not isinstance(count, (int, np.integer)) or count < 0:
        raise InputError(f"count must be a non-negative integer, got {count!r}")
    return _sample(v, f, _face_areas(v, f), int(count), _rng(rng), stratified)


# ---------------------------------------------------------------------------------------------------
# Surface distance


def _one_side(v: np.ndarray, f: np.ndarray, used: np.ndarray, target_v: np.ndarray, target_f: np.ndarray,
              samples: int, rng: np.random.Generator) -> tuple[float, float, float, float]:
    """(mean square, mean, max, area) of the distance from surface (v, f) to (target_v, target_f);
    ``used``: indices of the vertices on the surface (referenced by a face)."""

    areas = _face_areas(v, f)
    points = _sample(v, f, areas, samples, rng, stratified=True)
    sq, _, _ = _core.closest_points(target_v, target_f, np.concatenate([points, v[used]]))
    sq = np.maximum(sq, 0.0)
    on_samples = sq[:samples]
    return float(on_samples.mean()), float(np.sqrt(on_samples).mean()), float(np.sqrt(sq.max())), float(areas.sum())


def _distances(va, fa, vb, fb, samples: int, rng: np.random.Generator, used_a=None, used_b=None) -> dict[str, float]:
    used_a = np.unique(fa) if used_a is None else used_a
    used_b = np.unique(fb) if used_b is None else used_b
    ms_ab, mean_ab, max_ab, area_a = _one_side(va, fa, used_a, vb, fb, samples, rng)
    ms_ba, mean_ba, max_ba, area_b = _one_side(vb, fb, used_b, va, fa, samples, rng)
    total = area_a + area_b
    return {
        "rms": float(np.sqrt((area_a * ms_ab + area_b * ms_ba) / total)),
        "mean": (area_a * mean_ab + area_b * mean_ba) / total,
        "max": max(max_ab, max_ba),
        "rms_ab": float(np.sqrt(ms_ab)),
        "rms_ba": float(np.sqrt(ms_ba)),
        "mean_ab": mean_ab,
        "mean_ba": mean_ba,
        "max_ab": max_ab,
        "max_ba": max_ba,
        "area_a": area_a,
        "area_b": area_b,
    }


def _mesh_of(name: str, mesh) -> tuple[np.ndarray, np.ndarray]:
    if hasattr(mesh, "vertices") and hasattr(mesh, "faces"):
        return _mesh(name, mesh.vertices, mesh.faces)
    try:
        vertices, faces = mesh
    except (TypeError, ValueError):
        raise InputError(f"mesh {name} must be a (vertices, faces) pair or have .vertices and .faces") from None
    return _mesh(name, vertices, faces)


def _sample_count(samples) -> int:
    if isinstance(samples, (bool, np.bool_)) or not isinstance(samples, (int, np.integer)) or samples < 1:
        raise InputError(f"samples must be a positive integer, got {samples!r}")
    check_count(int(samples), MAX_SAMPLES, "samples per surface")
    return int(samples)


def surface_distance(mesh_a, mesh_b, samples: int = DEFAULT_SAMPLES, *,
                     rng: np.random.Generator | int | None = 0) -> dict[str, float]:
    """Two-sided distance between two triangle meshes, as Metro measures it.

    ``mesh_a``, ``mesh_b``: (vertices (n, 3), faces (m, 3)) pairs, or objects with ``.vertices`` and
    ``.faces``. Each surface gets ``samples`` area-uniform (stratified) points plus its vertices (those
    used by a face); the exact distance of every point to the OTHER surface is computed.

    Returns a dict (distances in the meshes' units):

    - ``rms_ab`` = sqrt(mean of d^2 over the samples on A), the area-weighted RMS of the distance from
      A to B (an unbiased estimate of sqrt(integral_A d^2 dA / area_A)); ``rms_ba`` likewise from B.
      The vertices are not in the RMS: they are not area-distributed, so a densely tessellated region
      would weigh more than its area.
    - ``rms`` = sqrt((area_a * rms_ab^2 + area_b * rms_ba^2) / (area_a + area_b)): the RMS over the
      union of both surfaces, each point weighted by the area it stands for.
    - ``max_ab`` / ``max_ba``: largest distance over A's samples and vertices to B (and vice versa);
      ``max`` = max of the two, the (sampled) Hausdorff distance.
    - ``mean_ab``, ``mean_ba``, ``mean`` (area-combined like ``rms``): mean absolute distances.
    - ``area_a``, ``area_b``: surface areas.

    Deterministic for a given ``rng`` seed (default 0).
    """
    va, fa = _mesh_of("a", mesh_a)
    vb, fb = _mesh_of("b", mesh_b)
    return _distances(va, fa, vb, fb, _sample_count(samples), _rng(rng))


# ---------------------------------------------------------------------------------------------------
# Errors over poses


@dataclass(frozen=True)
class SkinnedSurface:
    """A skinned triangle mesh: rest positions, triangles and sparse skin weights."""

    vertices: np.ndarray  # (n, 3) float64
    faces: np.ndarray  # (m, 3) int64
    joints: np.ndarray  # (n, k) int64
    weights: np.ndarray  # (n, k) float64

    @classmethod
    def of(cls, value: Any) -> "SkinnedSurface":
        """From a SkinnedSurface, a (vertices, faces, joints, weights) tuple, or any object with those
        attributes (skinlod.characters.Character, skinlod.SimplifyResult, a Level)."""
        if isinstance(value, cls):
            return value
        if all(hasattr(value, a) for a in ("vertices", "faces", "joints", "weights")):
            return cls(value.vertices, value.faces, value.joints, value.weights)
        try:
            vertices, faces, joints, weights = value
        except (TypeError, ValueError):
            raise InputError(
                "a skinned surface must be a (vertices, faces, joints, weights) tuple, a SkinnedSurface "
                "or an object with those attributes"
            ) from None
        return cls(vertices, faces, joints, weights)


@dataclass(frozen=True)
class PoseErrors:
    """Surface distance between two skinned surfaces in each pose, in PERCENT of the original rest
    mesh's bounding-box diagonal. "forward" is from the original's samples to the simplified surface,
    "backward" the other way; ``rms``/``mean`` combine both by area and ``max`` is the larger side (see
    :func:`surface_distance`)."""

    rms: np.ndarray  # (P,)
    mean: np.ndarray  # (P,)
    max: np.ndarray  # (P,) sampled Hausdorff distance
    rms_forward: np.ndarray  # (P,)
    rms_backward: np.ndarray  # (P,)
    max_forward: np.ndarray  # (P,)
    max_backward: np.ndarray  # (P,)
    diagonal: float  # the original rest mesh's bounding-box diagonal, in model units
    samples_per_pose: int  # area-uniform samples on EACH surface in each pose (plus its vertices)
    seed: int

    @property
    def n_poses(self) -> int:
        return len(self.rms)

    @property
    def mean_rms(self) -> float:
        """Mean over the poses of the per-pose RMS (percent of the diagonal)."""
        return float(np.mean(self.rms))

    @property
    def mean_max(self) -> float:
        """Mean over the poses of the per-pose max (percent of the diagonal)."""
        return float(np.mean(self.max))

    @property
    def worst_max(self) -> float:
        """Largest per-pose max over all poses (percent of the diagonal)."""
        return float(np.max(self.max))

    def summary(self) -> str:
        return (f"{self.n_poses} poses: RMS {self.mean_rms:.4f} % (worst pose {np.max(self.rms):.4f} %), "
                f"max {self.mean_max:.4f} % (worst {self.worst_max:.4f} %) of the diagonal {self.diagonal:.4g}")


def pose_errors(original, simplified, poses, *, samples_per_pose: int = DEFAULT_SAMPLES,
                seed: int = 0, rest_pose=None) -> PoseErrors:
    """How far the simplified skinned surface is from the original in each pose.

    Parameters
    ----------
    original, simplified : SkinnedSurface, (vertices, faces, joints, weights) tuples, or objects with
        those attributes (a Character, a SimplifyResult or Level). Each is deformed with its OWN
        joints/weights; both must be rigged to the skeleton of ``poses``.
    poses : (P, B, 4, 4) or (P, B, 3, 4) bone matrices. A weighted joint index >= B (or < 0) in either
        surface is an InputError.
    samples_per_pose : area-uniform samples on each surface in each pose (plus its vertices). The
        default, 10,000 (:data:`DEFAULT_SAMPLES`), takes ~20 ms per pose for creature() (6,944
        faces) against a 700-1,700-face level on 2 cores, and the per-pose RMS is stable to 0.5 %
        (one standard deviation between seeds; 0.16 % for the mean over 8 poses). 5,000 still gives
        ~1 %.
    seed : seeds the sampling; the result is deterministic for a given seed.
    rest_pose : (B, 4, 4) or (B, 3, 4) bone matrices of the file's rest pose, when it is not the bind
        pose (RobotExpressive: its nodes carry a x100 scale that the inverse bind matrices absorb). The
        diagonal is then taken of the original deformed into that pose, i.e. in the units the poses
        produce. Default: the stored (bind-pose) positions.

    Returns
    -------
    PoseErrors: per-pose ``rms``, ``mean``, ``max`` and one-sided values, all in percent of the
    original REST mesh's bounding-box diagonal (over the vertices used by its faces), plus
    ``mean_rms``, ``mean_max``, ``worst_max``.
    """
    a = SkinnedSurface.of(original)
    b = SkinnedSurface.of(simplified)
    m = _poses(poses)
    n_bones = m.shape[1]
    va, fa = _mesh("original", a.vertices, a.faces)
    vb, fb = _mesh("simplified", b.vertices, b.faces)
    ja, wa = _skin_arrays("original", a.joints, a.weights, len(va), n_bones)
    jb, wb = _skin_arrays("simplified", b.joints, b.weights, len(vb), n_bones)
    samples = _sample_count(samples_per_pose)
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise InputError(f"seed must be an integer, got {seed!r}")
    used_a, used_b = np.unique(fa), np.unique(fb)
    rest = va[used_a]
    if rest_pose is not None:
        rest = _skin_pose(va, ja, wa, _poses(np.asarray(rest_pose)[None])[0])[used_a]
    diagonal = float(np.linalg.norm(rest.max(axis=0) - rest.min(axis=0)))
    if not diagonal > 0:
        raise InputError("the original rest mesh has a zero bounding-box diagonal")

    rng = np.random.default_rng(int(seed))
    rows = []
    for p in range(m.shape[0]):
        xa = _skin_pose(va, ja, wa, m[p])
        xb = _skin_pose(vb, jb, wb, m[p])
        rows.append(_distances(xa, fa, xb, fb, samples, rng, used_a, used_b))
    pct = 100.0 / diagonal

    def column(key: str) -> np.ndarray:
        return np.array([r[key] for r in rows]) * pct

    return PoseErrors(
        rms=column("rms"),
        mean=column("mean"),
        max=column("max"),
        rms_forward=column("rms_ab"),
        rms_backward=column("rms_ba"),
        max_forward=column("max_ab"),
        max_backward=column("max_ba"),
        diagonal=diagonal,
        samples_per_pose=samples,
        seed=int(seed),
    )


# ---------------------------------------------------------------------------------------------------
# Shading


def _shading_normals(mesh, vertices: np.ndarray, faces: np.ndarray, face_wedges: np.ndarray, mode: str) -> np.ndarray:
    """(m*3, 3) corner normals as the writer makes them: face normals ("faceted") or normals averaged
    around each vertex among corners of equal source normals ("recompute")."""
    if mode == "faceted":
        return face_corner_normals(vertices, faces)
    wedges = np.asarray(face_wedges, dtype=np.int64).ravel()
    source = mesh.wedge_attributes["NORMAL"][wedges][:, :3]
    return recomputed_normals(vertices, faces, source, "angle", corner_wedges=wedges)


def _interpolated(normals: np.ndarray, faces_hit: np.ndarray, barycentric: np.ndarray) -> np.ndarray:
    n = np.einsum("qkd,qk->qd", normals.reshape(-1, 3, 3)[faces_hit], barycentric)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)


def shading_deviation(mesh, geometry, mode: str = "recompute", samples: int = DEFAULT_SAMPLES,
                      seed: int = 0) -> dict[str, float] | None:
    """How differently a level shades than the mesh it came from, in the rest pose.

    Both surfaces get the corner normals the writer would give them (``mode`` "recompute" or
    "faceted", :mod:`skinlod.io.shading`), the original's from its own wedges; area samples on each
    surface are matched to their closest point on the other, and the angle between the interpolated
    normals there is measured (unsigned: back-to-back cards match either side). ``mesh`` a
    :class:`skinlod.io.SkinnedMesh` with NORMAL, ``geometry`` a :class:`skinlod.io.MeshGeometry` of it.
    Returns ``{"mean_deg", "over_15_percent"}`` over both directions, None when the mesh has no normals.
    """
    if "NORMAL" not in mesh.wedge_attributes:
        return None
    rng = _rng(seed)
    count = _sample_count(samples)
    sides = [(mesh.vertices, mesh.faces, _shading_normals(mesh, mesh.vertices, mesh.faces, mesh.face_wedges, mode)),
             (geometry.vertices, geometry.faces,
              _shading_normals(mesh, geometry.vertices, geometry.faces, geometry.face_wedges, mode))]
    angles = []
    for (va, fa, na), (vb, fb, nb) in (sides, sides[::-1]):
        points = _sample(va, fa, _face_areas(va, fa), count, rng, stratified=True)
        _, face_a, bary_a = _core.closest_points(va, fa, points)
        _, face_b, bary_b = _core.closest_points(vb, fb, points)
        cosine = np.abs(np.sum(_interpolated(na, face_a, bary_a) * _interpolated(nb, face_b, bary_b), axis=1))
        angles.append(np.degrees(np.arccos(np.clip(cosine, 0.0, 1.0))))
    angle = np.concatenate(angles)
    return {"mean_deg": float(angle.mean()), "over_15_percent": float(100.0 * np.mean(angle > 15.0))}

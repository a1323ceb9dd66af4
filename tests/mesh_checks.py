"""Independent checks of simplifier output used by several test files."""
from __future__ import annotations

import numpy as np

from conftest import validator_report


def edge_use_counts(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Undirected edges and how many faces use each."""
    e = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    edges, counts = np.unique(e, axis=0, return_counts=True)
    return edges, counts


def assert_valid_skin(joints, weights, max_influences, n_bones):
    assert weights.shape == joints.shape
    assert weights.shape[1] == max_influences
    assert np.all(weights >= 0)
    np.testing.assert_allclose(weights.sum(axis=1), 1.0, atol=1e-6)
    assert np.all((weights > 0).sum(axis=1) <= max_influences)
    assert joints.min() >= 0 and joints[weights > 0].max() < n_bones
    assert np.all(joints[weights == 0] == 0), "unused slots must be joint 0"


def assert_manifold(faces: np.ndarray, closed: bool):
    assert faces.ndim == 2 and faces.shape[1] == 3
    assert np.all(faces[:, 0] != faces[:, 1]) and np.all(faces[:, 1] != faces[:, 2]) and np.all(faces[:, 0] != faces[:, 2])
    _, counts = edge_use_counts(faces)
    assert counts.max() <= 2, "non-manifold edge in the output"
    if closed:
        assert counts.min() == 2, "a closed input produced a hole"
    # Consistent orientation: every directed edge at most once.
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    _, dcounts = np.unique(directed, axis=0, return_counts=True)
    assert dcounts.max() == 1, "inconsistently oriented faces"


def posed(vertices, joints, weights, matrices):
    """(P, n, 3) linear blend skinning, written independently of the library."""
    m = np.asarray(matrices)[:, :, :3, :]
    hom = np.concatenate([vertices, np.ones((len(vertices), 1))], axis=1)
    out = np.zeros((len(m), len(vertices), 3))
    for k in range(joints.shape[1]):
        out += weights[None, :, k, None] * np.einsum("pnij,nj->pni", m[:, joints[:, k]], hom)
    return out


def face_normals(points, faces):
    """(..., m, 3) unnormalised normals of faces for points (..., n, 3)."""
    a, b, c = (points[..., faces[:, i], :] for i in range(3))
    return np.cross(b - a, c - a)


def assert_valid_gltf(path) -> dict:
    """Zero Khronos validator errors for the file (conftest's rule when the validator is missing)."""
    result = validator_report(path)
    errors = [m for m in result["messages"] if m.startswith("error")]
    assert result["errors"] == 0, f"{path}: {errors[:10]}"
    return result


def _segment_sq(p, a, b):
    """Squared distance of points p (..., 3) to segments a-b (..., 3)."""
    ab = b - a
    t = np.clip(np.einsum("...i,...i", p - a, ab) / np.maximum(np.einsum("...i,...i", ab, ab), 1e-300), 0.0, 1.0)
    d = p - a - t[..., None] * ab
    return np.einsum("...i,...i", d, d)


def _pair_distance_sq(p, a, b, c):
    """Squared distance of points p (k, 3) to triangles (a, b, c) (k, 3 each), pair by pair: the plane
    where the projection falls inside the triangle, else the nearest edge."""
    n = np.cross(b - a, c - a)
    nn = np.einsum("ij,ij->i", n, n)
    h = np.einsum("ij,ij->i", p - a, n)
    q = p - (h / np.maximum(nn, 1e-300))[:, None] * n
    inside = nn > 0
    for u, v in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("ij,ij->i", np.cross(v - u, q - u), n) >= 0
    plane = np.where(inside, h * h / np.maximum(nn, 1e-300), np.inf)
    return np.minimum(plane, np.minimum(np.minimum(_segment_sq(p, a, b), _segment_sq(p, b, c)), _segment_sq(p, c, a)))


def point_triangle_distance(points: np.ndarray, corners: np.ndarray, chunk: int = 4_000_000) -> np.ndarray:
    """(k,) exact distance of each point (k, 3) to the nearest of the triangles (t, 3, 3), by brute force
    over the triangles whose bounding sphere could hold the nearest point. Written apart from the
    library's closest-point code (a second opinion for tests, not a fast path)."""
    centre = corners.mean(axis=1)
    radius = np.linalg.norm(corners - centre[:, None], axis=2).max(axis=1)
    out = np.empty(len(points))
    slack = 1e-6 * (np.abs(corners).max() + np.abs(points).max())  # the expansion below rounds
    step = max(1, chunk // max(1, len(corners)))
    for start in range(0, len(points), step):
        p = points[start:start + step]
        to_centre = np.sqrt(np.maximum((p * p).sum(1)[:, None] + (centre * centre).sum(1)[None] - 2 * p @ centre.T, 0))
        nearest = to_centre.argmin(axis=1)  # a corner of the nearest centre's triangle bounds the distance
        upper = np.linalg.norm(p[:, None, :] - corners[nearest], axis=2).min(axis=1)
        pi, ti = np.nonzero(to_centre - radius <= upper[:, None] + slack)
        d = _pair_distance_sq(p[pi], corners[ti, 0], corners[ti, 1], corners[ti, 2])
        best = np.full(len(p), np.inf)
        np.minimum.at(best, pi, d)
        out[start:start + step] = np.sqrt(best)
    return out


def area_samples(corners: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """(count, 3) points uniform by area on the triangles (t, 3, 3)."""
    area = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)
    face = rng.choice(len(corners), size=count, p=area / area.sum())
    r1, r2 = np.sqrt(rng.random(count)), rng.random(count)
    w = np.stack([1 - r1, r1 * (1 - r2), r1 * r2], axis=1)
    return np.einsum("kc,kcj->kj", w, corners[face])


def two_sided_rms(corners_a: np.ndarray, corners_b: np.ndarray, samples: int = 1000, seed: int = 0) -> float:
    """RMS over both surfaces (``samples`` area points on each) of the distance to the other one."""
    rng = np.random.default_rng(seed)
    ab = point_triangle_distance(area_samples(corners_a, samples, rng), corners_b)
    ba = point_triangle_distance(area_samples(corners_b, samples, rng), corners_a)
    return float(np.sqrt(0.5 * (np.mean(ab ** 2) + np.mean(ba ** 2))))

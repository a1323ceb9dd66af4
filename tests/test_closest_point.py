"""The C++ closest-point tree (skinlod._core.closest_points) against a brute-force numpy reference."""
from __future__ import annotations

import numpy as np
import pytest

from skinlod import _core


def brute_force(vertices: np.ndarray, faces: np.ndarray, queries: np.ndarray) -> np.ndarray:
    """(q,) squared distances to the nearest triangle, by a method independent of Ericson's region
    cascade: the nearest of the three edges, or the plane when the point is over the face."""
    tri = vertices[faces]  # (m, 3, 3)
    out = np.empty(len(queries))
    chunk = max(1, 200_000 // len(faces))
    for start in range(0, len(queries), chunk):
        q = queries[start:start + chunk, None, :]  # (c, 1, 3)
        a, b, c = tri[None, :, 0], tri[None, :, 1], tri[None, :, 2]
        best = np.full((q.shape[0], len(faces)), np.inf)
        for p0, p1 in ((a, b), (b, c), (c, a)):
            e = p1 - p0
            len2 = np.einsum("...k,...k", e, e)
            t = np.where(len2 > 0, np.einsum("...k,...k", q - p0, e) / np.where(len2 > 0, len2, 1.0), 0.0)
            t = np.clip(t, 0.0, 1.0)
            best = np.minimum(best, np.sum((q - (p0 + t[..., None] * e)) ** 2, axis=-1))
        # Interior: the point is over the face when it is on the inner side of all three edges (signs
        # of n . (edge x (q - corner))); the distance is then to the plane. Triangles the C++ calls
        # degenerate (|n| <= 1e-7 longest edge^2, its documented rule) are their edges only.
        n = np.cross(b - a, c - a)
        nn = np.einsum("...k,...k", n, n)
        longest = np.max([np.einsum("...k,...k", e, e) for e in (b - a, c - b, a - c)], axis=0)
        regular = nn > 1e-14 * longest**2
        inside = np.broadcast_to(regular, best.shape).copy()
        for p0, p1 in ((a, b), (b, c), (c, a)):
            inside &= np.einsum("...k,...k", n, np.cross(p1 - p0, q - p0)) >= 0
        plane = np.einsum("...k,...k", q - a, n) ** 2 / np.where(regular, nn, 1.0)
        best = np.where(inside, np.minimum(best, plane), best)
        out[start:start + chunk] = best.min(axis=1)
    return out


def check_against_brute_force(vertices, faces, queries, rel=1e-9):
    sq, face, bary = _core.closest_points(vertices, faces, queries)
    ref = brute_force(vertices, faces, queries)
    scale = np.ptp(vertices, axis=0).max() ** 2
    np.testing.assert_allclose(sq, ref, rtol=rel, atol=rel * scale)
    # The reported face and barycentric coordinates rebuild a point at that distance, on that face.
    assert face.dtype == np.int64 and np.all((face >= 0) & (face < len(faces)))
    assert np.all(bary >= -1e-12) and np.allclose(bary.sum(axis=1), 1.0)
    point = np.einsum("qk,qkd->qd", bary, vertices[faces[face]])
    np.testing.assert_allclose(np.sum((queries - point) ** 2, axis=1), ref, rtol=1e-6, atol=1e-9 * scale)
    return sq, face, bary


def random_soup(rng: np.random.Generator, n_vertices=60, n_faces=120):
    v = rng.uniform(-1.0, 1.0, size=(n_vertices, 3))
    f = rng.integers(0, n_vertices, size=(n_faces, 3))
    # Degenerate triangles: a repeated corner, all three the same, three collinear points, a near-sliver.
    v = np.vstack([v, [[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.5, 0.5, 0.0]], [[0.2, -0.3, 0.1], [0.9, 0.4, -0.2]]])
    n = n_vertices
    sliver = 0.5 * (v[n + 3] + v[n + 4]) + [0.0, 0.0, 1e-9]
    v = np.vstack([v, sliver])
    f = np.vstack([f, [[0, 0, 1], [2, 2, 2], [n, n + 1, n + 2], [n + 3, n + 4, n + 5]]])
    return v, f


def queries_for(rng, v, f, count=300):
    tri = v[f]
    r = rng.random((count, 2))
    s = np.sqrt(r[:, 0])
    bary = np.stack([1 - s, s * (1 - r[:, 1]), s * r[:, 1]], axis=1)
    on_surface = np.einsum("qk,qkd->qd", bary, tri[rng.integers(0, len(f), count)])
    return np.vstack([
        rng.uniform(-1.5, 1.5, size=(count, 3)),  # around the mesh
        on_surface,  # exactly on faces (distance ~0)
        v[rng.integers(0, len(v), 30)],  # at vertices
        rng.normal(size=(30, 3)) * 1e3,  # far away
    ])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_soup_with_degenerate_triangles(seed):
    rng = np.random.default_rng(seed)
    v, f = random_soup(rng)
    q = queries_for(rng, v, f)
    sq, _, _ = check_against_brute_force(v, f, q)
    # Points sampled on the faces: ~0 (the 1e-9-high sliver counts as its edges, so up to its height).
    assert np.all(sq[300:600] <= 1e-18)
    assert np.all(sq[600:630] == 0.0)  # the vertices themselves


def test_only_degenerate_triangles():
    rng = np.random.default_rng(5)
    a = rng.normal(size=(50, 3))
    b = rng.normal(size=(50, 3))
    t = rng.random((50, 1))
    v = np.concatenate([a, b, a + t * (b - a)])  # collinear triples
    f = np.stack([np.arange(50), np.arange(50, 100), np.arange(100, 150)], axis=1)
    f = np.vstack([f, [[0, 0, 0], [1, 1, 51]]])
    check_against_brute_force(v, f, rng.normal(size=(500, 3)) * 2)


def test_thin_triangles_and_large_offsets():
    """Slivers (height 1e-6 of the length) far from the origin, queries around and far away."""
    rng = np.random.default_rng(9)
    base = rng.normal(size=(80, 3)) + 1e4
    d = rng.normal(size=(80, 3))
    side = np.cross(d, rng.normal(size=(80, 3)))
    v = np.concatenate([base, base + d, base + 0.5 * d + 1e-6 * side])
    f = np.stack([np.arange(80), np.arange(80, 160), np.arange(160, 240)], axis=1)
    q = np.vstack([rng.normal(size=(400, 3)) * 2 + 1e4, rng.normal(size=(50, 3)) * 1e3 + 1e4])
    check_against_brute_force(v, f, q, rel=1e-7)


def height_field(n: int) -> tuple[np.ndarray, np.ndarray]:
    """A bumpy grid of 2 (n-1)^2 triangles over the unit square."""
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n), indexing="ij")
    z = 0.1 * np.sin(6 * x) * np.cos(5 * y)
    v = np.stack([x, y, z], axis=-1).reshape(-1, 3)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    return v, np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def test_large_mesh_parallel_build():
    """Over 2^15 faces: the tree's upper levels are built by several threads."""
    rng = np.random.default_rng(4)
    v, f = height_field(140)
    assert len(f) > 2**15
    f = f[rng.permutation(len(f))]  # face order unrelated to position
    q = np.vstack([rng.uniform([-0.1, -0.1, -0.3], [1.1, 1.1, 0.3], size=(150, 3)),
                   v[rng.integers(0, len(v), 20)] + [0.0, 0.0, 1e-3]])
    first = check_against_brute_force(v, f, q)
    again = _core.closest_points(v, f, q)
    for x, y in zip(first, again):  # deterministic
        np.testing.assert_array_equal(x, y)


def test_many_queries_threaded_tree():
    """Enough queries for the multi-threaded query path, on a surface with realistic neighbours."""
    rng = np.random.default_rng(3)
    v, f = height_field(20)
    q = rng.uniform([-0.2, -0.2, -0.4], [1.2, 1.2, 0.4], size=(4500, 3))
    sq, face, bary = check_against_brute_force(v, f, q)
    # Same answer whatever the batch: one query at a time gives the same distances.
    single = np.array([_core.closest_points(v, f, q[i:i + 1])[0][0] for i in range(0, 4500, 997)])
    np.testing.assert_array_equal(single, sq[::997])


def test_int32_faces_and_float32_queries_are_accepted():
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    sq, face, bary = _core.closest_points(v, np.array([[0, 1, 2]], dtype=np.int32),
                                          np.array([[0.25, 0.25, 2.0]], dtype=np.float32))
    assert sq[0] == pytest.approx(4.0) and face[0] == 0
    np.testing.assert_allclose(bary[0], [0.5, 0.25, 0.25])


@pytest.mark.parametrize(
    "vertices, faces, queries, message",
    [
        (np.zeros((3, 2)), [[0, 1, 2]], np.zeros((1, 3)), "vertices must have shape"),
        (np.eye(3), [[0, 1]], np.zeros((1, 3)), "faces must have shape"),
        (np.eye(3), [[0, 1, 2]], np.zeros((3,)), "queries must have shape"),
        (np.eye(3), [[0, 1, 3]], np.zeros((1, 3)), "outside 0..2"),
        (np.eye(3), [[0, -1, 2]], np.zeros((1, 3)), "outside 0..2"),
        (np.eye(3), np.zeros((0, 3), dtype=np.int64), np.zeros((1, 3)), "non-empty mesh"),
        (np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), np.zeros((1, 3)), "non-empty mesh"),
        (np.array([[0.0, 0, 0], [1, 0, 0], [0, np.nan, 0]]), [[0, 1, 2]], np.zeros((1, 3)), "NaN or infinite"),
        (np.eye(3), [[0, 1, 2]], np.array([[0.0, np.inf, 0.0]]), "NaN or infinite"),
    ],
)
def test_bad_input_is_a_value_error(vertices, faces, queries, message):
    with pytest.raises(ValueError, match=message):
        _core.closest_points(np.asarray(vertices, float), np.asarray(faces, np.int64), np.asarray(queries, float))


def test_no_queries():
    sq, face, bary = _core.closest_points(np.eye(3), np.array([[0, 1, 2]]), np.zeros((0, 3)))
    assert sq.shape == (0,) and face.shape == (0,) and bary.shape == (0, 3)


@pytest.mark.parametrize("size", [12, 140])  # one serial build, one with parallel upper levels
def test_moved_tree_answers_as_a_fresh_one(size):
    """TriangleTree::move_vertices (closest_points_moved): the tree built at one pose and moved to another
    (large moves, faces crushed to degenerate ones) gives the brute-force distances there, as a fresh
    tree does."""
    rng = np.random.default_rng(size)
    v, f = height_field(size)
    moved = v + rng.normal(scale=0.3, size=v.shape)
    moved[f[:5, 1]] = moved[f[:5, 0]]  # repeated corners
    q = np.vstack([rng.uniform(-0.5, 1.5, size=(300, 3)), moved[rng.integers(0, len(v), 20)]])
    sq, face, bary = _core.closest_points_moved(v, moved, f, q)
    np.testing.assert_allclose(sq, brute_force(moved, f, q), rtol=1e-9, atol=1e-12)
    point = np.einsum("qk,qkd->qd", bary, moved[f[face]])
    np.testing.assert_allclose(np.sum((q - point) ** 2, axis=1), sq, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(sq, _core.closest_points(moved, f, q)[0], rtol=1e-12, atol=1e-15)
    back = _core.closest_points_moved(moved, v, f, q)[0]  # and back
    np.testing.assert_allclose(back, brute_force(v, f, q), rtol=1e-9, atol=1e-12)


def test_moved_tree_refuses_bad_positions():
    v, f = height_field(4)
    q = np.zeros((1, 3))
    with pytest.raises(ValueError, match="vertices must have shape"):
        _core.closest_points_moved(v, v[:-1], f, q)
    bad = v.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="NaN or infinite"):
        _core.closest_points_moved(v, bad, f, q)
    with pytest.raises(ValueError, match="outside"):
        _core.closest_points_moved(v, v, f + len(v), q)

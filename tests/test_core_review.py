"""Regressions from a review of the C++ core: each test pins one confirmed defect.

- flat regions: round-off made most collapse costs on a tilted plane slightly negative, and a
  negative priority reads as an illegal collapse, so the decimater parked those edges and stalled
  far above the target (then blamed the seam rules in the report);
- the weight QP's multiplier test had an absolute floor, so a problem whose H is tiny (H scales with
  the fourth power of the mesh's size) stopped at its starting point;
- the influence cap of an input vertex with more influences than the solver's size (64) kept the
  lowest-numbered bones instead of the heaviest;
- options that are NaN, infinite or out of range were taken silently (a run that does nothing).
"""
from __future__ import annotations

import numpy as np
import pytest

import skinlod
from skinlod import _core
from skinlod.errors import InputError


def grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    xs = np.linspace(0.0, 1.0, n)
    x, y = np.meshgrid(xs, xs)
    vertices = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    faces = []
    for i in range(n - 1):
        for j in range(n - 1):
            a = i * n + j
            faces += [(a, a + 1, a + n + 1), (a, a + n + 1, a + n)]
    return vertices, np.array(faces)


def one_bone(n_vertices: int, n_poses: int = 2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    poses = np.broadcast_to(np.eye(4), (n_poses, 1, 4, 4)).copy()
    poses[1:, 0, :3, 3] = (0.5, 0.0, 0.0)
    return np.zeros((n_vertices, 1), dtype=np.int64), np.ones((n_vertices, 1)), poses


@pytest.mark.parametrize("method", ["skinlod", "static", "static-optimal", "mohr-gleicher"])
@pytest.mark.parametrize("offset", [0.3, 10.0])
def test_a_tilted_plane_reaches_its_target(method, offset):
    v, f = grid(40)
    v = v + offset
    v[:, 2] = 0.5 * offset + 0.1 * v[:, 0] + 0.2 * v[:, 1]  # a plane, not axis-aligned: costs are round-off
    j, w, poses = one_bone(len(v))
    target = round(0.02 * len(f))
    for keep_borders in (False, True):
        result = skinlod.simplify(v, f, j, w, poses, ratio=0.02, method=method, keep_borders=keep_borders)
        assert abs(len(result.faces) - target) <= 1, (keep_borders, len(result.faces), target)
        assert not any("released" in line or "dropped" in line for line in result.report)
        # still the same plane
        np.testing.assert_allclose(result.vertices[:, 2], 0.5 * offset + 0.1 * result.vertices[:, 0]
                                   + 0.2 * result.vertices[:, 1], atol=1e-9)


def test_weight_qp_answer_does_not_depend_on_the_scale_of_h():
    rng = np.random.default_rng(3)
    for _ in range(200):
        n = 6
        a = rng.normal(size=(3, n))
        h = a.T @ a
        a0 = rng.dirichlet(np.ones(n))
        lam = 1e-4 * np.trace(h) / n
        x1, _, converged = _core.solve_simplex_qp(h, a0, lam)
        assert converged
        for scale in (1e-8, 1e-12, 1e-16):
            xs, _, converged = _core.solve_simplex_qp(h * scale, a0, lam * scale)
            assert converged
            np.testing.assert_allclose(xs, x1, atol=1e-9)


def test_weight_qp_matches_brute_force_on_tiny_scaled_problems():
    """Every active set enumerated: the solver's objective is the minimum, at any scale."""
    rng = np.random.default_rng(11)
    for trial in range(100):
        n = int(rng.integers(2, 7))
        a = rng.normal(size=(int(rng.integers(1, n + 1)), n)) * 10.0 ** rng.uniform(-6, -3)
        h = a.T @ a
        a0 = rng.dirichlet(np.ones(n))
        lam = 1e-4 * np.trace(h) / n
        start = np.zeros(n)
        start[int(rng.integers(n))] = 1.0  # a vertex of the simplex: the solver must release bounds
        x, _, _ = _core.solve_simplex_qp(h, a0, lam, start)
        g_mat, g = h + lam * np.eye(n), -lam * a0
        best = np.inf
        for mask in range(1, 1 << n):
            free = [i for i in range(n) if mask >> i & 1]
            k = np.zeros((len(free) + 1,) * 2)
            k[:-1, :-1] = g_mat[np.ix_(free, free)]
            k[:-1, -1] = k[-1, :-1] = 1.0
            sol = np.linalg.solve(k, np.concatenate([-g[free], [1.0]]))
            y = np.zeros(n)
            y[free] = sol[:-1]
            if (y >= -1e-12).all():
                best = min(best, 0.5 * y @ g_mat @ y + g @ y)
        value = 0.5 * x @ g_mat @ x + g @ x
        assert value <= best + 1e-9 * (abs(best) + lam), trial


def test_the_cap_keeps_the_heaviest_of_more_than_64_influences():
    v, f = grid(6)
    n, bones = len(v), 70
    joints = np.tile(np.arange(bones), (n, 1))
    weights = np.full((n, bones), 0.1 / (bones - 1))
    weights[:, bones - 1] = 0.9  # the heaviest bone has the highest index
    rng = np.random.default_rng(0)
    poses = np.broadcast_to(np.eye(4), (3, bones, 4, 4)).copy()
    poses[1:, :, :3, 3] = rng.normal(size=(2, bones, 3))
    level = skinlod.simplify(v, f, joints, weights, poses, ratio=1.0, max_influences=4).levels[0]
    heaviest = np.take_along_axis(level.joints, np.argmax(level.weights, axis=1)[:, None], axis=1)[:, 0]
    assert (heaviest == bones - 1).all()
    assert (level.weights.max(axis=1) > 0.8).all()


@pytest.mark.parametrize(
    "option, message",
    [
        ({"max_error": float("nan")}, "max_error"),
        ({"max_error": -1.0}, "max_error"),
        ({"weight_regularization": float("nan")}, "weight_regularization"),
        ({"weight_regularization": 0.0}, "weight_regularization"),
        ({"weight_regularization": -1e-4}, "weight_regularization"),
        ({"boundary_weight": -1.0}, "boundary_weight"),
        ({"boundary_weight": float("inf")}, "boundary_weight"),
        ({"seam_weight": float("nan")}, "seam_weight"),
        ({"seam_weight": "heavy"}, "seam_weight"),
        ({"min_quality": float("nan")}, "min_quality"),
        ({"max_valence": -5}, "max_valence"),
        ({"max_valence": 6.5}, "max_valence"),
    ],
)
def test_bad_options_raise_instead_of_a_silent_no_op(option, message):
    v, f = grid(5)
    j, w, poses = one_bone(len(v))
    with pytest.raises(InputError, match=message):
        skinlod.simplify(v, f, j, w, poses, ratio=0.5, **option)


def test_good_edge_options_are_accepted_and_do_what_they_say():
    """The edge values of each option, each with its effect on a curved 5 x 5 grid (every collapse costs
    something; open borders; interior valence 6) against the default run (16 of 32 faces, valence 7)."""
    v, f = grid(5)
    v[:, 2] = 0.3 * np.sin(3 * v[:, 0]) * np.cos(2 * v[:, 1])
    j, w, poses = one_bone(len(v))

    def run(**option):
        return skinlod.simplify(v, f, j, w, poses, ratio=0.5, **option)

    def same(a, b):
        return np.array_equal(a.faces, b.faces) and np.array_equal(a.vertices, b.vertices)

    def valence(result):
        return np.bincount(result.faces.ravel()).max()

    default = run()
    assert len(default.faces) == 16 and valence(default) == 7
    assert same(run(max_error=float("inf")), default)  # no bound
    assert len(run(max_error=0.0).faces) == len(f)  # no collapse is free here
    assert not same(run(boundary_weight=0.0), default)  # the borders are no longer held
    assert same(run(seam_weight=0), default)  # no seams in this input: nothing to weigh
    capped = run(max_valence=np.int64(3))  # no collapse may raise a valence above the larger endpoint's
    assert valence(capped) <= np.bincount(f.ravel()).max() < valence(default) and abs(len(capped.faces) - 16) <= 2
    assert abs(len(run(min_quality=0).faces) - 16) <= 2  # the sliver guard off: still a valid level

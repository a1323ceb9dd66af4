"""The active-set weight solver against brute force over every support set, and its KKT conditions."""
from __future__ import annotations

import itertools

import numpy as np
import pytest

from skinlod import _core


def objective(H, a0, lam, a):
    return a @ H @ a + lam * np.sum((a - a0) ** 2)


def brute_force(H, a0, lam):
    """Exact minimiser: the best KKT point over all 2^n - 1 supports."""
    n = len(a0)
    G = H + lam * np.eye(n)
    g = -lam * a0
    best, best_val = None, np.inf
    for size in range(1, n + 1):
        for support in itertools.combinations(range(n), size):
            s = list(support)
            Gs = G[np.ix_(s, s)]
            y1 = np.linalg.solve(Gs, -g[s])
            y2 = np.linalg.solve(Gs, np.ones(size))
            mu = (y1.sum() - 1.0) / y2.sum()
            a = np.zeros(n)
            a[s] = y1 - mu * y2
            if a.min() < -1e-12:
                continue
            val = objective(H, a0, lam, a)
            if val < best_val:
                best, best_val = a, val
    return np.clip(best, 0, None), best_val


def random_problem(rng, n, rank):
    B = rng.normal(size=(n, rank)) * rng.uniform(0.1, 10.0)
    H = B @ B.T
    if rng.uniform() < 0.2:  # bones that move alike: nearly identical columns
        H = np.outer(np.ones(n), np.ones(n)) * rng.uniform(0.5, 2.0) + 1e-9 * H
    a0 = rng.dirichlet(np.ones(n))
    a0[rng.uniform(size=n) < 0.3] = 0.0
    if a0.sum() == 0:
        a0[rng.integers(n)] = 1.0
    a0 /= a0.sum()
    mean_diag = np.trace(H) / n
    lam = (10.0 ** rng.uniform(-6, -2)) * mean_diag if mean_diag > 0 else 1.0
    return H, a0, lam


def kkt_residual(H, a0, lam, a):
    """Largest violation of the KKT conditions of the simplex QP at a."""
    n = len(a)
    G = H + lam * np.eye(n)
    grad = G @ a - lam * a0
    free = a > 0
    mu = -grad[free].mean()
    scale = 1.0 + np.abs(grad).max()
    stationarity = np.abs(grad[free] + mu).max() / scale
    dual = max(0.0, -(grad[~free] + mu).min() / scale) if (~free).any() else 0.0
    primal = max(abs(a.sum() - 1.0), max(0.0, -a.min()))
    return max(stationarity, dual, primal)


@pytest.mark.parametrize("seed", range(6))
def test_matches_brute_force_on_random_problems(seed):
    rng = np.random.default_rng(seed)
    for _ in range(500):
        n = int(rng.integers(1, 8))
        rank = int(rng.integers(0, n + 1))  # rank 0 (H = 0) and rank 1 included
        H, a0, lam = random_problem(rng, n, rank)
        start = a0 if rng.uniform() < 0.5 else rng.dirichlet(np.ones(n))
        a, iterations, converged = _core.solve_simplex_qp(H, a0, lam, start)
        assert converged, (H, a0, lam)
        ref, ref_val = brute_force(H, a0, lam)
        val = objective(H, a0, lam, a)
        scale = abs(ref_val) + lam + 1e-300
        assert val <= ref_val + 1e-9 * scale, (val, ref_val)
        # Strictly convex: the minimiser is unique, so the points agree too.
        cond = np.linalg.cond(H + lam * np.eye(n))
        assert np.abs(a - ref).max() <= 1e-9 * max(1.0, cond), (a, ref)
        assert kkt_residual(H, a0, lam, a) < 1e-8
        assert a.min() >= 0.0 and abs(a.sum() - 1.0) < 1e-12


def test_singular_hessian_is_decided_by_the_regulariser():
    # Two bones that move identically: any split has the same error; the answer must be a0.
    H = np.ones((2, 2))
    a0 = np.array([0.3, 0.7])
    a, _, converged = _core.solve_simplex_qp(H, a0, 1e-6)
    assert converged
    np.testing.assert_allclose(a, a0, atol=1e-9)


def test_zero_hessian_returns_target():
    a0 = np.array([0.2, 0.0, 0.8])
    a, _, _ = _core.solve_simplex_qp(np.zeros((3, 3)), a0, 1.0)
    np.testing.assert_allclose(a, a0, atol=1e-12)


def test_bound_becomes_active():
    # Bone 0 costs a lot, bone 1 nothing: all weight goes to bone 1 despite the target.
    H = np.diag([100.0, 0.0])
    a, _, _ = _core.solve_simplex_qp(H, np.array([0.5, 0.5]), 1e-4)
    assert a[0] < 1e-5 and a[1] > 1 - 1e-5


def test_rejects_infeasible_start_and_bad_lambda():
    with pytest.raises(ValueError, match="starting point"):
        _core.solve_simplex_qp(np.eye(2), np.array([0.5, 0.5]), 1e-3, np.array([2.0, -1.0]))
    with pytest.raises(ValueError, match="lambda"):
        _core.solve_simplex_qp(np.eye(2), np.array([0.5, 0.5]), 0.0)
    with pytest.raises(ValueError, match="shape"):
        _core.solve_simplex_qp(np.eye(3), np.array([0.5, 0.5]), 1e-3)

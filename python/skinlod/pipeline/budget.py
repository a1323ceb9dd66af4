"""The file's triangle budget shared across its meshes.

Owns the arithmetic of budgets: level ratios or face counts -> triangle totals, the proportional split of
a total over meshes (:func:`split_budget`), and the rebalancing that moves what a mesh could not remove
onto the meshes that can take it. No mesh, no decimation: numbers in, numbers out.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from skinlod.errors import InputError

# Decimation passes at most: the first, then re-runs of the meshes that take over another mesh's shortfall.
MAX_PASSES = 4


def split_budget(total: int, weights: Sequence[float], low: Sequence[int], high: Sequence[int]) -> np.ndarray:
    """Integers x with low <= x <= high, summing to ``total`` when the bounds allow, proportional to
    ``weights`` (largest remainder; what a clamped share cannot take goes to the others)."""
    weights = np.asarray(weights, dtype=np.float64)
    low = np.asarray(low, dtype=np.int64)
    high = np.maximum(np.asarray(high, dtype=np.int64), low)
    total = int(np.clip(total, low.sum(), high.sum()))
    fixed = np.zeros(len(weights), dtype=bool)
    x = low.copy()
    for _ in range(len(weights) + 1):
        free = ~fixed
        rest = total - x[fixed].sum()
        w = np.where(free, np.maximum(weights, 0.0), 0.0)
        if w.sum() <= 0:
            w = free.astype(np.float64)
        exact = rest * w / w.sum()
        share = np.floor(exact).astype(np.int64)
        leftover = int(rest - share[free].sum())
        order = [i for i in np.argsort(-(exact - share), kind="stable") if free[i]]
        for i in order[:max(leftover, 0)]:
            share[i] += 1
        x = np.where(free, np.clip(share, low, high), x)
        clamped = free & ((share < low) | (share > high))
        if not clamped.any():
            break
        fixed |= clamped
    return x


def level_budgets(total_faces: int, levels: Sequence[float | int]) -> tuple[list[float], list[int]]:
    """(ratios, triangle totals) of the levels; floats are ratios in (0, 1], integers face counts."""
    ratios, totals = [], []
    for item in levels:
        if isinstance(item, (bool, np.bool_)):
            raise InputError(f"a level must be a ratio in (0, 1] or a face count, got {item!r}")
        if isinstance(item, (int, np.integer)):
            if item < 1:
                raise InputError(f"a target face count must be at least 1, got {item}")
            count = min(int(item), total_faces)
        else:
            if not 0.0 < float(item) <= 1.0:
                raise InputError(f"ratio must be in (0, 1], got {item}")
            count = max(1, int(round(float(item) * total_faces)))
        totals.append(count)
        ratios.append(count / total_faces if isinstance(item, (int, np.integer)) else float(item))
    return ratios, totals


def initial_targets(face_counts: np.ndarray, totals: list[int]) -> np.ndarray:
    """(meshes, levels) proportional shares, at least 1 face each, non-increasing along the levels."""
    targets = np.zeros((len(face_counts), len(totals)), dtype=np.int64)
    for i, total in enumerate(totals):
        targets[:, i] = split_budget(total, face_counts, np.ones_like(face_counts), face_counts)
    return np.minimum.accumulate(targets, axis=1)


def rebalance(targets: np.ndarray, reached: np.ndarray, totals: list[int], face_counts: np.ndarray,
              first: bool, floors: np.ndarray | None = None) -> np.ndarray:
    """New targets moving each level's miss (reached total - budget) onto the meshes able to take it;
    ``floors`` (per mesh) are the fewest faces a mesh may be given (default 1; see :mod:`.floors`)."""
    floors = np.ones(len(targets), dtype=np.int64) if floors is None else np.asarray(floors, dtype=np.int64)
    new = targets.copy()
    levels = targets.shape[1]
    for i in range(levels):
        miss = int(reached[:, i].sum()) - totals[i]
        if abs(miss) <= max(1, totals[i] // 500):
            continue
        if miss > 0:  # meshes that reached their target can go lower (not below 1 or the next level's target)
            able = reached[:, i] <= targets[:, i]
            room = np.where(able, np.maximum(new[:, i] - floors, 0), 0)
        else:  # meshes below their share can go higher (not above the previous level or their faces)
            ceiling = face_counts if i == 0 else new[:, i - 1]
            room = np.maximum(np.minimum(ceiling, face_counts) - new[:, i], 0)
            room = np.where(reached[:, i] <= targets[:, i], room, 0)
        if room.sum() == 0:
            continue
        need = min(abs(miss), int(room.sum()))
        if first:  # proportional to the shares, so that no mesh is decimated much more than the others
            weights = np.where(room > 0, new[:, i], 0)
        else:  # small residuals: to the largest able mesh, so that only one mesh is decimated again
            weights = np.zeros(len(room))
            weights[int(np.argmax(np.where(room > 0, new[:, i], -1)))] = 1.0
        delta = split_budget(need, weights, np.zeros_like(room), room)
        new[:, i] += -delta if miss > 0 else delta
    # One decimation run per mesh needs non-increasing targets along the levels.
    return np.minimum.accumulate(new, axis=1)

"""Where a file's triangles go: each level's budget split over its meshes by their error, not their size.

    curves = [error_curve(level_counts, level_errors, unit) for each mesh]   # from one probe run per mesh
    targets = balanced_targets(curves, face_counts, totals)                  # (meshes, levels)

A file's meshes are simplified one decimation run each, so each level's budget must be split over them
first. Split in proportion to their triangles, a detailed head and a flat shield get the same ratio; one
greedy run over the whole file would instead take the cheapest collapses of any mesh first, and stop every
mesh at the same marginal cost. This module does that: each mesh's probe run (levels on a fixed grid, the
same one the error floors read) gives its marginal collapse cost against its face count, in the file's
units; a level's budget is met by the one cost threshold at which the meshes' counts add up to it, read
off the curves (log-linear between the grid's levels). The threshold is monotonic in the budget, so a
smaller budget never gives a mesh more triangles.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from skinlod.io import Asset, SkinnedMesh, posing

__all__ = ["ErrorCurve", "error_curve", "balanced_targets"]


@dataclass
class ErrorCurve:
    """A mesh's marginal collapse cost against its face count: ``counts`` decreasing (the first one the
    mesh's own faces), ``costs`` the largest cost paid down to each count, non-decreasing, in file units."""

    counts: np.ndarray
    costs: np.ndarray

    def count_at(self, cost: float) -> float:
        """The fewest faces the mesh reaches paying at most ``cost`` per collapse (log-linear between the
        probe's levels; its last level's count where every probed collapse is cheaper)."""
        c, e = self.counts, self.costs
        if cost >= e[-1]:
            return float(c[-1])
        i = int(np.searchsorted(e, cost, side="right"))  # e[i-1] <= cost < e[i]
        if i == 0:
            return float(c[0])
        lo, hi = np.log(max(e[i - 1], 1e-300)), np.log(max(e[i], 1e-300))
        t = 0.0 if hi <= lo else (np.log(max(cost, 1e-300)) - lo) / (hi - lo)
        return float(c[i - 1] * (c[i] / c[i - 1]) ** t)


def error_curve(counts: Sequence[int], costs: Sequence[float], faces: int, unit: float) -> ErrorCurve:
    """The curve of one probe run: its levels' face ``counts`` and largest collapse ``costs`` so far, the
    mesh's ``faces`` in all (cost 0), ``unit`` the factor to the file's units (per example pose, world
    lengths: see :func:`skinlod.pipeline.run`)."""
    order = np.argsort(-np.asarray(counts, dtype=np.float64), kind="stable")
    c = np.concatenate([[faces], np.asarray(counts, dtype=np.float64)[order]])
    e = np.concatenate([[0.0], np.maximum.accumulate(np.asarray(costs, dtype=np.float64)[order] * unit)])
    keep = np.concatenate([[True], c[1:] < c[:-1]])
    return ErrorCurve(c[keep], e[keep])


def balanced_targets(curves: Sequence[ErrorCurve], face_counts: np.ndarray, totals: Sequence[int]) -> np.ndarray:
    """(meshes, levels) face targets: per level the counts of the meshes at the one cost threshold where
    they sum to that level's total (rounded, the sum kept), non-increasing along the levels."""
    face_counts = np.asarray(face_counts, dtype=np.int64)
    targets = np.zeros((len(curves), len(totals)), dtype=np.int64)
    costs = np.unique(np.concatenate([c.costs for c in curves]))
    for i, total in enumerate(totals):
        def counts(cost: float) -> np.ndarray:
            return np.array([c.count_at(cost) for c in curves])

        if total >= face_counts.sum():  # the input itself (LOD0): even the free collapses wait
            x = face_counts.astype(np.float64)
        elif counts(costs[-1]).sum() >= total:  # even the coarsest probed levels: all at their last
            x = counts(costs[-1])
        else:
            lo, hi = 0.0, float(costs[-1])  # counts(lo) >= total > counts(hi)
            for _ in range(100):
                mid = 0.5 * (lo + hi) if hi < 1e-300 or lo <= 0 else float(np.sqrt(lo * hi))
                if counts(mid).sum() >= total:
                    lo = mid
                else:
                    hi = mid
                if hi - lo <= 1e-12 * hi:
                    break
            x = counts(lo)
        share = np.floor(x).astype(np.int64)
        short = int(total - share.sum())
        for k in np.argsort(-(x - share), kind="stable")[:max(short, 0)]:
            share[k] += 1
        targets[:, i] = np.clip(share, 1, face_counts)
    return np.minimum.accumulate(targets, axis=1)


def cost_unit(asset: Asset, mesh: SkinnedMesh, pose_sets: dict) -> float:
    """The factor that makes a mesh's collapse costs comparable with the file's other meshes': per example
    pose (a skinned mesh's costs sum over its poses; a rigid one has one, its rest pose), in world units
    (a rigid mesh is simplified in its node's space: x its world scale^4, area x squared distance), once
    per node that instances it."""
    if mesh.is_skinned:
        return 1.0 / len(pose_sets[mesh.skin_index].matrices)
    worlds = posing.rest_world_matrices(asset, [int(n) for n in mesh.node_indices])
    return float(sum(abs(np.linalg.det(w[:3, :3])) ** (4.0 / 3.0) for w in worlds))

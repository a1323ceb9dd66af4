"""``--max-error E``: levels that stop early where a coarser level would be more than E % of the
diagonal away from the original.

The measure is the one of ``skinlod evaluate`` and bench/quality.py (the RMS of the two-sided
surface distance), taken on the EXAMPLE poses (worst pose) on every skinned mesh (the worst mesh), in
% of ONE diagonal for the file: the rest bounding box of all its skinned meshes (a small mesh, an eye,
is not measured against its own tiny box). Rigid parts are not measured, as in ``skinlod evaluate``.
One decimation run gives a ladder of candidate levels (the requested ones and geometric steps of
:data:`LADDER_STEP` between them and the input); each level takes the coarsest candidate, no finer
than its own budget asks, whose error is under E, found by bisection (errors grow as triangles go).
Held-out poses (frames between the examples, other random poses) stay under E in
tests/test_error_budget.py and bench/batch.py, since the bound is the worst example pose.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Sequence

import numpy as np

from skinlod.errors import InputError
from skinlod.evaluate import pose_errors, skin
from skinlod.io import Asset
from skinlod.io.posing import bone_matrices
from skinlod.pipeline import LodRun, MeshLods, simplify_asset
from skinlod.poses import held_out_split, parse_pose_spec, random_poses

LADDER_STEP = 0.85  # ratio of triangle counts between neighbouring candidates
SAMPLES = 4000  # surface samples per pose (the per-pose RMS is stable to ~1 %, see pose_errors)


def _ladder(total: int, budgets: list[int]) -> list[int]:
    """Decreasing triangle counts: the input, the budgets, and steps of LADDER_STEP down to the last."""
    counts = {total, *budgets}
    count = float(total)
    while count * LADDER_STEP > budgets[-1]:
        count *= LADDER_STEP
        counts.add(int(round(count)))
    return sorted(counts, reverse=True)


def _pick(run: LodRun, indices: Sequence[int]) -> LodRun:
    """The levels ``indices`` of a ladder run as a run of their own."""
    meshes = []
    for lods in run.meshes:
        result = replace(lods.result, levels=[lods.result.levels[j] for j in indices])
        meshes.append(MeshLods(mesh=lods.mesh, result=result, geometries=[lods.geometries[j] for j in indices],
                               targets=[lods.targets[j] for j in indices], runs=lods.runs))
    return LodRun(meshes=meshes, ratios=[run.ratios[j] for j in indices], pose_labels=run.pose_labels,
                  seconds=dict(run.seconds), report=list(run.report), budgets=[run.budgets[j] for j in indices],
                  untouched_triangles=run.untouched_triangles, passes=run.passes)


def simplify_within_error(asset: Asset, levels: Sequence[float | int], max_error: float, **options) -> LodRun:
    """:func:`skinlod.pipeline.simplify_asset` of ``levels``, each level no coarser than ``max_error`` % of
    the diagonal allows (see the module docstring). ``run.report`` says which levels stopped early."""
    if not max_error > 0:
        raise InputError(f"max_error must be > 0 (% of the diagonal), got {max_error}")
    simplified = [*asset.meshes, *([] if options.get("skinned_only") else asset.rigid_meshes)]
    total = sum(len(m.faces) for m in simplified)
    from_ratio = [max(1, int(round(float(x) * total))) if not isinstance(x, (int, np.integer)) else min(int(x), total)
                  for x in levels]
    ladder = _ladder(total, from_ratio)
    run = simplify_asset(asset, ladder, **options)
    spec = options.get("poses", "auto")
    if spec == "auto":
        spec = "anim:16" if asset.animations else "random:16:45"
    examples = {m.mesh.skin_index: parse_pose_spec(spec, asset, m.mesh.skin_index).matrices
                for m in run.meshes if m.mesh.is_skinned}
    diagonal = file_diagonal(asset, run)
    cache: dict[int, float] = {}

    def error(j: int) -> float:
        if j not in cache:
            cache[j] = max((float(np.max(e)) for e in _level_rms(asset, run, j, examples, diagonal, SAMPLES)),
                           default=0.0)
        return cache[j]

    chosen, notes, stops = [], [], {}
    counts = run.file_triangle_counts()
    for i, budget in enumerate(from_ratio):
        want = ladder.index(budget)
        if want == 0 or error(want) <= max_error:
            chosen.append(want)
            continue
        lo, hi = 0, want  # error(lo) is the input's (0); find the largest index <= want under the bound
        while hi - lo > 1:
            mid = (lo + hi) // 2
            lo, hi = (mid, hi) if error(mid) <= max_error else (lo, mid)
        chosen.append(lo)
        stops[i] = counts[want]
        notes.append(f"level {i}: stopped at {counts[lo]} triangles instead of "
                     f"{counts[want]} (--max-error {max_error:g} %: {error(want):.3g} % there, "
                     f"{error(lo):.3g} % here)")
    chosen = [int(j) for j in np.maximum.accumulate(chosen)]  # levels never grow
    picked = _pick(run, chosen)
    picked.report += notes
    picked.error_stops = stops
    return picked


def file_diagonal(asset: Asset, run: LodRun) -> float:
    """The bounding-box diagonal of every skinned mesh of ``run`` in the file's rest pose."""
    points = []
    for lods in run.meshes:
        mesh = lods.mesh
        if mesh.is_skinned:
            rest = bone_matrices(asset, mesh.skin_index)[None]
            points.append(skin(mesh.vertices[np.unique(mesh.faces)], mesh.joints[np.unique(mesh.faces)],
                               mesh.weights[np.unique(mesh.faces)], rest)[0])
    if not points:
        return 0.0
    stacked = np.concatenate(points)
    return float(np.linalg.norm(stacked.max(axis=0) - stacked.min(axis=0)))


def _level_rms(asset: Asset, run: LodRun, j: int, poses: dict[int, np.ndarray], diagonal: float,
               samples: int) -> list[np.ndarray]:
    """Per skinned mesh, the per-pose RMS distance of level ``j`` in % of ``diagonal``."""
    out = []
    for lods in run.meshes:
        mesh, g = lods.mesh, lods.geometries[j]
        if not mesh.is_skinned or (len(g.faces) == len(mesh.faces) and np.array_equal(g.vertices, mesh.vertices)):
            continue
        e = pose_errors(mesh, (g.vertices, g.faces, g.joints, g.weights), poses[mesh.skin_index],
                        samples_per_pose=samples, rest_pose=bone_matrices(asset, mesh.skin_index))
        out.append(np.asarray(e.rms) * e.diagonal / diagonal)
    return out


def held_out_errors(asset: Asset, run: LodRun, samples: int = 5000) -> list[float]:
    """Per level, the worst skinned mesh's mean RMS distance on held-out poses (frames between the
    example frames, or random poses of a seed the simplifier does not use), in % of the file's
    :func:`file_diagonal`."""
    held_out = {}
    for lods in run.meshes:
        skin_index = lods.mesh.skin_index
        if lods.mesh.is_skinned and skin_index not in held_out:
            held_out[skin_index] = (held_out_split(asset, skin_index, 16, 32)[1] if asset.animations else
                                    random_poses(asset, skin_index, 32, max_angle_deg=45.0, seed=1000)).matrices
    diagonal = file_diagonal(asset, run)
    return [round(max((float(np.mean(e)) for e in _level_rms(asset, run, j, held_out, diagonal, samples)),
                      default=0.0), 5) for j in range(len(run.ratios))]

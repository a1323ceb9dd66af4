"""Error floors: how far the file's shared budget may push one of its meshes.

A mesh is AT ITS FLOOR at a level when going lower would take it past a rest-pose two-sided Hausdorff
distance of ``bound`` x its own bounding-box diagonal (default :data:`ERROR_FLOOR`), or would turn faces
over against the original's orientation (more than :data:`TURNED_OVER_SHARE` of the level's area facing
against its source face). A mesh at its floor keeps its triangles and the file's other meshes pay (see
skinlod.pipeline.run); when they cannot, the level stops short. Floors guard the SHARED budget: a
file with one mesh to simplify gets the ratio asked for (there is no other mesh to pay).

    over_floor(mesh, level, 0.1)           # True when the level breaks the floor
    lowest_within(mesh, levels, 0.1)       # the fewest faces among a probe run's levels that keep it
"""
from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from skinlod.api import Level, SimplifyResult
from skinlod.evaluate import surface_distance
from skinlod.io import SkinnedMesh

from .budget import MAX_PASSES, rebalance

__all__ = ["ERROR_FLOOR", "TURNED_OVER_SHARE", "FLOOR_SAMPLES", "PROBE_LEVELS", "PROBE_LOWEST", "rest_hausdorff", "turned_over",
           "over_floor", "probe_targets", "probe_grid", "lowest_within", "apply_floors"]

# Default bound: a mesh's rest-pose Hausdorff distance at most 10 % of its own bounding-box diagonal.
# RobotExpressive at 10 % without floors reached 19-25 % on its head, shoulders and hands (shards).
ERROR_FLOOR = 0.10
# Turned-over faces tolerated, as an area share of the level. Smooth characters turn 0.02-0.15 % over
# at 25-5 % (Male_Adult_08: slivers in folds), red_robot's body 1.7-3.2 % at 25-10 % (faces that travel
# around its spheres over many collapses), RobotExpressive's hands 1.5-3 % at 10 % (shards, which the
# Hausdorff bound catches: 19 %).
TURNED_OVER_SHARE = 0.05
# Area samples per surface for the Hausdorff distance (plus every vertex: exact where the farthest
# point is a vertex, as it is for shards).
FLOOR_SAMPLES = 2000
# The probe run's levels: PROBE_LEVELS face counts, geometric from PROBE_LOWEST x the mesh's faces up to
# all of them (steps of 22 %). The same grid whatever the level's budget: a mesh's floor is then its
# own, not the budget's, and a smaller budget never gives the file more triangles (a grid from the
# target up, as before, put the Knight's floors higher at 5 % than at 10 %: 1,304 triangles for 1,220).
PROBE_LEVELS = 24
PROBE_LOWEST = 0.01


def _diagonal(vertices: np.ndarray) -> float:
    return float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0))) if len(vertices) else 0.0


def rest_hausdorff(mesh: SkinnedMesh, level: Level, samples: int = FLOOR_SAMPLES) -> float:
    """Two-sided Hausdorff distance of the level to the mesh in the rest pose, as a fraction of the
    mesh's bounding-box diagonal."""
    diagonal = _diagonal(mesh.vertices)
    if diagonal <= 0 or len(level.faces) == 0:
        return 0.0
    return surface_distance((mesh.vertices, mesh.faces), (level.vertices, level.faces), samples=samples)["max"] / diagonal


def turned_over(mesh: SkinnedMesh, level: Level) -> float:
    """Area share of the level's faces whose normal points against their source face's (rest pose)."""
    def normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
        return np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])

    new = normals(level.vertices, level.faces)
    old = normals(mesh.vertices, mesh.faces)[level.source_face]
    area = np.linalg.norm(new, axis=1)
    total = area.sum()
    return float(area[np.einsum("fd,fd->f", new, old) < 0].sum() / total) if total > 0 else 0.0


def over_floor(mesh: SkinnedMesh, level: Level, bound: float) -> bool:
    """The level takes the mesh past its floor (see the module docstring)."""
    if level.target_faces >= len(mesh.faces):
        return False
    return turned_over(mesh, level) > TURNED_OVER_SHARE or rest_hausdorff(mesh, level) > bound


def probe_targets(low: int, high: int, count: int = PROBE_LEVELS) -> list[int]:
    """Face counts from ``high`` down to ``low``, geometric, distinct (the probe grid of a mesh of ``high``
    faces is ``probe_targets(PROBE_LOWEST * high, high)``)."""
    low, high = max(int(low), 1), max(int(high), 1)
    if high <= low:
        return [low]
    steps = np.unique(np.round(low * (high / low) ** np.linspace(0.0, 1.0, count)).astype(np.int64))
    return [int(x) for x in steps[::-1]]


def probe_grid(faces: int) -> list[int]:
    """The probe run's levels of a mesh of ``faces`` triangles (its own grid, whatever the budget)."""
    return probe_targets(int(np.ceil(PROBE_LOWEST * faces)), faces)


def lowest_within(mesh: SkinnedMesh, levels: Sequence[Level], bound: float) -> int:
    """The fewest faces among ``levels`` (one run, finest first) such that no level from the finest down
    to it breaks the floor; the mesh's face count when even the finest does."""
    floor = len(mesh.faces)
    for level in levels:
        if over_floor(mesh, level, bound):
            break
        floor = min(floor, len(level.faces))
    return floor


def apply_floors(jobs: Sequence[SkinnedMesh], results: list[SimplifyResult], targets: np.ndarray, reached: np.ndarray,
                 runs: np.ndarray, floors: np.ndarray, totals: list[int], face_counts: np.ndarray,
                 probes: Sequence[SimplifyResult | None],
                 decimate: Callable[[int, np.ndarray], SimplifyResult],
                 reached_of: Callable[[SkinnedMesh, SimplifyResult], list[int]], bound: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Raise the targets of meshes whose levels break their floor to the fewest faces that keep it (one
    probe run of :data:`PROBE_LEVELS` levels per such mesh, on its own grid), and let the others take over what those
    keep (:func:`.budget.rebalance` with the floors), in passes while a mesh newly breaks its floor.
    ``probes``: per mesh its probe run on :func:`probe_grid` if one was made already (the allocation's),
    else None. ``results``, ``runs``, ``floors`` are updated in place; returns the new (targets, reached)."""
    checked = [False] * len(jobs)
    for _ in range(MAX_PASSES):
        raised = False
        for k, mesh in enumerate(jobs):
            if checked[k]:
                continue
            checked[k] = True
            if not any(over_floor(mesh, lv, bound) for lv in results[k].levels):
                continue
            probe = probes[k]
            if probe is None:
                probe = decimate(k, np.array(probe_grid(len(mesh.faces))))
                runs[k] += 1
            floors[k] = max(int(floors[k]), lowest_within(mesh, probe.levels, bound))
            raised = True
        if not raised:
            break
        new = np.minimum(np.maximum(targets, floors[:, None]), face_counts[:, None])
        guess = np.where(new > targets, new, np.maximum(reached, new))  # a floored mesh reaches its floor
        new = rebalance(new, guess, totals, face_counts, first=True, floors=floors)
        new = np.maximum(new, np.minimum(floors, face_counts)[:, None])
        again = np.nonzero((new != targets).any(axis=1))[0]
        targets = new
        for k in again:
            results[k] = decimate(int(k), targets[k])
            runs[k] += 1
            reached[k] = reached_of(jobs[k], results[k])
            checked[k] = False
    return targets, reached


def floor_note(run, totals: list[int], bound: float) -> str | None:
    """The one report line of a run whose levels the floors keep above their budget (``run.stopped_short``)."""
    if not run.stopped_short:
        return None
    counts = run.triangle_counts()
    levels = ", ".join(f"level {i} has {counts[i]} triangles for a budget of {totals[i]}" for i in run.stopped_short)
    last = run.stopped_short[-1]
    per_mesh = ", ".join(f"{m.mesh.name} {m.reached[last]}/{len(m.mesh.faces)}"
                         + (" (floor)" if m.mesh.mesh_index in run.floors else "") for m in run.meshes)
    return (f"stopped short of the ratio within the error floors (rest-pose Hausdorff <= {100 * bound:g} % of each "
            f"mesh's size, at most {100 * TURNED_OVER_SHARE:g} % of its area turned over): {levels}; triangles per "
            f"mesh at level {last}: {per_mesh}")

"""Bone LOD's last word, per level: of three ways to take joints away, the one that predicts unseen
poses best.

The candidates, each a whole core run with the same levels:
  - "re-solved": the joint reduction's weights (strengths cross-validated per removed joint on the
    example poses), the collapses made with the reduced skeleton;
  - "reparented": the engines' rule (a removed joint's weight to its nearest kept ancestor) before the
    collapses;
  - "every joint, reparented after": the level made with every joint, the same joints then removed by
    the engines' rule (what an engine does to a LOD it is given).
The refit (on by default) fits each level's weights to every example pose, which undoes part of what the
cross-validation chose, and a level made with fewer joints collapses differently: on a file whose
examples say little about the removed joints (Male_Adult_08 at 10 % with 20 of its 80 joints) another
candidate predicts unseen poses better (bench/bone_lod.py). The probes decide, never fitted: random
joint rotations (:data:`skinlod.bone_lod.PROBE_POSES`) and, for a file with animation, clip frames that
are not example poses (:func:`skinlod.poses.probe_frames`); random rotations alone preferred on
Male_Adult_08 at 10 % a candidate that the file's own clips show worse. Per set the two-sided surface
RMS, the same samples for every candidate; the score (:func:`relative_score`) weighs the sets alike. The
reparented level, the engines' rule, stays unless another scores better by PROBE_MARGIN: between nearly
equal candidates the probes cannot tell, and then the level a user gets is never worse than that rule.
"""
from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from skinlod import _core
from skinlod.bone_lod import JointPlan
from skinlod.evaluate import area_samples, skin

__all__ = ["CANDIDATES", "PROBE_MARGIN", "PROBE_SAMPLES", "REFERENCE", "probe_errors", "pick", "relative_score",
           "unfitted", "best_per_level"]

CANDIDATES = ("re-solved", "reparented", "every joint, reparented after")
# Area samples per surface (fixed in the rest pose, followed through the probe poses): enough that the
# candidates' ranking is stable where they differ by more than ~1 % (evaluate.DEFAULT_SAMPLES' table).
PROBE_SAMPLES = 4000
# Another candidate replaces the reparented level only when its score is lower by more than this
# fraction: below it the probes' ranking is sampling noise (~0.3 % at 4,000 samples and 16 poses). With
# the re-solve as the one that stays (before), Male_Adult_08 at 10 % kept it at 0.3-0.8 % worse than
# reparenting on the probes and 1.7-1.8x reparenting's held-out increase in two of four jittered runs.
PROBE_MARGIN = 0.005
REFERENCE = 1  # the index in CANDIDATES of the level that stays: reparented


def _areas(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    t = v[f]
    return 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)


def _posed_points(posed: np.ndarray, faces: np.ndarray, face: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """(P, s, 3): the samples (face, barycentric) of a surface whose vertices are posed (P, n, 3)."""
    corners = posed[:, faces[face]]  # (P, s, 3, 3)
    return np.einsum("sk,pskd->psd", bary, corners)


def probe_errors(original: Sequence[np.ndarray], levels: Sequence[dict], probes: np.ndarray,
                 samples: int = PROBE_SAMPLES, seed: int = 0) -> np.ndarray:
    """(L,) float: per level (a core level: ``vertices``, ``faces``, ``joints``, ``weights``), the two-sided
    RMS distance to ``original`` (vertices (n, 3), faces (m, 3), joints (n, k), weights (n, k)) over the
    probe poses ``probes`` (P, B, 3 or 4, 4), in % of the original's rest bounding-box diagonal."""
    v, f, j, w = original
    posed_a = skin(v, j, w, probes)
    points_a = _posed_points(posed_a, f, *area_samples(_areas(v, f), samples, np.random.default_rng(seed)))
    diagonal = float(np.linalg.norm(np.ptp(v[np.unique(f)], axis=0)))
    posed_b, points_b = [], []
    for level in levels:
        vb, fb = level["vertices"], level["faces"]
        posed_b.append(skin(vb, level["joints"], level["weights"], probes))
        points_b.append(_posed_points(posed_b[-1], fb, *area_samples(_areas(vb, fb), samples,
                                                                     np.random.default_rng(seed + 1))))
    total = np.zeros(len(levels))
    for p in range(len(probes)):
        # Every level's samples against the posed original in one query (one tree).
        to_original = _core.closest_points(np.ascontiguousarray(posed_a[p]), f,
                                           np.ascontiguousarray(np.concatenate([q[p] for q in points_b])))[0]
        for i, level in enumerate(levels):
            to_level = _core.closest_points(np.ascontiguousarray(posed_b[i][p]), level["faces"],
                                            np.ascontiguousarray(points_a[p]))[0]
            back = to_original[i * samples:(i + 1) * samples]
            total[i] += 0.5 * (np.maximum(to_level, 0.0).mean() + np.maximum(back, 0.0).mean())
    return 100.0 * np.sqrt(total / len(probes)) / diagonal


def _same(a: dict, b: dict) -> bool:
    return all(np.array_equal(a[key], b[key]) for key in ("vertices", "faces", "joints", "weights"))


def best_per_level(solved: list[dict], joint_levels: list[dict],
                   run_core: Callable[[JointPlan | None], tuple[list[dict], dict]], plan: JointPlan,
                   original: Sequence[np.ndarray]) -> tuple[list[dict], list[dict], list[str]]:
    """The core levels to keep (one candidate's per level), the joint report of each (the core's
    ``stats["joint_levels"]`` entry of the run it came from) and a report line per level that removes
    joints. ``solved``, ``joint_levels``: the re-solve's levels and joint report; ``run_core(plan)`` makes
    another run's (levels, stats) (None: every joint kept). Runs the other candidates only when some
    removal gave a vertex new weights."""
    reduced = [i for i, lv in enumerate(solved) if lv["kept_joints"] is not None
               and len(lv["kept_joints"]) < len(plan.parents)]
    if not reduced or plan.probe_poses is None or not any(j["changed_vertices"] for j in joint_levels):
        return solved, joint_levels, []
    reparented, reparent_stats = run_core(JointPlan(**{**plan.__dict__, "removal": "reparent"}))
    after = []
    for i, level in enumerate(run_core(None)[0]):
        level = dict(level, kept_joints=solved[i]["kept_joints"])
        level["joints"], level["weights"] = plan.on_kept_joints(level, [])  # the engines' rule, after the fact
        # Its refit was of the level with every joint: no report of it stands for the level written.
        level["refit"] = dict(level["refit"], applied=False)
        after.append(level)
    candidates = (solved, reparented, after)
    reports = (joint_levels, reparent_stats["joint_levels"], joint_levels)
    chosen, chosen_reports, notes = list(solved), list(joint_levels), []
    # Nothing to choose where the joints removed carry none of this mesh's vertices.
    pending = [i for i in reduced if not (_same(solved[i], reparented[i]) and _same(solved[i], after[i]))]
    # One evaluation per probe set for every level (the original posed and sampled once): (levels, sets,
    # candidates).
    sets = [poses for poses in (plan.probe_poses, plan.probe_frames) if poses is not None]
    errors = np.stack([probe_errors(original, [c[i] for i in pending for c in candidates], poses)
                       .reshape(len(pending), len(candidates)) for poses in sets], axis=1) if pending else np.zeros(0)
    for i, level_errors in zip(pending, errors):
        best = pick(level_errors)
        chosen[i] = candidates[best][i]
        if i < len(chosen_reports):
            chosen_reports[i] = reports[best][i]
        shown = [" and ".join(f"{e:.4f}" for e in level_errors[:, k]) for k in range(len(candidates))]
        others = ", ".join(f"{name} {text}" for k, (name, text) in enumerate(zip(CANDIDATES, shown)) if k != best)
        over = " over random poses and clip frames" if len(sets) > 1 else ""
        notes.append(f"level {i}: {CANDIDATES[best]} weights kept (probe-pose error {shown[best]} % of the "
                     f"diagonal{over}; {others})")
    return chosen, chosen_reports, notes


def pick(errors: np.ndarray) -> int:
    """The candidate kept, from its errors (sets, C) on the probe sets: the best score, if it beats the
    reparented level's by PROBE_MARGIN, else the reparented level (:data:`REFERENCE`)."""
    score = relative_score(errors, REFERENCE)
    best = int(np.argmin(score))
    return best if score[best] < 1.0 - PROBE_MARGIN else REFERENCE


def unfitted(frames: np.ndarray | None, examples: np.ndarray) -> np.ndarray | None:
    """The probe frames (P'', B, 3, 4) that are not one of the example poses (P, B, 3, 4), or None if none
    is left: a frame fitted to is no probe (a pose spec other than anim:16 can take the same times)."""
    if frames is None:
        return None
    scale = 1.0 + np.abs(examples).max()
    kept = frames[[np.abs(examples - frame).max(axis=(1, 2, 3)).min() > 1e-9 * scale for frame in frames]]
    return kept if len(kept) else None


def relative_score(errors: np.ndarray, reference: int = REFERENCE) -> np.ndarray:
    """(C,) the candidates' mean over the probe sets of their error there over the ``reference``
    candidate's (``errors`` (sets, C)): each set counts alike whatever its size of motion (random
    rotations move the surface more than clip frames do), and no unit enters."""
    first = errors[:, reference:reference + 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(first > 0, errors / first, np.where(errors > 0, np.inf, 1.0))
    return ratio.mean(axis=0)

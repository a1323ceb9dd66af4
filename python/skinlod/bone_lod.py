"""Bone LOD plans in array terms: which joints each level may keep, as the core takes them.

A level keeps at most its budget of joints. The core (``joint_reduction``) removes them one at a
time, cheapest first by the held-back cost: the increase of the pose-summed error when the joint's
vertices get new weights, measured on example poses the weights were not fitted to (interleaved
folds of the example set) and on probe poses (random joint rotations: the motion the examples may
lack). A joint may go when it is a leaf of the kept skeleton or, with probe poses, a link between
two kept joints (twist and helper bones, chain segments), whose vertices may then follow a blend of
both. The new weights are re-solved toward the reparented ones (each removed weight on its nearest
kept ancestor, the engines' rule) with a strength chosen per removal by that held-back cost, and
are the reparented ones themselves where no strength does better. Named removals
(``remove_joints``) go before the budget; ``removable_joints`` False protects a joint, and its
ancestors, from both. :func:`skinning_cost` is what a level costs a GPU skinning pass.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from skinlod.checks import as_array
from skinlod.errors import InputError

__all__ = ["JOINT_REMOVALS", "JOINT_SOLVER_KEYS", "JOINT_TARGETS", "PROBE_POSES", "PROBE_FRAMES", "JointPlan",
           "joint_plan", "ancestors", "descendants", "skinning_cost"]

JOINT_REMOVALS = ("solve", "reparent")
JOINT_TARGETS = ("original", "reduced")
# What joint_solver may set (defaults and meaning: cpp/skinlod/joint_reduction.hh, JointReductionParams):
# folds (int >= 1), strengths (positive floats), chain_links, neighbour_bones (bools), order ("reparent":
# cheapest first by the held-back cost of reparenting; "chosen": by that of the weights chosen).
JOINT_SOLVER_KEYS = ("folds", "strengths", "chain_links", "neighbour_bones", "order")
# The probe poses files get (skinlod.pipeline.joints): count, largest joint rotation (degrees; as the
# default random example poses), seed (apart from the example and benchmark seeds).
PROBE_POSES = (16, 45.0, 2609)
# Clip frames files with animation also get (skinlod.poses.probe_frames), for skinlod.joint_choice only:
# random rotations alone do not tell which candidate follows the file's own kind of motion.
PROBE_FRAMES = 8


@dataclass
class JointPlan:
    """What ``skinlod._core.simplify`` takes, levels in DECREASING face count (the core's order)."""

    parents: np.ndarray          # (B,) int64, -1 for a root
    removable: np.ndarray        # (B,) uint8
    max_joints: list[int]        # per level, -1: no budget
    removed: np.ndarray          # (L, B) uint8: must be gone by that level (closed below and onwards)
    removal: str
    notes: list[str]             # conflicts resolved (a protected joint kept its ancestors)
    target: str = "original"
    probe_poses: np.ndarray | None = None  # (P', B, 3, 4) float64: checked, never fitted
    probe_frames: np.ndarray | None = None  # (P'', B, 3, 4) float64: clip frames never fitted (the choice's)
    solver: dict = field(default_factory=dict)  # the re-solve's settings (JOINT_SOLVER_KEYS)

    def core_arguments(self) -> dict:
        return {"joint_parents": self.parents, "joint_removable": self.removable, "level_max_joints": self.max_joints,
                "level_removed_joints": self.removed, "joint_removal": self.removal, "joint_target": self.target,
                "joint_probe_poses": self.probe_poses, "joint_options": self.solver}

    def on_kept_joints(self, level: dict, report: list[str]) -> tuple[np.ndarray, np.ndarray]:
        """(joints, weights) of a core level with any weight left on a joint it removed moved to the
        nearest kept ancestor (the reparent rule), and a report line saying how many vertices: the
        written skin lists only the kept joints, so such a weight would make the file unwritable."""
        joints, weights, kept = level["joints"], level["weights"], level["kept_joints"]
        if kept is None:
            return joints, weights
        keep = np.zeros(len(self.parents), dtype=bool)
        keep[np.asarray(kept, dtype=np.int64)] = True
        stray = (weights > 0) & ~keep[joints]
        if not stray.any():
            return joints, weights
        joints, weights = joints.copy(), weights.copy()
        for row in np.flatnonzero(stray.any(axis=1)):
            total: dict[int, float] = {}
            for bone, w in zip(joints[row].tolist(), weights[row].tolist()):
                if w <= 0:
                    continue
                while bone >= 0 and not keep[bone]:
                    bone = int(self.parents[bone])
                bone = bone if bone >= 0 else int(np.flatnonzero(keep)[0])
                total[bone] = total.get(bone, 0.0) + w  # one slot per joint, however many moved onto it
            ranked = sorted(total.items(), key=lambda item: -item[1])
            joints[row], weights[row] = 0, 0.0
            joints[row, :len(ranked)] = [b for b, _ in ranked]
            weights[row, :len(ranked)] = [w for _, w in ranked]
        report.append(f"level of {len(level['faces'])} faces: {int(stray.any(axis=1).sum())} vertices kept weight "
                      "on a removed joint; moved to its nearest kept ancestor")
        return joints, weights

    def report(self, joint_levels: list[dict]) -> list[str]:
        """The notes and, per level of the core's report, a budget it could not reach."""
        return self.notes + [
            f"level {i}: joint budget {self.max_joints[i]} not reached ({len(j['kept'])} kept: the others are "
            "protected or carry weight without a kept ancestor)" for i, j in enumerate(joint_levels)
            if not j["budget_reached"]]


def descendants(parents: np.ndarray, roots: np.ndarray) -> np.ndarray:
    """(B,) bool: ``roots`` (B,) bool and every bone below one of them."""
    out = np.asarray(roots, dtype=bool).copy()
    for _ in range(len(parents)):  # one level of the tree per pass; stops when nothing changes
        grown = out | ((parents >= 0) & out[np.maximum(parents, 0)])
        if (grown == out).all():
            break
        out = grown
    return out


def ancestors(parents: np.ndarray, of: np.ndarray) -> np.ndarray:
    """(B,) bool: the strict ancestors of the bones in ``of``."""
    out = np.zeros(len(parents), dtype=bool)
    for b in np.flatnonzero(of):
        p = parents[b]
        while p >= 0 and not out[p]:
            out[p] = True
            p = parents[p]
    return out


def joint_plan(n_levels: int, n_bones: int, order: Sequence[int], joint_parents, joint_budgets=None,
               removable_joints=None, remove_joints=None, joint_removal: str = "solve",
               joint_target: str = "reduced", joint_probe_poses=None,
               joint_solver: Mapping[str, Any] | None = None, joint_probe_frames=None) -> JointPlan | None:
    """Checks the joint options of :func:`skinlod.simplify`; None when no joint is to be removed.

    ``order``: the caller's level indices in decreasing face count. ``joint_parents``: (B,) int, each
    bone's parent bone, -1 for a root. ``joint_budgets``: one entry per level (None: no budget; an int:
    joints kept; a float in (0, 1]: that fraction of the B joints, rounded). ``removable_joints``: (B,)
    bool, False protects a joint and its ancestors from every removal (default: all removable).
    ``remove_joints``: (L, B) bool, the joints to be gone from each level on (with every joint below
    them). ``joint_removal``: "solve" re-solves the weights of every vertex that loses a bone over
    the remaining ones (the collapses' QP and pose quadrics, regularised toward reparenting with a
    cross-validated strength, or reparenting itself where that predicts held-back poses better);
    "reparent" gives the weight to the nearest kept ancestor (the engines' rule, a baseline). Either
    happens before the level's collapses, which then see the reduced skeleton.
    ``joint_probe_poses``: (P', B, 4, 4) or (P', B, 3, 4) bone matrices of poses that each removal's
    cost is also measured on but nothing is fitted to, e.g. random joint rotations (the files'
    pipeline passes :data:`PROBE_POSES`); with them budgets may also remove links between two kept
    joints. Without them a joint that the example poses never move costs nothing to remove.
    ``joint_probe_frames``: like them, animation frames that are not example poses (the files' pipeline
    passes :func:`skinlod.poses.probe_frames`): only :mod:`skinlod.joint_choice` measures them, beside
    the probe poses (without probe poses there is no choice), and :func:`skinlod.simplify` leaves out
    any that equals an example pose.
    ``joint_solver``: expert settings of the re-solve (:data:`JOINT_SOLVER_KEYS`; bench/bone_lod.py
    compares them). ``joint_target``: what the collapses after a removal keep around the vertices it changed:
    "reduced" (default: the surface as the new weights deform it; after the first level's removal the
    pose quadrics are made again, at a coarser level each changed vertex carries its planes along, so a
    collapse pays what it adds and not what the removal already cost) or "original" (the input as its
    own weights deform it, which the reduced skeleton cannot follow: the collapses there look dear and
    the level spends its triangles on them; bench/bone_lod.py measured both).
    """
    if joint_removal not in JOINT_REMOVALS:
        raise InputError(f"joint_removal must be one of {', '.join(JOINT_REMOVALS)}, got {joint_removal!r}")
    if joint_target not in JOINT_TARGETS:
        raise InputError(f"joint_target must be one of {', '.join(JOINT_TARGETS)}, got {joint_target!r}")
    if joint_budgets is None and remove_joints is None:
        return None
    if joint_parents is None:
        raise InputError("joint_budgets / remove_joints need joint_parents (the parent bone of every bone, -1 for a root)")
    parents = as_array("joint_parents", joint_parents, np.int64, (n_bones,))
    if ((parents < -1) | (parents >= n_bones) | (parents == np.arange(n_bones))).any():
        bad = int(np.argmax((parents < -1) | (parents >= n_bones) | (parents == np.arange(n_bones))))
        raise InputError(f"joint_parents[{bad}] = {int(parents[bad])} is not another bone or -1")
    budgets = [-1] * n_levels
    if joint_budgets is not None:
        if isinstance(joint_budgets, (str, bytes)) or not hasattr(joint_budgets, "__len__") \
                or len(joint_budgets) != n_levels:
            raise InputError(f"joint_budgets must have one entry per level ({n_levels}), got {joint_budgets!r}")
        for i, value in enumerate(joint_budgets):
            budgets[i] = _budget(value, n_bones)
    removable = np.ones(n_bones, dtype=bool)
    if removable_joints is not None:
        removable = _flags("removable_joints", removable_joints, (n_bones,))
    probes = None if joint_probe_poses is None else _poses("joint_probe_poses", joint_probe_poses, n_bones)
    frames = None if joint_probe_frames is None else _poses("joint_probe_frames", joint_probe_frames, n_bones)
    solver = dict(joint_solver or {})
    unknown = sorted(set(solver) - set(JOINT_SOLVER_KEYS))
    if unknown:
        raise InputError(f"joint_solver: unknown setting(s) {unknown}; known: {', '.join(JOINT_SOLVER_KEYS)}")
    removed = np.zeros((n_levels, n_bones), dtype=bool)
    if remove_joints is not None:
        removed = _flags("remove_joints", remove_joints, (n_levels, n_bones))
    notes = []
    # Reorder to decreasing face count; a joint removed at a level stays removed at every coarser one.
    budgets = [budgets[i] for i in order]
    removed = np.logical_or.accumulate(removed[list(order)], axis=0)
    for level in range(n_levels):
        wanted = descendants(parents, removed[level]) & removable
        # A protected joint keeps its ancestors (the skeleton stays connected above it).
        kept_above = ancestors(parents, ~wanted)
        if (wanted & kept_above).any():
            notes.append(f"{int((wanted & kept_above).sum())} joint(s) to remove kept at level {level} "
                         "(a protected joint is below them)")
        removed[level] = wanted & ~kept_above
    # A budget may remove links as well as leaves: a protected joint keeps the chain above it.
    removable &= ~ancestors(parents, ~removable)
    return JointPlan(parents=parents, removable=removable.astype(np.uint8), max_joints=budgets,
                     removed=removed.astype(np.uint8), removal=joint_removal, notes=notes, target=joint_target,
                     probe_poses=probes, probe_frames=frames, solver=solver)


def _poses(name: str, value, n_bones: int) -> np.ndarray:
    """(P, B, 4, 4) or (P, B, 3, 4) affine bone matrices -> contiguous (P, B, 3, 4) float64."""
    p = as_array(name, value, np.float64, (None, n_bones, None, 4))
    if p.shape[0] < 1 or p.shape[2] not in (3, 4):
        raise InputError(f"{name} must have shape (P, {n_bones}, 4, 4) or (P, {n_bones}, 3, 4), got {p.shape}")
    if p.shape[2] == 4:
        if not np.allclose(p[:, :, 3, :], [0.0, 0.0, 0.0, 1.0], atol=1e-6):
            raise InputError(f"{name} must be affine: the last row of every 4x4 bone matrix must be [0, 0, 0, 1]")
        p = np.ascontiguousarray(p[:, :, :3, :])
    return p


def _flags(name: str, value, shape: tuple[int, ...]) -> np.ndarray:
    try:
        array = np.asarray(value)
    except Exception:
        array = value
    if isinstance(array, np.ndarray) and array.dtype == bool:
        array = array.astype(np.int64)
    return as_array(name, array, np.int64, shape).astype(bool)


def _budget(value, n_bones: int) -> int:
    if value is None:
        return -1
    if isinstance(value, (bool, np.bool_)):
        raise InputError(f"a joint budget must be a count, a fraction or None, got {value!r}")
    if isinstance(value, (int, np.integer)):
        if value < 1:
            raise InputError(f"a joint budget must keep at least 1 joint, got {value}")
        return int(value)
    try:
        fraction = float(value)
    except (TypeError, ValueError):
        raise InputError(f"a joint budget must be a count, a fraction or None, got {value!r}") from None
    if not (0.0 < fraction <= 1.0):
        raise InputError(f"a joint budget fraction must be in (0, 1], got {value!r}")
    return max(1, int(round(fraction * n_bones)))


def skinning_cost(joints: np.ndarray, weights: np.ndarray, kept_joints: np.ndarray | None, n_bones: int) -> dict:
    """What a level costs a skinning pass: vertices x influences (non-zero weights summed over the
    vertices) and the bone matrices uploaded (the skin's joints: kept ones, or all ``n_bones``)."""
    w = np.asarray(weights)
    j = np.asarray(joints)
    used = np.unique(j[w > 0])
    return {"vertices": int(len(w)), "influences": int((w > 0).sum()),
            "matrices": int(n_bones if kept_joints is None else len(kept_joints)), "joints_weighted": int(len(used))}

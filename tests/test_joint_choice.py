"""skinlod.joint_choice: per level, the best of the re-solved, the reparented and the every-joint-then-
reparented weights on the probe poses (never fitted), and the measure that decides."""
from __future__ import annotations

import numpy as np
import pytest

from skinlod import simplify
from skinlod.characters import creature
from skinlod.joint_choice import (CANDIDATES, PROBE_MARGIN, REFERENCE, best_per_level, pick, probe_errors,
                                  relative_score, unfitted)


@pytest.fixture(scope="module")
def rig():
    c = creature(0.6)
    phases = (np.arange(16) + 0.5) / 16
    return c, c.pose_matrices(c.swing_rotations(phases)), c.random_poses(16, 45.0, seed=5)


def as_level(vertices, faces, joints, weights) -> dict:
    return {"vertices": vertices, "faces": faces, "joints": joints, "weights": weights}


def test_probe_error_is_zero_for_the_original_and_grows_with_wrong_weights(rig):
    c, _, probes = rig
    original = (c.vertices, c.faces, c.joints, c.weights)
    rigid = np.zeros_like(c.joints), np.zeros_like(c.weights)
    rigid[1][:, 0] = 1.0  # every vertex on the root: the legs no longer move
    same, stiff = probe_errors(original, [as_level(*original), as_level(c.vertices, c.faces, *rigid)], probes)
    assert same < 1e-6
    assert stiff > 1.0  # % of the diagonal


def test_probe_error_does_not_depend_on_the_units(rig):
    c, _, probes = rig
    scaled = probes.copy()
    scaled[:, :, :3, 3] *= 1e3  # the same motion with positions in millimetres
    half = simplify(c.vertices, c.faces, c.joints, c.weights, probes[:4], ratio=0.3, refit=False).levels[0]
    level = as_level(half.vertices, half.faces, half.joints, half.weights)
    original = (c.vertices, c.faces, c.joints, c.weights)
    metres = probe_errors(original, [level], probes)[0]
    millimetres = probe_errors((c.vertices * 1e3, *original[1:]), [dict(level, vertices=half.vertices * 1e3)], scaled)[0]
    assert metres > 0 and millimetres == pytest.approx(metres, rel=1e-6)


def test_simplify_keeps_per_level_the_candidate_best_on_the_probe_poses(rig):
    c, examples, probes = rig
    options = dict(levels=[0.3, 0.15], joint_parents=c.parents, joint_budgets=[12, 8], joint_probe_poses=probes)
    runs = {m: simplify(c.vertices, c.faces, c.joints, c.weights, examples, joint_removal=m, **options)
            for m in ("solve", "reparent")}
    original = (c.vertices, c.faces, c.joints, c.weights)
    lines = [line for line in runs["solve"].report if "probe-pose error" in line]
    assert len(lines) == 2 and all(any(name + " weights kept" in line for name in CANDIDATES) for line in lines)
    for i in range(2):
        solve, reparent = (runs[m].levels[i] for m in ("solve", "reparent"))
        assert len(solve.kept_joints) == [12, 8][i]
        errors = probe_errors(original, [as_level(lv.vertices, lv.faces, lv.joints, lv.weights)
                                         for lv in (solve, reparent)], probes)
        assert errors[0] <= errors[1] + 1e-12, (i, errors)
        assert not np.isin(solve.joints[solve.weights > 0], np.setdiff1d(np.arange(len(c.parents)), solve.kept_joints)).any()


def test_no_other_run_when_no_level_removes_a_joint(rig):
    c, examples, probes = rig
    from skinlod.bone_lod import joint_plan

    plan = joint_plan(2, len(c.parents), [0, 1], c.parents, joint_budgets=[len(c.parents), 8], joint_probe_poses=probes)
    levels = [{"kept_joints": np.arange(len(c.parents))}, {"kept_joints": np.arange(8)}]
    reports = [{"changed_vertices": 0}, {"changed_vertices": 0}]

    def no_run(_plan):
        raise AssertionError("a candidate run where no removal gives a vertex new weights")

    original = (c.vertices, c.faces, c.joints, c.weights)
    assert best_per_level(levels[:1], reports[:1], no_run, plan, original) == (levels[:1], reports[:1], [])
    # A joint removed that no vertex of this mesh is weighted to: nothing to choose either.
    assert best_per_level(levels, reports, no_run, plan, original) == (levels, reports, [])


def test_a_re_solve_that_predicts_the_probes_worse_gives_way(rig):
    """The re-solve's levels made to lose (every vertex on the root): another candidate is kept."""
    c, examples, probes = rig
    from skinlod import _core
    from skinlod.bone_lod import joint_plan

    plan = joint_plan(2, len(c.parents), [0, 1], c.parents, joint_budgets=[12, 8], joint_probe_poses=probes)
    core = dict(max_influences=4, refit=True)

    def run_core(other):
        extra = {} if other is None else other.core_arguments()
        return _core.simplify(c.vertices, c.faces, c.joints.astype(np.int64), c.weights,
                              np.ascontiguousarray(examples[:, :, :3, :]), [2083, 1041], **core, **extra)

    solved, solved_stats = run_core(plan)
    stiff = []
    for level in solved:
        joints, weights = np.zeros_like(level["joints"]), np.zeros_like(level["weights"])
        weights[:, 0] = 1.0
        stiff.append(dict(level, joints=joints, weights=weights))
    calls = []
    chosen, reports, notes = best_per_level(stiff, solved_stats["joint_levels"],
                                            lambda other: calls.append(other) or run_core(other), plan,
                                            (c.vertices, c.faces, c.joints, c.weights))
    assert len(calls) == 2 and calls[0].removal == "reparent" and calls[1] is None
    reparent_reports = run_core(calls[0])[1]["joint_levels"]
    for i in range(2):
        assert chosen[i] is not stiff[i], notes
        kept = [name for name in CANDIDATES[1:] if notes[i].startswith(f"level {i}: {name} weights kept")]
        assert kept, notes
        # The level written carries its own run's reports: the reparent run's joint report, and no refit
        # report for the level made with every joint (its refit was of that level, not of this one).
        if kept[0] == "reparented":
            assert reports[i]["kept"] == reparent_reports[i]["kept"]
            assert list(chosen[i]["kept_joints"]) == list(reparent_reports[i]["kept"])
        else:
            assert not chosen[i]["refit"]["applied"]
            assert list(chosen[i]["kept_joints"]) == list(solved[i]["kept_joints"])


def test_the_score_weighs_each_probe_set_alike():
    """relative_score: errors over the reparented level's per set, averaged. Random rotations move the
    surface more than clip frames: a candidate 2 % better on them and 4 % worse on the clips does not
    win (Male_Adult_08 at 10 %: what random rotations alone chose)."""
    errors = np.array([[0.2095, 0.2050, 0.2005],   # random rotations: re-solved, reparented, every joint
                       [0.1075, 0.1043, 0.1087]])  # clip frames
    score = relative_score(errors)
    assert score[REFERENCE] == 1.0 and CANDIDATES[REFERENCE] == "reparented"
    assert int(np.argmin(score)) == REFERENCE and pick(errors) == REFERENCE
    assert int(np.argmin(errors[0])) == 2  # the random set alone
    np.testing.assert_allclose(relative_score(errors * 1e3), score)  # no unit enters
    # A reference with no error at all: another candidate with some error cannot beat it.
    assert list(relative_score(np.array([[0.1, 0.0, 0.0]]))) == [np.inf, 1.0, 1.0]


@pytest.mark.parametrize("better, kept", [(0.003, "reparented"), (0.02, "re-solved")])
def test_a_near_tie_keeps_the_engines_rule(better, kept):
    """pick: another candidate replaces the reparented level only when it scores PROBE_MARGIN better;
    a re-solve 0.3 % better on the probes (their sampling noise) gives the engines' rule."""
    assert 0.003 < PROBE_MARGIN < 0.02
    errors = np.array([[0.2 * (1 - better), 0.2, 0.21], [0.1 * (1 - better), 0.1, 0.11]])
    assert CANDIDATES[pick(errors)] == kept


def test_probe_frames_take_part_in_the_choice(rig):
    """With probe frames, every level's line gives both sets' errors, and a candidate wins on the
    score of both (here the clip-like swing frames)."""
    c, examples, probes = rig
    frames = c.pose_matrices(c.swing_rotations((np.arange(8) + 0.6) / 8))  # between the examples' phases
    options = dict(levels=[0.3, 0.15], joint_parents=c.parents, joint_budgets=[12, 8], joint_probe_poses=probes)
    with_frames = simplify(c.vertices, c.faces, c.joints, c.weights, examples, joint_probe_frames=frames, **options)
    lines = [line for line in with_frames.report if "probe-pose error" in line]
    assert len(lines) == 2 and all("over random poses and clip frames" in line for line in lines)
    runs = {m: simplify(c.vertices, c.faces, c.joints, c.weights, examples, joint_removal=m, **options)
            for m in ("solve", "reparent")}
    original = (c.vertices, c.faces, c.joints, c.weights)
    for i in range(2):
        kept, reparent = with_frames.levels[i], runs["reparent"].levels[i]
        both = [probe_errors(original, [as_level(lv.vertices, lv.faces, lv.joints, lv.weights)
                                        for lv in (kept, reparent)], poses) for poses in (probes, frames)]
        assert relative_score(np.array(both))[0] <= 1.0 + 1e-12, (i, both)


def test_probe_frames_that_are_example_poses_are_left_out(rig):
    """unfitted: a probe frame equal to an example pose is no probe (another pose spec than anim:16 can
    take the same times); none left: None, and the choice then uses the probe poses alone."""
    c, examples, probes = rig
    examples = np.ascontiguousarray(examples[:, :, :3, :])
    other = np.ascontiguousarray(c.pose_matrices(c.swing_rotations((np.arange(3) + 0.6) / 8))[:, :, :3, :])
    kept = unfitted(np.concatenate([examples[:2], other]), examples)
    np.testing.assert_array_equal(kept, other)
    assert unfitted(examples[:4], examples) is None and unfitted(None, examples) is None
    options = dict(levels=[0.3, 0.15], joint_parents=c.parents, joint_budgets=[12, 8], joint_probe_poses=probes)
    fitted = simplify(c.vertices, c.faces, c.joints, c.weights, examples, joint_probe_frames=examples[:4], **options)
    lines = [line for line in fitted.report if "probe-pose error" in line]
    assert lines and not any("clip frames" in line for line in lines)

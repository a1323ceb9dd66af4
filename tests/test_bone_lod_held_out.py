"""Bone LOD pays on poses it was not fitted to: a reduced level's held-out error against the same level
keeping every joint and against reparenting (--joint-removal reparent), on clip frames between the
example frames and on random poses (bench/bone_lod.py measures the three data files in full)."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import data_file
from skinlod import simplify
from skinlod.characters import creature
from skinlod.evaluate import pose_errors

MALE = "rocketbox/Male_Adult_08.glb"


def surface(geometry) -> tuple:
    return geometry.vertices, geometry.faces, geometry.joints, geometry.weights


def increases(errors: dict[str, float]) -> dict[str, float]:
    return {m: errors[m] - errors["kept"] for m in ("solve", "reparent")}


def test_re_solved_levels_of_a_procedural_creature_beat_reparenting_on_held_out_poses():
    c = creature(0.6)
    phases = (np.arange(16) + 0.5) / 16
    examples = c.pose_matrices(c.swing_rotations(phases))
    held_out = {"clip": c.pose_matrices(c.swing_rotations(phases[::2] + 0.25 / 16)),  # between the examples
                "random": c.random_poses(8, 30.0, seed=7)}
    levels = [0.3, 0.15]
    # The removal itself, with the refit that follows it by default off (see the next test's note).
    runs = {"kept": simplify(c.vertices, c.faces, c.joints, c.weights, examples, levels=levels, refit=False)}
    for method in ("solve", "reparent"):
        runs[method] = simplify(c.vertices, c.faces, c.joints, c.weights, examples, levels=levels, refit=False,
                                joint_parents=c.parents, joint_budgets=[12, 8], joint_removal=method,
                                joint_probe_poses=c.random_poses(16, 45.0, seed=5))
    for i, _ in enumerate(levels):
        assert len(runs["solve"].levels[i].kept_joints) == [12, 8][i]
        for kind, poses in held_out.items():
            errors = {m: pose_errors(c, r.levels[i], poses, samples_per_pose=1000, seed=1).mean_rms
                      for m, r in runs.items()}
            up = increases(errors)
            assert up["reparent"] > 0.05  # the joints removed carry motion (% of the diagonal)
            assert up["solve"] <= 0.9 * up["reparent"], (i, kind, errors)


def test_re_solved_male_adult_08_is_never_worse_than_reparenting_on_held_out_poses():
    """The command's defaults with --max-joints 40,20 at 25 % and 10 %. The increases are small against
    the levels' own error (0.06 / 0.17 % of the diagonal), so the tolerance is about twice the noise
    floor: moving every vertex by 1e-7 of the diagonal moves the kept levels by up to 0.0004 / 0.0018
    (bench/results/bone_lod.md). The refit (on by default) then refits every level's positions and
    weights whichever joints it has, and moves the levels by more than the removals differ (kept 0.0411,
    re-solved 0.0418, reparented 0.0356 at 25 % on clip frames, one run): the removal itself is
    compared here, with the refit off."""
    from skinlod.io import posing, read_gltf
    from skinlod.pipeline import simplify_asset
    from skinlod.poses import held_out_split, random_poses

    asset = read_gltf(data_file(MALE))
    mesh = asset.meshes[0]
    skin = mesh.skin_index
    held_out = {"clip": held_out_split(asset, skin, 16, 6)[1].matrices,
                "random": random_poses(asset, skin, 6, 30.0, seed=7).matrices}
    ratios = [1.0, 0.25, 0.1]
    runs = {"kept": simplify_asset(asset, ratios, refit=False)}
    for method in ("solve", "reparent"):
        runs[method] = simplify_asset(asset, ratios, joint_budgets=[None, 40, 20], joint_removal=method, refit=False)
    rest = posing.bone_matrices(asset, skin)
    original = (mesh.vertices, mesh.faces, mesh.joints, mesh.weights)
    summed = {"solve": 0.0, "reparent": 0.0}
    for i, tolerance in ((1, 0.001), (2, 0.003)):
        assert [len(r.meshes[0].kept_joints[i]) for r in (runs["solve"], runs["reparent"])] == [[40, 20][i - 1]] * 2
        for kind, poses in held_out.items():
            errors = {m: pose_errors(original, surface(r.meshes[0].geometries[i]), poses, samples_per_pose=2000,
                                     seed=1, rest_pose=rest).mean_rms for m, r in runs.items()}
            up = increases(errors)
            assert up["solve"] <= up["reparent"] + tolerance, (i, kind, errors)
            assert errors["solve"] <= 1.05 * errors["kept"], (i, kind, errors)
            for m in summed:
                summed[m] += up[m]
    assert summed["solve"] <= summed["reparent"] + 0.001, summed


def test_with_every_default_male_adult_08_re_solved_is_never_worse_than_reparenting():
    """As above with the refit on (the default): of the re-solved, reparented and every-joint-then-
    reparented levels, the probe poses pick one per level (skinlod.joint_choice), so that the default
    removal does not lose to the engines' rule on poses nothing was fitted to."""
    from skinlod.io import posing, read_gltf
    from skinlod.pipeline import simplify_asset
    from skinlod.poses import held_out_split, random_poses

    asset = read_gltf(data_file(MALE))
    mesh = asset.meshes[0]
    skin = mesh.skin_index
    poses = np.concatenate([held_out_split(asset, skin, 16, 6)[1].matrices,
                            random_poses(asset, skin, 6, 30.0, seed=7).matrices])
    ratios = [1.0, 0.25, 0.1]
    runs = {"kept": simplify_asset(asset, ratios)}
    for method in ("solve", "reparent"):
        runs[method] = simplify_asset(asset, ratios, joint_budgets=[None, 40, 20], joint_removal=method)
    assert sum("probe-pose error" in line for line in runs["solve"].report) == 2
    rest = posing.bone_matrices(asset, skin)
    original = (mesh.vertices, mesh.faces, mesh.joints, mesh.weights)
    summed = {"solve": 0.0, "reparent": 0.0}
    for i, tolerance in ((1, 0.0005), (2, 0.001)):
        errors = {m: pose_errors(original, surface(r.meshes[0].geometries[i]), poses, samples_per_pose=2000,
                                 seed=1, rest_pose=rest).mean_rms for m, r in runs.items()}
        up = increases(errors)
        assert up["solve"] <= up["reparent"] + tolerance, (i, errors)
        for m in summed:
            summed[m] += up[m]
    assert summed["solve"] <= summed["reparent"], summed

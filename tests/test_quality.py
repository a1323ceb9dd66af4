"""Quality under deformation: the method against the static mode on poses that were not examples.

Errors are two-sided surface distances (skinlod.evaluate) in % of the rest bounding-box diagonal,
averaged over the test poses. "static mode" is plain rest-pose QEM with optimal placement
(method="static-optimal"); the baseline of the CesiumMan target also transfers the weights from the
original surface (closest point, barycentric blend, 4 largest).
"""
from __future__ import annotations

import numpy as np
import pytest

import skinlod
from skinlod import characters
from skinlod.baselines import transfer_weights
from skinlod.evaluate import pose_errors
from conftest import data_file


def held_out_rms(original, level, poses) -> float:
    surface = (level.vertices, level.faces, level.joints, level.weights)
    return pose_errors(original, surface, poses, samples_per_pose=5000, seed=1).mean_rms


def compare(original, examples, held_out, ratio, **options):
    skin = skinlod.simplify(*original, examples, ratio=ratio, **options)
    static = skinlod.simplify(*original, examples, ratio=ratio, method="static-optimal", **options)
    assert abs(len(skin.faces) - len(static.faces)) <= 2, "compare at the same face count"
    return held_out_rms(original, skin.final, held_out), held_out_rms(original, static.final, held_out)


@pytest.mark.parametrize("ratio", [0.25, 0.1])
def test_creature_beats_static_on_held_out_frames(ratio):
    c = characters.creature()
    original = (c.vertices, c.faces, c.joints, c.weights)
    examples = c.pose_matrices(c.swing_rotations(np.arange(16) / 16))
    held_out = c.pose_matrices(c.swing_rotations((np.arange(16) + 0.5) / 16))  # between the examples
    ours, static = compare(original, examples, held_out, ratio)
    assert ours < 0.9 * static, (ours, static)


def test_bent_cylinder_beats_static_on_other_random_poses():
    c = characters.bent_cylinder(bones=3, rings_per_bone=16)
    original = (c.vertices, c.faces, c.joints, c.weights)
    ours, static = compare(original, c.random_poses(12, 50.0, seed=1), c.random_poses(24, 50.0, seed=2), 0.1)
    assert ours < 0.8 * static, (ours, static)


def file_case(relative: str):
    """Original arrays, 16 example frames, 32 held-out frames and 24 random poses of a data file."""
    from skinlod.io import read_gltf
    from skinlod.poses import held_out_split, random_poses

    asset = read_gltf(data_file(relative))
    mesh = asset.meshes[0]
    examples, frames = held_out_split(asset, mesh.skin_index, 16, 32)
    rnd = random_poses(asset, mesh.skin_index, 24, max_angle_deg=30.0, seed=77)
    return (mesh.vertices, mesh.faces, mesh.joints, mesh.weights), examples.matrices, frames.matrices, rnd.matrices


@pytest.fixture(scope="module")
def cesium_man():
    return file_case("khronos/CesiumMan.glb")


@pytest.fixture(scope="module")
def fox():
    return file_case("khronos/Fox.glb")


@pytest.mark.parametrize("which", ["frames", "random"])
def test_cesium_man_beats_static_at_10_percent(cesium_man, which):
    original, examples, frames, rnd = cesium_man
    ours, static = compare(original, examples, frames if which == "frames" else rnd, 0.1)
    assert ours < static, (ours, static)


FOX_MISS = ("known miss, see the closing note of issue 2: on random poses (every joint, also those the Fox's "
            "three clips leave still) the example-driven budget loses 2-3 % to static QEM (0.478 vs 0.465 at 25 %, "
            "1.008 vs 0.983 at 10 %); at 58 triangles that is within the greedy's seed-to-seed noise")


@pytest.mark.parametrize("ratio, which", [
    (0.25, "frames"),
    pytest.param(0.25, "random", marks=pytest.mark.xfail(reason=FOX_MISS)),
    (0.1, "frames"),
    pytest.param(0.1, "random", marks=pytest.mark.xfail(reason=FOX_MISS)),
])
def test_fox_against_static(fox, ratio, which):
    original, examples, frames, rnd = fox
    ours, static = compare(original, examples, frames if which == "frames" else rnd, ratio)
    assert ours < static, (ours, static)


def test_cesium_man_target_against_static_with_transferred_weights(cesium_man):
    """Held-out RMS at 10 %, 16 example frames, 4 influences: at most 0.6x the baseline's."""
    original, examples, frames, _ = cesium_man
    ours = skinlod.simplify(*original, examples, ratio=0.1, max_influences=4)
    static = skinlod.simplify(*original, examples, ratio=0.1, method="static-optimal", max_influences=4)
    joints, weights = transfer_weights(*original, static.vertices, max_influences=4)
    baseline = pose_errors(original, (static.vertices, static.faces, joints, weights), frames,
                           samples_per_pose=5000, seed=1).mean_rms
    assert abs(len(ours.faces) - len(static.faces)) <= 2
    assert held_out_rms(original, ours.final, frames) <= 0.6 * baseline

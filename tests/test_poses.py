"""skinlod.poses: animation frames, random poses, held-out splits, the pose-spec parser."""
from __future__ import annotations

import numpy as np
import pytest
from conftest import data_file
from synthetic_gltf import skinned_strip

from skinlod.io import posing
from skinlod import poses
from skinlod.errors import InputError
from skinlod.io import read_gltf
from skinlod.io.posing import matrix_to_quaternion, quaternion_multiply


@pytest.fixture
def fox():
    return read_gltf(data_file("khronos/Fox.glb"))


@pytest.fixture
def unanimated():
    return read_gltf(data_file("orange_juice_games/male_base_mesh.glb"))


def times_of(pose_set):
    return [(label.split("@")[0], float(label.split("@")[1][:-1])) for label in pose_set.labels]


def test_uniform_frames_share_out_by_duration(fox):
    frames = poses.animation_frames(fox, 0, 20)
    assert frames.matrices.shape == (20, 24, 4, 4) and frames.matrices.dtype == np.float64
    per_clip = {}
    for clip, t in times_of(frames):
        per_clip.setdefault(clip, []).append(t)
    # Durations 3.42 / 0.71 / 1.16 s over 20 samples -> 13 / 3 / 4.
    assert {k: len(v) for k, v in per_clip.items()} == {"Survey": 13, "Walk": 3, "Run": 4}
    survey = fox.animation("Survey")
    gaps = np.diff(per_clip["Survey"])
    np.testing.assert_allclose(gaps, survey.duration / 13, atol=2e-3)  # labels round to 1 ms
    assert survey.start < min(per_clip["Survey"]) and max(per_clip["Survey"]) < survey.end
    # The matrices are the asset's own posing at those times.
    np.testing.assert_allclose(frames.matrices[0], posing.bone_matrices(fox, 0, "Survey", survey.start + survey.duration / 26),
                               atol=1e-12)


def test_distinct_frames_are_spread(fox):
    distinct = poses.animation_frames(fox, 0, 8, strategy="distinct")
    uniform = poses.animation_frames(fox, 0, 8)
    assert len(distinct) == 8 and len(set(distinct.labels)) == 8

    def min_gap(pose_set):
        f = poses.pose_features(fox, 0, pose_set.matrices)
        d = np.linalg.norm(f[:, None] - f[None], axis=2)
        return d[~np.eye(len(f), dtype=bool)].min()

    # Farthest-point selection keeps its poses further apart than even spacing in time does.
    assert min_gap(distinct) > min_gap(uniform)


def test_random_poses_are_seeded_and_bounded(fox):
    a = poses.random_poses(fox, 0, 5, max_angle_deg=30, seed=7)
    b = poses.random_poses(fox, 0, 5, max_angle_deg=30, seed=7)
    c = poses.random_poses(fox, 0, 5, max_angle_deg=30, seed=8)
    np.testing.assert_array_equal(a.matrices, b.matrices)
    assert not np.allclose(a.matrices, c.matrices)
    assert a.labels == [f"random#{i}" for i in range(5)]
    # Zero angle is the rest pose.
    np.testing.assert_allclose(poses.random_poses(fox, 0, 2, max_angle_deg=0).matrices[0],
                               poses.rest_pose(fox, 0).matrices[0], atol=1e-9)
    # Each joint's extra rotation (its local rotation relative to rest) is at most max_angle.
    skeleton = fox.skeletons[0]
    graph = fox.node_graph
    parents = graph.parent[skeleton.joint_nodes]
    bone_of_node = {int(n): b for b, n in enumerate(skeleton.joint_nodes)}
    world = a.matrices @ np.linalg.inv(skeleton.inverse_bind)[None]  # joint globals
    for b, parent in enumerate(parents):
        if int(parent) not in bone_of_node:
            continue
        local = np.linalg.inv(world[:, bone_of_node[int(parent)]]) @ world[:, b]
        rotation = matrix_to_quaternion(local[:, :3, :3] / np.linalg.norm(local[:, :3, :3], axis=1, keepdims=True))
        rest = graph.rotation[skeleton.joint_nodes[b]]
        inverse_rest = rest * np.array([-1, -1, -1, 1])
        extra = quaternion_multiply(np.broadcast_to(inverse_rest, rotation.shape), rotation)
        angle = np.degrees(2 * np.arccos(np.clip(np.abs(extra[:, 3]), 0, 1)))
        assert np.all(angle <= 30 + 1e-6)


def test_held_out_frames_lie_strictly_between_examples(fox):
    examples, held_out = poses.held_out_split(fox, 0, 16, 8)
    assert len(examples) == 16 and len(held_out) == 8
    example_times = times_of(examples)
    for clip, t in times_of(held_out):
        same_clip = sorted(s for c, s in example_times if c == clip)
        assert t not in same_clip
        if len(same_clip) >= 2:
            assert same_clip[0] < t < same_clip[-1]
    # No held-out matrices equal an example's.
    distances = np.abs(held_out.matrices[:, None] - examples.matrices[None]).max(axis=(2, 3, 4))
    assert distances.min() > 1e-6


@pytest.mark.parametrize("name", ["khronos/Fox.glb", "threejs/RobotExpressive.glb"])
@pytest.mark.parametrize("n_examples, n_held_out", [(16, 10), (16, 16), (24, 10), (6, 40)])
def test_probe_frames_are_never_the_examples_nor_the_held_out(name, n_examples, n_held_out):
    """skinlod.poses.probe_frames: clip frames shared out by duration, none equal to a frame that
    anim:N takes as an example or to one held_out_split puts between them or at a clip's ends
    (RobotExpressive: clips with a single example; 16 held-out frames put three in a gap)."""
    asset = read_gltf(data_file(name))
    probes = poses.probe_frames(asset, 0, 8, n_examples=n_examples)
    examples, held_out = poses.held_out_split(asset, 0, n_examples, n_held_out)
    assert examples.labels == poses.animation_frames(asset, 0, n_examples).labels
    assert len(probes) == min(8, n_examples) and len(set(probes.labels)) == len(probes)
    for other in (examples, held_out):
        distances = np.abs(probes.matrices[:, None] - other.matrices[None]).max(axis=(2, 3, 4))
        assert distances.min() > 1e-6


def test_probe_frames_count_above_the_examples(fox):
    """More frames asked than there are examples: one after each example; shared by duration."""
    assert len(poses.probe_frames(fox, 0, 24, n_examples=16)) == 16
    assert len(poses.probe_frames(fox, 0, 100, n_examples=16)) == 16
    probes = poses.probe_frames(fox, 0, 8)
    durations = {c.name: c.duration for c in fox.animations}
    per_clip = {name: sum(label.startswith(name + "@") for label in probes.labels) for name in durations}
    longest = max(durations, key=durations.get)
    assert per_clip[longest] == max(per_clip.values())  # shares by duration


def test_probe_frames_without_animation_are_none(unanimated):
    assert poses.probe_frames(unanimated, 0, 8) is None


def test_held_out_with_distinct_examples(fox):
    examples, held_out = poses.held_out_split(fox, 0, 6, 12, strategy="distinct")
    assert len(examples) == 6 and len(held_out) == 12
    assert not set(examples.labels) & set(held_out.labels)


def test_held_out_falls_back_to_random_poses_without_animation(unanimated):
    examples, held_out = poses.held_out_split(unanimated, 0, 4, 3, seed=5)
    assert examples.labels == [f"random#{i}" for i in range(4)] and len(held_out) == 3
    np.testing.assert_array_equal(examples.matrices, poses.random_poses(unanimated, 0, 4, seed=5).matrices)
    np.testing.assert_array_equal(held_out.matrices, poses.random_poses(unanimated, 0, 3, seed=6).matrices)
    assert not np.allclose(held_out.matrices, examples.matrices[:3])


def test_animation_frames_without_animation_is_an_input_error(unanimated):
    with pytest.raises(InputError, match="no animation"):
        poses.animation_frames(unanimated, 0, 4)


def test_from_arrays_union_and_rest(tmp_path):
    asset = read_gltf(skinned_strip(tmp_path / "strip.glb"))
    rest = poses.rest_pose(asset, 0)
    assert rest.labels == ["rest"] and rest.matrices.shape == (1, 2, 4, 4)
    affine = np.tile(np.eye(4)[:3], (3, 2, 1, 1))
    from_affine = poses.from_arrays(affine)
    assert from_affine.matrices.shape == (3, 2, 4, 4) and np.all(from_affine.matrices[..., 3, :] == [0, 0, 0, 1])
    np.testing.assert_array_equal(from_affine.affine, affine)
    joined = poses.union(rest, from_affine, poses.animation_frames(asset, 0, 2))
    assert len(joined) == 6 and joined.labels[:2] == ["rest", "pose#0"]
    with pytest.raises(InputError, match="different skeletons"):
        poses.union(rest, poses.from_arrays(np.tile(np.eye(4), (1, 3, 1, 1))))
    with pytest.raises(InputError, match=r"\(P,B,4,4\) or \(P,B,3,4\)"):
        poses.from_arrays(np.eye(4))
    with pytest.raises(InputError, match="NaN"):
        poses.from_arrays(np.full((1, 2, 4, 4), np.nan))


def test_parse_pose_spec(fox, unanimated):
    combined = poses.parse_pose_spec("anim:16+random:8", fox, 0)
    assert len(combined) == 24 and combined.labels[16:] == [f"random#{i}" for i in range(8)]
    assert len(poses.parse_pose_spec("distinct:16", fox, 0)) == 16
    walk = poses.parse_pose_spec("anim:4:Walk", fox, 0)
    assert all(label.startswith("Walk@") for label in walk.labels)
    assert poses.parse_pose_spec("rest", fox, 0).labels == ["rest"]
    random = poses.parse_pose_spec("random:32:45", unanimated, 0)
    np.testing.assert_array_equal(random.matrices, poses.random_poses(unanimated, 0, 32, 45, seed=0).matrices)
    two = poses.parse_pose_spec("random:2+random:2", unanimated, 0)
    assert not np.allclose(two.matrices[:2], two.matrices[2:])  # the second term gets the next seed
    for bad in ("", "anim", "anim:x", "walk:3", "random:1:2:3:4", "anim:4:Dance"):
        with pytest.raises(InputError):
            poses.parse_pose_spec(bad, fox, 0)
    with pytest.raises(InputError, match="no animation"):
        poses.parse_pose_spec("anim:16", unanimated, 0)


def test_multiple_skins_pose_separately():
    robot = read_gltf(data_file("threejs/RobotExpressive.glb"))
    assert sorted(robot.skeletons) == [0, 1]
    for skin in (0, 1):
        frames = poses.animation_frames(robot, skin, 6)
        assert frames.matrices.shape == (6, robot.skeletons[skin].bone_count, 4, 4)

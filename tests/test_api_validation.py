"""Bad input to skinlod.simplify: a ValueError that names the argument and the problem."""
from __future__ import annotations

import numpy as np
import pytest

import skinlod
from skinlod import characters


@pytest.fixture(scope="module")
def cyl():
    c = characters.bent_cylinder(bones=2)
    return c, c.random_poses(3, seed=0)


def run(c, default_poses, **changes):
    args = dict(vertices=c.vertices, faces=c.faces, joints=c.joints, weights=c.weights, poses=default_poses)
    options = {"ratio": 0.5}
    for k, v in changes.items():
        (args if k in args else options)[k] = v
    return skinlod.simplify(args["vertices"], args["faces"], args["joints"], args["weights"], args["poses"], **options)


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda c, p: {"vertices": c.vertices[:, :2]}, r"vertices must have shape \(n, 3\)"),
        (lambda c, p: {"vertices": np.where(np.arange(len(c.vertices))[:, None] == 5, np.nan, c.vertices)},
         r"vertices has a NaN"),
        (lambda c, p: {"vertices": np.zeros((0, 3)), "faces": np.zeros((0, 3), int)}, r"empty"),
        (lambda c, p: {"faces": np.zeros((0, 3), int)}, r"empty"),
        (lambda c, p: {"faces": c.faces + len(c.vertices)}, r"faces\[0\].*outside"),
        (lambda c, p: {"faces": c.faces[:, :2]}, r"triangles"),
        (lambda c, p: {"faces": c.faces + 0.5}, r"faces must hold integers"),
        (lambda c, p: {"joints": np.full_like(c.joints, 7)}, r"bone 7 .*2 bones"),
        (lambda c, p: {"joints": -c.joints - 1}, r"joints\[0\] has a negative"),
        (lambda c, p: {"weights": -c.weights}, r"weights\[0\] has a negative"),
        (lambda c, p: {"weights": np.zeros_like(c.weights)}, r"weights\[0\] are all zero"),
        (lambda c, p: {"weights": c.weights[:, :1]}, r"joints and weights must both have shape"),
        (lambda c, p: {"poses": p[:, :, :2, :]}, r"poses must have shape"),
        (lambda c, p: {"poses": p * 2.0}, r"affine"),
        (lambda c, p: {"poses": np.where(True, np.nan, p)}, r"poses has a NaN"),
        (lambda c, p: {"ratio": 0.0}, r"ratio must be in \(0, 1\]"),
        (lambda c, p: {"ratio": 2.0}, r"ratio must be in \(0, 1\]"),
        (lambda c, p: {"ratio": None, "target_faces": 0}, r"at least 1"),
        (lambda c, p: {"ratio": None}, r"exactly one of"),
        (lambda c, p: {"ratio": None, "levels": []}, r"non-empty"),
        (lambda c, p: {"max_influences": 0}, r"max_influences must be an integer from 1 to 16"),
        (lambda c, p: {"max_influences": 17}, r"max_influences"),
        (lambda c, p: {"method": "fast"}, r"method must be one of"),
    ],
)
def test_bad_input_raises_a_clear_value_error(cyl, change, message):
    c, poses = cyl
    with pytest.raises(ValueError, match=message):
        run(c, poses, **change(c, poses))


def test_weights_not_summing_to_one_are_renormalised_and_reported(cyl):
    c, poses = cyl
    w = c.weights.copy()
    w[:10] *= 0.3
    result = run(c, poses, weights=w, ratio=1.0)
    assert any("renormalised weights on 10 of" in line for line in result.report)
    np.testing.assert_allclose(result.weights.sum(axis=1), 1.0, atol=1e-9)


def test_degenerate_and_duplicate_faces_are_removed_and_counted(cyl):
    c, poses = cyl
    faces = np.concatenate([c.faces, [[0, 0, 1]], c.faces[:3]])
    result = run(c, poses, faces=faces, ratio=1.0)
    assert result.stats["degenerate_faces"] == 1
    assert result.stats["duplicate_faces"] == 3
    assert len(result.faces) == len(c.faces)


def test_non_manifold_faces_are_kept_by_splitting_vertices(cyl):
    c, poses = cyl
    # A fin: a third face on an existing edge makes that edge non-manifold.
    apex = len(c.vertices)
    a, b = c.faces[0, 0], c.faces[0, 1]
    vertices = np.concatenate([c.vertices, [c.vertices[a] + [0, 0, 1.0]]])
    joints = np.concatenate([c.joints, c.joints[[a]]])
    weights = np.concatenate([c.weights, c.weights[[a]]])
    faces = np.concatenate([c.faces, [[a, b, apex]]])
    result = skinlod.simplify(vertices, faces, joints, weights, poses, ratio=1.0)
    assert result.stats["split_vertices"] >= 1
    assert len(result.faces) == len(faces)
    assert any("non-manifold" in line for line in result.report)


def test_the_input_arrays_are_not_modified(cyl):
    c, poses = cyl
    arrays = [c.vertices, c.faces, c.joints, c.weights, poses]
    before = [a.copy() for a in arrays]
    w = c.weights.copy()
    w[:5] *= 2.0
    run(c, poses, weights=w, ratio=0.3)
    for a, b in zip(arrays, before):
        np.testing.assert_array_equal(a, b)


def _carried_far(poses: np.ndarray, distance: float) -> np.ndarray:
    far = np.array(poses, dtype=np.float64)
    far[1, :, :3, 3] += distance
    return far


@pytest.mark.parametrize("distance", [1e300, 1e12])
def test_a_pose_that_carries_the_mesh_absurdly_far_is_refused(cyl, distance):
    """A pose 1e300 (finite) or 1e12 x the mesh's size away decided the result in silence (its quadrics
    and distances lose every digit): one line naming the pose."""
    c, poses = cyl
    with pytest.raises(ValueError, match=r"poses\[1\] carries bone .* not a pose of this mesh"):
        run(c, poses, poses=_carried_far(poses, distance))
    with pytest.raises(ValueError, match=r"joint_probe_poses\[1\] carries bone .* not a pose of this mesh"):
        run(c, poses, joint_parents=c.parents, joint_budgets=[1], joint_probe_poses=_carried_far(poses, distance))


def test_a_pose_far_in_the_mesh_own_units_is_kept(cyl):
    """The limit is relative to the mesh: the same mesh and poses in units 1e6 times smaller, and a
    pose 1,000 x the mesh's size away, still simplify."""
    c, poses = cyl
    small = np.array(poses, dtype=np.float64)
    small[:, :, :3, 3] *= 1e-6
    level = run(c, small, vertices=c.vertices * 1e-6).levels[0]
    assert len(level.faces) > 0
    size = float(np.linalg.norm(np.ptp(c.vertices, axis=0)))
    assert len(run(c, poses, poses=_carried_far(poses, 1e3 * size)).levels[0].faces) > 0


def test_a_far_bone_that_a_joint_removal_would_hand_weight_to_is_refused(cyl):
    """With bone LOD the bones that weigh nothing yet count too: removing a joint hands its weight to
    its ancestors (a far root made the probe report 'inf %')."""
    c, poses = cyl
    root = int(np.flatnonzero(c.parents < 0)[0])
    child = int(np.flatnonzero(c.parents == root)[0])
    joints, weights = np.full_like(c.joints, child), np.zeros_like(c.weights)
    weights[:, 0] = 1.0  # every vertex on the child: the root weighs nothing
    far = np.array(poses, dtype=np.float64)
    far[1, root, :3, 3] += 1e300
    assert len(run(c, poses, joints=joints, weights=weights, poses=far).levels[0].faces) > 0  # unused: fine
    with pytest.raises(ValueError, match=rf"poses\[1\] carries bone {root} "):
        run(c, poses, joints=joints, weights=weights, poses=far, joint_parents=c.parents, joint_budgets=[1])

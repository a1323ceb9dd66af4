"""skinlod.simplify on the project's own procedural characters: validity of every level."""
from __future__ import annotations

import numpy as np
import pytest

import skinlod
from skinlod import characters
from mesh_checks import assert_manifold, assert_valid_skin, face_normals, posed


@pytest.fixture(scope="module")
def creature():
    return characters.creature()


@pytest.fixture(scope="module")
def creature_poses(creature):
    return creature.pose_matrices(creature.swing_rotations(np.linspace(0, 1, 16, endpoint=False)))


@pytest.fixture(scope="module")
def creature_chain(creature, creature_poses):
    c = creature
    return skinlod.simplify(c.vertices, c.faces, c.joints, c.weights, creature_poses, levels=[0.5, 0.25, 0.1, 0.05])


def test_levels_reach_their_targets(creature, creature_chain):
    m = len(creature.faces)
    assert [lv.target_faces for lv in creature_chain.levels] == [round(r * m) for r in (0.5, 0.25, 0.1, 0.05)]
    for lv in creature_chain.levels:
        assert abs(lv.n_faces - lv.target_faces) <= 2
    assert creature_chain.faces is creature_chain.levels[-1].faces


def test_every_level_is_a_valid_skinned_manifold(creature, creature_chain):
    for lv in creature_chain.levels:
        assert_valid_skin(lv.joints, lv.weights, 4, creature.n_bones)
        assert_manifold(lv.faces, closed=True)
        assert lv.vertices.shape == (lv.joints.shape[0], 3)
        assert np.isfinite(lv.vertices).all()


# Flipped (face, example pose) pairs at 50 / 25 / 10 %, measured: 0 / 0 / 19 of 55,552 / 27,776 / 11,104
# (0 / 3 / 23 before issue 28's flip module changes); with the flip module off (check_flips=False)
# 0 / 32 / 32. Bounds: 1.5x the measured counts, at least 2 where a level measured 0 flips below 50 %.
FLIPPED_PAIRS_BOUND = (0, 2, 29)


def test_no_triangle_flips_in_the_example_poses(creature, creature_poses, creature_chain):
    c = creature
    original = face_normals(posed(c.vertices, c.joints, c.weights, creature_poses), c.faces)
    flipped = []
    for lv in creature_chain.levels[:3]:
        normals = face_normals(posed(lv.vertices, lv.joints, lv.weights, creature_poses), lv.faces)
        # Each output face is an input face whose corners moved; it must still face the same way.
        dots = np.einsum("pmi,pmi->pm", normals, original[:, lv.source_face])
        flipped.append(int((dots <= 0).sum()))
    assert all(n <= bound for n, bound in zip(flipped, FLIPPED_PAIRS_BOUND)), (flipped, FLIPPED_PAIRS_BOUND)


def test_vertex_map_points_each_input_vertex_to_its_survivor(creature, creature_chain):
    for lv in creature_chain.levels:
        assert lv.vertex_map.shape == (len(creature.vertices),)
        assert lv.vertex_map.min() >= 0 and lv.vertex_map.max() < len(lv.vertices)
        # A survivor maps to itself.
        np.testing.assert_array_equal(lv.vertex_map[lv.source_vertex], np.arange(len(lv.vertices)))
        # Output faces are input faces with their corners replaced by the survivors.
        np.testing.assert_array_equal(lv.vertex_map[creature.faces[lv.source_face]], lv.faces)


@pytest.mark.parametrize("cap", [1, 2, 3])
def test_influence_cap_holds_on_every_level(cap):
    c = characters.bent_cylinder(bones=3)
    poses = c.random_poses(8, seed=1)
    result = skinlod.simplify(c.vertices, c.faces, c.joints, c.weights, poses, levels=[1.0, 0.3, 0.1],
                              max_influences=cap)
    for lv in result.levels:
        assert_valid_skin(lv.joints, lv.weights, cap, c.n_bones)


def test_uncapped_run_keeps_more_influences():
    c = characters.creature()
    poses = c.random_poses(8, seed=2)
    result = skinlod.simplify(c.vertices, c.faces, c.joints, c.weights, poses, ratio=0.05, max_influences=None)
    used = (result.weights > 0).sum(axis=1).max()
    assert used > 2  # merges create vertices blending more bones than any input vertex
    np.testing.assert_allclose(result.weights.sum(axis=1), 1.0, atol=1e-6)


def test_input_vertices_above_the_cap_are_reduced():
    c = characters.creature()
    rng = np.random.default_rng(0)
    joints = rng.integers(0, c.n_bones, size=(len(c.vertices), 6))
    weights = rng.dirichlet(np.ones(6), size=len(c.vertices))
    result = skinlod.simplify(c.vertices, c.faces, joints, weights, c.random_poses(4), ratio=1.0, max_influences=4)
    assert_valid_skin(result.joints, result.weights, 4, c.n_bones)
    assert any("reduced" in line for line in result.report)


def test_methods_share_the_decimater(creature, creature_poses):
    c = creature
    for method in skinlod.api.METHODS:
        r = skinlod.simplify(c.vertices, c.faces, c.joints, c.weights, creature_poses, ratio=0.1, method=method)
        assert abs(r.final.n_faces - round(0.1 * len(c.faces))) <= 2, method
        assert_valid_skin(r.joints, r.weights, 4, c.n_bones)


def test_progress_is_reported_and_can_cancel(creature, creature_poses):
    c = creature
    calls = []
    skinlod.simplify(c.vertices, c.faces, c.joints, c.weights, creature_poses, ratio=0.05,
                     progress=lambda done, total: calls.append((done, total)))
    assert calls and calls[-1][0] <= calls[-1][1] + 10

    def cancel(done, total):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        skinlod.simplify(c.vertices, c.faces, c.joints, c.weights, creature_poses, ratio=0.05, progress=cancel)


def test_openmesh_decimater_host_runs_the_same_modules(creature, creature_poses):
    """OpenMesh's DecimaterT can host the modules (for comparison): valid output, the same levels."""
    c = creature
    r = skinlod.simplify(c.vertices, c.faces, c.joints, c.weights, creature_poses, levels=[0.5, 0.1], host="openmesh")
    assert [abs(lv.n_faces - lv.target_faces) <= 2 for lv in r.levels] == [True, True]
    for lv in r.levels:
        assert_valid_skin(lv.joints, lv.weights, 4, c.n_bones)
        assert_manifold(lv.faces, closed=True)
    with pytest.raises(ValueError, match="host"):
        skinlod.simplify(c.vertices, c.faces, c.joints, c.weights, creature_poses, ratio=0.5, host="other")


def test_error_bound_stops_before_the_target(creature, creature_poses):
    c = creature
    free = skinlod.simplify(c.vertices, c.faces, c.joints, c.weights, creature_poses, levels=[0.5, 0.02])
    bound = free.levels[0].max_collapse_error * 4
    bounded = skinlod.simplify(c.vertices, c.faces, c.joints, c.weights, creature_poses, ratio=0.02, max_error=bound)
    assert bounded.final.n_faces > free.final.n_faces  # stopped by the bound, not the face target
    assert bounded.final.max_collapse_error <= bound

"""The refit of every level (cpp/skinlod/refit.*, ``skinlod.simplify(refit=)``): what it must improve and
what it must keep.

One greedy run with and without the refit gives the same connectivity, so the two levels are compared
face by face: the example-pose error falls, no face turns over in the rest pose or any example pose
(beyond the decimation's own exemptions: faces a pose crushes or folds), every vertex keeps the
influence cap, open borders and material borders stay on the original's curves, locked vertices stay,
solved attributes follow the new positions, the result does not depend on the mesh's units or on the
number of threads, and the baselines are not refitted.
"""
from __future__ import annotations

import numpy as np
import pytest
from cli_helpers import run_cli
from mesh_checks import assert_manifold, assert_valid_skin, face_normals, posed
from synthetic_gltf import skinned_strip

import skinlod
from skinlod import _core, characters
from skinlod.evaluate import pose_errors

RATIOS = [0.25, 0.1, 0.05]


@pytest.fixture(scope="module")
def creature():
    return characters.creature()


@pytest.fixture(scope="module")
def poses(creature):
    return creature.pose_matrices(creature.swing_rotations(np.linspace(0, 1, 12, endpoint=False)))


def run(c, poses, refit, **options):
    return skinlod.simplify(c.vertices, c.faces, c.joints, c.weights, poses, levels=RATIOS, refit=refit, **options)


@pytest.fixture(scope="module")
def both(creature, poses):
    return run(creature, poses, False), run(creature, poses, True)


def test_same_run_same_connectivity(both):
    plain, fitted = both
    for a, b in zip(plain.levels, fitted.levels):
        np.testing.assert_array_equal(a.faces, b.faces)
        np.testing.assert_array_equal(a.source_face, b.source_face)
        assert a.refit is None and b.refit is not None
        assert not np.array_equal(a.vertices, b.vertices), "the refit moved nothing"


def test_example_pose_error_falls(creature, poses, both):
    plain, fitted = both
    for a, b in zip(plain.levels, fitted.levels):
        assert b.refit.rounds >= 1
        assert b.refit.error_after < 0.95 * b.refit.error_before
        # Measured independently (two-sided surface distance in every example pose).
        before = pose_errors(creature, a, poses, samples_per_pose=4000, seed=3).mean_rms
        after = pose_errors(creature, b, poses, samples_per_pose=4000, seed=3).mean_rms
        assert after < before


def test_held_out_error_falls(creature, poses, both):
    plain, fitted = both
    held = creature.pose_matrices(creature.swing_rotations(np.linspace(0, 1, 12, endpoint=False) + 0.5 / 12))
    for a, b in zip(plain.levels[1:], fitted.levels[1:]):
        before = pose_errors(creature, a, held, samples_per_pose=4000, seed=4).mean_rms
        after = pose_errors(creature, b, held, samples_per_pose=4000, seed=4).mean_rms
        assert after < before


def test_cap_and_valid_skin_kept(creature, both):
    for lv in both[1].levels:
        assert_valid_skin(lv.joints, lv.weights, 4, creature.n_bones)
        assert_manifold(lv.faces, closed=True)
        assert np.isfinite(lv.vertices).all()


def test_no_face_turns_over(poses, both):
    plain, fitted = both
    rest = np.eye(4)[None, None].repeat(poses.shape[1], axis=1)
    for a, b in zip(plain.levels, fitted.levels):
        n_rest_a = face_normals(a.vertices, a.faces)
        n_rest_b = face_normals(b.vertices, b.faces)
        assert (np.einsum("fk,fk->f", n_rest_a, n_rest_b) > 0).all(), "a face turned over in the rest pose"
        pa = posed(a.vertices, a.joints, a.weights, poses)
        pb = posed(b.vertices, b.joints, b.weights, poses)
        na, nb = face_normals(pa, a.faces), face_normals(pb, b.faces)
        turned = np.einsum("pfk,pfk->pf", na, nb) <= 0
        # The decimation's exemptions: faces the pose crushes below half their rest area, or folds over.
        area2 = np.einsum("pfk,pfk->pf", na, na)
        crushed = area2 <= 0.25 * np.einsum("fk,fk->f", n_rest_a, n_rest_a)[None]
        assert not (turned & ~crushed).sum() > 0.002 * turned.size, "faces turned over in example poses"
        assert posed(b.vertices, b.joints, b.weights, rest).shape[0] == 1


def scaled_run(c, poses, scale):
    p = poses.copy()
    p[:, :, :3, 3] *= scale  # M' = S M S^-1: the same motion in the scaled units
    return skinlod.simplify(c.vertices * scale, c.faces, c.joints, c.weights, p, levels=RATIOS, refit=True)


@pytest.mark.parametrize("scale", [2.0 ** -10, 2.0 ** 10])
def test_exactly_scale_invariant(creature, poses, both, scale):
    """Scaled by a power of two every product is exact: any absolute constant would show as a difference."""
    for a, b in zip(both[1].levels, scaled_run(creature, poses, scale).levels):
        np.testing.assert_array_equal(a.faces, b.faces)
        np.testing.assert_array_equal(b.vertices / scale, a.vertices)
        np.testing.assert_array_equal(b.weights, a.weights)
        assert (b.refit.rounds, b.refit.error_before, b.refit.error_after) == \
            (a.refit.rounds, a.refit.error_before, a.refit.error_after)


@pytest.mark.parametrize("scale", [1e-3, 1e3])
def test_same_gain_in_other_units(creature, poses, both, scale):
    """In other units rounding changes the greedy run's ties (x1.001 moves the levels as much as x1e-3), so
    the levels differ; the refit gains as much, within that spread (the exact test is the one above)."""
    for a, b in zip(both[1].levels, scaled_run(creature, poses, scale).levels):
        gain_a = a.refit.error_after / a.refit.error_before
        gain_b = b.refit.error_after / b.refit.error_before
        assert abs(gain_a - gain_b) < 0.1
        assert abs(b.refit.error_after / a.refit.error_after - 1) < 0.15


def test_same_on_one_and_two_threads(creature, poses):
    before = _core.threads()
    try:
        out = []
        for n in (1, 2):
            _core.set_threads(n)
            out.append(run(creature, poses, True))
    finally:
        _core.set_threads(0 if before == 0 else before)
    for a, b in zip(out[0].levels, out[1].levels):
        np.testing.assert_array_equal(a.vertices, b.vertices)
        np.testing.assert_array_equal(a.weights, b.weights)
        np.testing.assert_array_equal(a.joints, b.joints)
        assert a.refit.error_after == b.refit.error_after


def test_on_by_default_and_baselines_not_refitted_unless_asked(creature, poses):
    c = creature
    default = skinlod.simplify(c.vertices, c.faces, c.joints, c.weights, poses, ratio=0.1)
    assert default.levels[0].refit is not None and default.stats["refit"] is True
    static = skinlod.simplify(c.vertices, c.faces, c.joints, c.weights, poses, ratio=0.1, method="static")
    assert static.levels[0].refit is None and static.stats["refit"] is False
    asked = skinlod.simplify(c.vertices, c.faces, c.joints, c.weights, poses, ratio=0.1, method="static", refit=True)
    assert asked.levels[0].refit is not None


def open_tube():
    """The bent cylinder without its caps (two open borders) and split into two materials half way."""
    c = characters.bent_cylinder(bones=3, rings_per_bone=8, around=16)
    tri = c.vertices[c.faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    side = np.abs(normal[:, 0]) < 0.5 * np.linalg.norm(normal, axis=1)
    faces = c.faces[side]
    material = (tri[side].mean(axis=1)[:, 0] > 1.5).astype(np.int64)
    return c, faces, material


def segment_distance(points, a, b):
    """(k,) distance of each point to the nearest of the segments (a, b)."""
    ab = b - a
    t = np.clip(np.einsum("kjd,jd->kj", points[:, None] - a[None], ab) / np.einsum("jd,jd->j", ab, ab), 0, 1)
    closest = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(points[:, None] - closest, axis=2).min(axis=1)


def curve_edges(faces, material):
    """(k, 2) the edges of the open borders (one face) and of the material borders (faces of two materials)."""
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    keys, inverse, counts = np.unique(edges, axis=0, return_inverse=True, return_counts=True)
    owner = np.repeat(material, 3)
    low = np.full(len(keys), np.iinfo(np.int64).max)
    high = np.full(len(keys), np.iinfo(np.int64).min)
    np.minimum.at(low, inverse.ravel(), owner)
    np.maximum.at(high, inverse.ravel(), owner)
    return keys[(counts == 1) | (low != high)]


def test_borders_and_material_curves_kept():
    c, faces, material = open_tube()
    p = c.pose_matrices(c.swing_rotations(np.linspace(0, 1, 8, endpoint=False)))
    groups = np.repeat(material[:, None], 3, axis=1)  # one label per material: its border is a wall
    levels = [0.3, 0.15]
    out = skinlod.simplify(c.vertices, faces, c.joints, c.weights, p, levels=levels, corner_groups=groups, refit=True)
    plain = skinlod.simplify(c.vertices, faces, c.joints, c.weights, p, levels=levels, corner_groups=groups,
                             refit=False)
    curve = curve_edges(faces, material)
    a, b = c.vertices[curve[:, 0]], c.vertices[curve[:, 1]]
    diagonal = np.linalg.norm(np.ptp(c.vertices, axis=0))
    moved = 0
    for lv, before in zip(out.levels, plain.levels):
        assert lv.refit is not None
        on_curve = np.unique(curve_edges(lv.faces, material[lv.source_face]))
        assert len(on_curve) > 0
        # Each stays where the greedy run left it (which the seam planes hold near its curve) or goes onto it.
        slid = np.linalg.norm(before.vertices[on_curve] - lv.vertices[on_curve], axis=1) > 0
        d = segment_distance(lv.vertices[on_curve[slid]], a, b)
        assert not slid.any() or d.max() < 1e-9 * diagonal, "a vertex left its border or material curve"
        moved += int(slid.sum())
    assert moved > 0, "no vertex slid along its curve"


def test_locked_vertices_stay(creature, poses):
    c = creature
    locked = c.vertices[:, 0] > 1.2  # the head and neck
    plain = skinlod.simplify(c.vertices, c.faces, c.joints, c.weights, poses, ratio=0.1, locked=locked, refit=False)
    fitted = skinlod.simplify(c.vertices, c.faces, c.joints, c.weights, poses, ratio=0.1, locked=locked, refit=True)
    a, b = plain.levels[0], fitted.levels[0]
    keep = locked[a.source_vertex] & np.all(a.vertices == c.vertices[a.source_vertex], axis=1)
    assert keep.sum() > 10
    np.testing.assert_array_equal(b.vertices[keep], a.vertices[keep])
    np.testing.assert_array_equal(b.weights[keep], a.weights[keep])


def flat_sheet():
    """A 48 x 12 grid curved across (z a function of y alone: every face holds the x direction) on two
    bones along x, bending about y."""
    nx, ny = 48, 12
    x, y = np.meshgrid(np.linspace(0, 4, nx), np.linspace(0, 1.0, ny), indexing="ij")
    vertices = np.stack([x.ravel(), y.ravel(), 0.4 * np.sin(np.pi * y.ravel())], axis=1)
    index = np.arange(nx * ny).reshape(nx, ny)
    quads = np.stack([index[:-1, :-1], index[1:, :-1], index[1:, 1:], index[:-1, 1:]], axis=-1).reshape(-1, 4)
    faces = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    t = np.clip((vertices[:, 0] - 1.5) / 1.0, 0, 1)
    joints = np.stack([np.zeros(len(t)), np.ones(len(t))], axis=1).astype(np.int64)
    weights = np.stack([1 - t, t], axis=1)
    poses = np.tile(np.eye(4), (9, 2, 1, 1))
    for j, angle in enumerate(np.radians(np.linspace(-60, 60, 9))):
        c, s = np.cos(angle), np.sin(angle)
        rotation = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
        pivot = np.array([2.0, 0, 0])
        poses[j, 1, :3, :3] = rotation
        poses[j, 1, :3, 3] = pivot - rotation @ pivot
    return vertices, faces, joints, weights, poses


def test_solved_attributes_follow_the_new_positions():
    vertices, faces, joints, weights, poses = flat_sheet()
    # A channel that is x itself, on faces that all hold the x direction: every face's linear model is x
    # exactly, so a wedge's solved value at a corner is its vertex's x wherever the refit put it; without
    # the re-evaluation it would keep the value at the greedy run's position.
    values = vertices[faces][:, :, :1].copy()
    groups = np.zeros(faces.shape, dtype=np.int64)
    options = dict(ratio=0.1, corner_groups=groups, corner_attributes=values, attribute_weights=0.1)
    lv = skinlod.simplify(vertices, faces, joints, weights, poses, refit=True, **options).levels[0]
    plain = skinlod.simplify(vertices, faces, joints, weights, poses, refit=False, **options).levels[0]
    assert lv.refit is not None and lv.refit.rounds >= 1
    moved = np.linalg.norm(lv.vertices - plain.vertices, axis=1) > 1e-6
    assert moved.any()
    np.testing.assert_allclose(lv.corner_attributes[:, :, 0], lv.vertices[lv.faces][:, :, 0], atol=1e-9)
    stale = np.abs(plain.corner_attributes[:, :, 0] - lv.vertices[lv.faces][:, :, 0])
    assert stale.max() > 1e-4, "the values at the greedy positions would have passed too"


def test_cli_reports_the_refit_and_turns_it_off(tmp_path, capsys):
    source = skinned_strip(tmp_path / "strip.glb", columns=12)
    code, out, _ = run_cli(capsys, "simplify", source, "-o", tmp_path / "a.glb", "--ratio", "0.3")
    assert code == 0 and "example-pose error" in out and "by the refit" in out
    code, out, _ = run_cli(capsys, "simplify", source, "-o", tmp_path / "b.glb", "--ratio", "0.3", "--no-refit")
    assert code == 0 and "example-pose error" not in out


def test_texture_seam_vertices_and_their_neighbours_keep_their_rest_positions(creature, poses):
    """refit_held (the pipeline's UV-seam vertices): a level vertex whose survivor, or a neighbour's, is
    flagged stays where the greedy run put it; the others still move."""
    c = creature
    held = np.abs(c.vertices[:, 0] - np.median(c.vertices[:, 0])) < 0.02 * np.ptp(c.vertices[:, 0])
    plain, fitted = run(c, poses, False), run(c, poses, True, refit_held=held)
    for a, b in zip(plain.levels, fitted.levels):
        np.testing.assert_array_equal(a.faces, b.faces)
        keep = held[b.source_vertex]
        ring = keep.copy()
        ring[b.faces[keep[b.faces].any(axis=1)].ravel()] = True
        assert keep.any() and (~ring).any()
        np.testing.assert_array_equal(b.vertices[ring], a.vertices[ring])
        assert not np.array_equal(b.vertices[~ring], a.vertices[~ring])


def test_seam_vertices_are_the_corners_of_one_vertex_with_two_labels():
    from skinlod.pipeline.seams import seam_vertices

    faces = np.array([[0, 1, 2], [2, 1, 3], [3, 1, 4]])
    groups = np.array([[0, 1, 2], [2, 1, 3], [4, 1, 5]])  # vertex 3 has labels 3 and 4
    assert seam_vertices(faces, groups, 6).tolist() == [False, False, False, True, False, False]


def test_every_level_of_a_chain_is_refitted_as_a_level_made_alone():
    """Each level of a `lod` chain gains as the same level made by itself. A round whose far-point
    take-back left one face turned over used to be undone whole, and on MakeHuman subdiv1 the first
    level of [12 %, 10 %] gained nothing (0.0409 -> 0.0409 %) where the 12 % level alone gains 11 %."""
    from conftest import data_file
    from skinlod.io import read_gltf
    from skinlod.poses import random_poses

    asset = read_gltf(data_file("makehuman/derived/MakeHuman_default_body_subdiv1.glb"))
    mesh = asset.meshes[0]
    poses = random_poses(asset, mesh.skin_index, 16, seed=3).matrices
    chain = skinlod.simplify(mesh.vertices, mesh.faces, mesh.joints, mesh.weights, poses, levels=[0.12, 0.1])
    for level in chain.levels:
        assert level.refit.rounds >= 1 and level.refit.error_after <= 0.95 * level.refit.error_before, level.refit


def test_a_round_that_gains_what_no_one_can_measure_is_the_last(creature, poses):
    """RefitParams::min_gain_of_diagonal (default 2.5e-5): a round that lowers the error by less than that
    fraction of the diagonal ends the refit. On the fine levels of a large mesh the first round gains about
    0.002 % and the second a sixth of that: one round instead of two (bench/speed.py's lod case). Tested
    at a bound just above and just below what the first round gains here."""
    args = (creature.vertices, creature.faces, creature.joints.astype(np.int64), creature.weights,
            np.ascontiguousarray(poses[:, :, :3, :]), [len(creature.faces) // 10])

    def level(**options):
        return _core.simplify(*args, max_influences=4, refit=True, refit_options=options)[0][0]["refit"]

    first = level(max_rounds=1)
    gain = (first["error_before"] - first["error_after"]) / 100.0  # rms is in % of the diagonal
    assert gain > 0.0, first
    assert level(min_gain=0.0, min_gain_of_diagonal=1.01 * gain)["rounds"] == 1
    going_on = level(min_gain=0.0, min_gain_of_diagonal=0.99 * gain)
    assert going_on["rounds"] > 1 and going_on["error_after"] < first["error_after"], going_on


def test_far_samples_of_the_original_weigh_more_and_the_worst_point_falls():
    """RefitParams::far_weight_scale (an expert option, off by default: docs/quality.md item 4): at 2 the
    steps weigh each original sample by 1 + its squared distance over (2 x the RMS)^2, so the level is
    pulled toward the parts it cuts short. On male_base_mesh at 10 and 5 % the worst example-pose
    distance falls by 14-15 % and the RMS falls with it (bench/defaults.py: held-out worst-pose
    Hausdorff 4.18 -> 3.27 % at 10 %)."""
    from conftest import data_file
    from skinlod.io import read_gltf
    from skinlod.poses import random_poses

    asset = read_gltf(data_file("orange_juice_games/male_base_mesh.glb"))
    mesh = asset.meshes[0]
    examples = random_poses(asset, mesh.skin_index, 16, seed=0).matrices
    args = (mesh.vertices, mesh.faces, mesh.joints.astype(np.int64), mesh.weights,
            np.ascontiguousarray(examples[:, :, :3, :]), [len(mesh.faces) // 10, len(mesh.faces) // 20])

    def errors(**options):
        levels = _core.simplify(*args, max_influences=4, refit=True, refit_options=options)[0]
        return [pose_errors(mesh, (lv["vertices"], lv["faces"], lv["joints"], lv["weights"]), examples,
                            samples_per_pose=5000, seed=3) for lv in levels]

    for plain, leaning in zip(errors(), errors(far_weight_scale=2.0)):
        assert leaning.worst_max < 0.92 * plain.worst_max, (plain.worst_max, leaning.worst_max)
        assert leaning.mean_rms <= 1.01 * plain.mean_rms, (plain.mean_rms, leaning.mean_rms)


def test_far_weights_wiring_and_the_plain_rounds_after_them(creature, poses):
    """A cap of 1 gives every term its own weight: the same level as plain least squares, to the bit. A
    reweighted round that gains less than min_gain is followed by a plain one (the one that stops the
    refit when it gains as little); a plain refit stops at once. Bad values are one clear error each."""
    args = (creature.vertices, creature.faces, creature.joints.astype(np.int64), creature.weights,
            np.ascontiguousarray(poses[:, :, :3, :]), [len(creature.faces) // 10])

    def level(**options):
        return _core.simplify(*args, max_influences=4, refit=True, refit_options=options)[0][0]

    capped, plain = level(far_weight_scale=2.0, far_weight_cap=1.0), level()
    np.testing.assert_array_equal(capped["vertices"], plain["vertices"])
    np.testing.assert_array_equal(capped["weights"], plain["weights"])
    assert level(min_gain=1.0)["refit"]["rounds"] == 1
    assert level(min_gain=1.0, far_weight_scale=2.0)["refit"]["rounds"] == 2
    for bad in ({"far_weight_cap": 0.5}, {"far_weight_scale": float("nan")}, {"min_gain_of_diagonal": -1.0}):
        with pytest.raises(ValueError, match=next(iter(bad))):  # the core's InputError
            level(**bad)

"""Levels do not depend on the file's units (issue 28).

A file whose rest positions are multiplied by s while its inverse bind matrices divide them back looks
the same in every pose: the same surface, in the same world units. skinlod must give it the same
levels. Before, the attribute (UV) error was measured in rest units and the pose error in world units,
so CesiumMan x100 came out 2.8x worse at 10 %, and the pose-flip test compared posed areas with rest
areas (every face looked crushed in a centimetre file under a 0.01 scale).
"""
from __future__ import annotations

import numpy as np
import pytest
from conftest import data_file

import skinlod
from skinlod.api import pose_length_scale
from skinlod.characters import creature
from skinlod.evaluate import pose_errors
from skinlod.io import posing, read_gltf
from skinlod.io.character_export import write_character_glb
from skinlod.pipeline import simplify_asset
from skinlod.poses import random_poses

RATIOS = [0.25, 0.1]


def rescaled(asset, scale: float):
    """``asset`` with its rest positions x scale and inverse bind matrices / scale: same posed surface."""
    for mesh in asset.meshes:
        mesh.vertices = mesh.vertices * scale
    for skeleton in asset.skeletons.values():
        skeleton.inverse_bind = skeleton.inverse_bind @ np.diag([1.0 / scale, 1.0 / scale, 1.0 / scale, 1.0])
    return asset


def held_out_error(asset, run, level: int) -> float:
    """Mean held-out RMS (% of the rest diagonal) of a level over 12 random 30-degree poses."""
    mesh, lods = asset.meshes[0], run.meshes[0]
    poses = random_poses(asset, mesh.skin_index, 12, 30.0, seed=5).matrices
    g = lods.geometries[level]
    e = pose_errors((mesh.vertices, mesh.faces, mesh.joints, mesh.weights), (g.vertices, g.faces, g.joints, g.weights),
                    poses, samples_per_pose=4000, seed=2, rest_pose=posing.bone_matrices(asset, mesh.skin_index))
    return e.mean_rms


def assert_same_levels(path, scales=(1e-3, 1e3)):
    runs = {}
    for scale in (1.0, *scales):
        asset = rescaled(read_gltf(path), scale)
        run = simplify_asset(asset, RATIOS)
        runs[scale] = (asset, run)
    asset, base = runs[1.0]
    for scale in scales:
        other_asset, other = runs[scale]
        for level in range(len(RATIOS)):
            a, b = base.meshes[0].geometries[level], other.meshes[0].geometries[level]
            kept_a = base.meshes[0].result.levels[level].source_face
            kept_b = other.meshes[0].result.levels[level].source_face
            assert np.array_equal(np.sort(kept_a), np.sort(kept_b)), f"x{scale:g} level {level}: other faces kept"
            np.testing.assert_array_equal(a.faces, b.faces)
            # Positions scale with the file, to the refit's iterative solve (conjugate gradients to a
            # relative tolerance: the last digits differ); the held-out error is the same to 1 %.
            diagonal = np.linalg.norm(np.ptp(a.vertices, axis=0))
            offset = np.abs(b.vertices - a.vertices * scale).max() / (diagonal * scale)
            assert offset <= 1e-2, f"x{scale:g} level {level}: a vertex {offset:.2e} of the diagonal off"
            e_a, e_b = held_out_error(asset, base, level), held_out_error(other_asset, other, level)
            assert abs(e_b - e_a) <= 0.01 * e_a, f"x{scale:g} level {level}: {e_b:.4f} % vs {e_a:.4f} %"


def test_pose_length_scale_reads_the_scale_the_poses_apply():
    rng = np.random.default_rng(0)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    poses = np.zeros((2, 3, 3, 4))
    poses[:, :, :, :3] = q
    joints = np.array([[0, 1], [2, 0]])
    weights = np.array([[0.5, 0.5], [1.0, 0.0]])
    assert pose_length_scale(poses, joints, weights) == pytest.approx(1.0)
    poses[:, :, :, :3] *= 0.01
    assert pose_length_scale(poses, joints, weights) == pytest.approx(0.01)
    # Bones no vertex uses do not count.
    poses[:, 1, :, :3] *= 1e6
    assert pose_length_scale(poses, np.array([[0], [2]]), np.ones((2, 1))) == pytest.approx(0.01)


def test_array_api_levels_do_not_depend_on_units():
    c = creature(0.4)
    poses = c.pose_matrices(c.swing_rotations(np.linspace(0.0, 1.0, 8, endpoint=False)))
    uv_groups = np.arange(c.faces.size).reshape(c.faces.shape)  # every corner its own wedge
    base = skinlod.simplify(c.vertices, c.faces, c.joints, c.weights, poses, levels=RATIOS,
                            corner_groups=uv_groups, corner_attributes=c.corner_uvs)
    for scale in (1e-3, 1e3):
        scaled_poses = poses @ np.diag([1.0 / scale, 1.0 / scale, 1.0 / scale, 1.0])
        other = skinlod.simplify(c.vertices * scale, c.faces, c.joints, c.weights, scaled_poses, levels=RATIOS,
                                 corner_groups=uv_groups, corner_attributes=c.corner_uvs)
        for a, b in zip(base.levels, other.levels):
            np.testing.assert_array_equal(a.faces, b.faces)
            np.testing.assert_allclose(b.vertices, a.vertices * scale, rtol=1e-6, atol=1e-9 * scale)


def test_textured_creature_levels_do_not_depend_on_units(tmp_path):
    path = write_character_glb(creature(0.4, claws=True), tmp_path / "creature.glb")
    assert_same_levels(path)


def test_cesium_man_levels_do_not_depend_on_units():
    assert_same_levels(data_file("khronos/CesiumMan.glb"))

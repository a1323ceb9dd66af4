"""skinlod.blender.asset (no Blender needed): Blender's arrays -> a skinlod Asset, the panel's parsing, and
the command line's FBX path when Blender's Python module is missing."""
from __future__ import annotations

import numpy as np
import pytest

from skinlod import cli
from skinlod.blender import available
from skinlod.blender.asset import (UNWEIGHTED_JOINT, BlenderArmature, BlenderClip, BlenderMesh, LodSettings,
                                   armature_asset, influence_arrays, parse_importance, parse_levels, skinned_mesh,
                                   vertex_group_importance)
from skinlod.errors import InputError
from skinlod.evaluate import skin
from skinlod.io.posing import bone_matrices, skin_matrices
from skinlod.io.transforms import compose_trs
from skinlod.pipeline import simplify_asset


def _rotation_z(angle: float) -> np.ndarray:
    return np.array([0.0, 0.0, np.sin(angle / 2), np.cos(angle / 2)])


def strip(segments: int = 8) -> tuple[BlenderMesh, BlenderArmature]:
    """A two-bone strip along y, stored like a glTF import (a UV seam down the middle splits its vertices)."""
    y = np.linspace(0.0, 2.0, segments + 1)
    left = np.stack([np.zeros_like(y), y, np.zeros_like(y)], 1)
    right = left + [1.0, 0.0, 0.0]
    seam = left + [0.5, 0.0, 0.0]
    positions = np.concatenate([left, seam, seam.copy(), right])  # the seam's vertices twice
    k = segments + 1
    quads = []
    for i in range(segments):
        quads.append((i, k + i, k + i + 1, i + 1))                  # left half uses the first seam copy
        quads.append((2 * k + i, 3 * k + i, 3 * k + i + 1, 2 * k + i + 1))
    corner_vertex = np.array([v for q in quads for v in q], dtype=np.int64)
    corners = np.arange(len(corner_vertex)).reshape(-1, 4)
    triangles = np.concatenate([corners[:, [0, 1, 2]], corners[:, [0, 2, 3]]])
    uv = positions[corner_vertex, :2] * 0.5
    uv[np.isin(corner_vertex, np.arange(2 * k, 3 * k))] += [0.25, 0.0]  # the seam: other UVs on the right
    normals = np.tile([0.0, 0.0, 1.0], (len(corner_vertex), 1))
    upper = np.clip(positions[:, 1] - 0.5, 0.0, 1.0)  # weight of bone 1 grows along y
    joints, weights = influence_arrays(len(positions), np.r_[np.arange(len(positions)), np.arange(len(positions))],
                                       np.r_[np.zeros(len(positions), int), np.ones(len(positions), int)],
                                       np.r_[1.0 - upper, upper])
    weights[0] = 0.0  # one vertex without any bone weight
    data = BlenderMesh(name="Strip", positions=positions, corner_vertex=corner_vertex, triangles=triangles,
                       triangle_material=np.zeros(len(triangles), dtype=np.int64),
                       corner_attributes={"TEXCOORD_0": uv, "NORMAL": normals}, group_joints=joints,
                       group_weights=weights, shape_keys=[("Lift", np.tile([0.0, 0.0, 0.1], (len(positions), 1)))],
                       vertex_groups={"face": (positions[:, 1] > 1.5).astype(float)})
    rest = np.stack([compose_trs(np.zeros(3), np.array([0, 0, 0, 1.0]), np.ones(3)),
                     compose_trs(np.array([0.0, 1.0, 0.0]), np.array([0, 0, 0, 1.0]), np.ones(3))])
    times = np.linspace(0.0, 1.0, 5)
    poses = np.empty((len(times), 2, 4, 4))
    for i, t in enumerate(times):
        root = compose_trs(np.array([0.1 * t, 0.0, 0.0]), _rotation_z(0.2 * t), np.ones(3))
        poses[i, 0] = root
        poses[i, 1] = root @ compose_trs(np.array([0.0, 1.0, 0.0]), np.array([0, 0, 0, 1.0]), np.ones(3)) @ \
            compose_trs(np.zeros(3), _rotation_z(0.8 * t), np.ones(3))
    mesh_from_armature = compose_trs(np.array([0.0, 0.0, -1.0]), _rotation_z(0.3), np.full(3, 2.0))
    armature = BlenderArmature(bone_names=["root", "upper"], parents=np.array([-1, 0]), rest=rest,
                               mesh_from_armature=mesh_from_armature,
                               clips=[BlenderClip(name="Bend", times=times, poses=poses)])
    return data, armature


def test_mesh_is_welded_into_wedges_like_a_gltf_import():
    data, _ = strip()
    mesh = skinned_mesh(data, bone_count=2)
    k = 9
    assert len(mesh.vertices) == 3 * k                       # the seam's two copies welded
    assert len(mesh.faces) == len(data.triangles)
    # wedges: one per (vertex, UV) in use; the seam vertices carry two UVs
    assert len(mesh.wedge_vertex) == 4 * k
    assert np.allclose(mesh.wedge_attributes["TEXCOORD_0"][mesh.face_wedges.ravel()],
                       data.corner_attributes["TEXCOORD_0"][data.triangles.ravel()])
    assert np.allclose(mesh.weights.sum(1), 1.0)
    assert mesh.joints[0, 0] == 2 and mesh.weights[0, 0] == 1.0  # unweighted: the static joint
    assert any("no bone weight" in line for line in mesh.report)
    assert len(mesh.morph_targets) == 1 and np.allclose(mesh.morph_targets[0]["POSITION"][:, 2], 0.1)


def test_skinning_matrices_are_the_armature_modifiers():
    data, armature = strip()
    asset = armature_asset(skinned_mesh(data, 2), armature, "Strip")
    assert asset.skeletons[0].joint_names == ["root", "upper", UNWEIGHTED_JOINT]
    clip = armature.clips[0]
    matrices = skin_matrices(asset, 0, [(0, t) for t in clip.times])
    a = armature.mesh_from_armature
    expected = a @ clip.poses @ np.linalg.inv(armature.rest) @ np.linalg.inv(a)
    assert np.abs(matrices[:, :2] - expected).max() < 1e-12
    assert np.abs(matrices[:, 2] - np.eye(4)).max() < 1e-12          # unweighted vertices stay
    assert np.abs(bone_matrices(asset, 0) - np.eye(4)).max() < 1e-12  # rest pose: identity


def test_pipeline_runs_on_the_asset():
    data, armature = strip(segments=16)
    asset = armature_asset(skinned_mesh(data, 2), armature, "Strip")
    run = simplify_asset(asset, [0.5], poses="anim:4")
    level = run.meshes[0].geometries[0]
    assert abs(len(level.faces) - len(asset.meshes[0].faces) // 2) <= 2
    posed = skin(level.vertices, level.joints, level.weights, skin_matrices(asset, 0, [(0, 1.0)]))
    assert np.all(np.isfinite(posed))
    assert len(level.corner_morph_deltas) == 1


def test_vertex_group_importance():
    data, armature = strip()
    mesh = skinned_mesh(data, 2)
    importance = vertex_group_importance(data, mesh, "face", 5.0)
    assert importance.max() == 5.0 and importance.min() == 1.0
    with pytest.raises(InputError, match="no vertex group 'eyes'"):
        vertex_group_importance(data, mesh, "eyes", 5.0)


def test_bad_input_is_one_clear_error():
    data, armature = strip()
    data.positions[3] = np.nan
    with pytest.raises(InputError, match="NaN"):
        skinned_mesh(data, 2)
    data, armature = strip()
    armature.clips[0].times[2] = armature.clips[0].times[1]
    with pytest.raises(InputError, match="times that do not increase"):
        armature_asset(skinned_mesh(data, 2), armature, "Strip")
    armature.rest[1, :3, :3] = 0.0
    with pytest.raises(InputError, match="degenerate"):
        armature_asset(skinned_mesh(data, 2), armature, "Strip")


def test_panel_parsing():
    assert parse_levels("0.5, 0.25,0.1", triangles=False) == [0.5, 0.25, 0.1]
    assert parse_levels("2000,500", triangles=True) == [2000, 500]
    for text, match in (("0.5,0.6", "decrease"), ("0.5,,0.1", "empty"), ("1.5", r"\(0, 1\]"), ("half", "not a ratio")):
        with pytest.raises(InputError, match=match):
            parse_levels(text, triangles=False)
    with pytest.raises(InputError, match="at least 1"):
        parse_levels("100,0", triangles=True)
    assert parse_importance("head=4, hand.L=2") == {"head": 4.0, "hand.L": 2.0}
    assert parse_importance("") == {}
    with pytest.raises(InputError, match="BONE=FACTOR"):
        parse_importance("head=0")
    assert LodSettings(levels=[0.5], poses="BOTH").pose_spec(True) == "anim:16+random:8"
    assert LodSettings(levels=[0.5], poses="ACTIONS").pose_spec(False) == "random:16:45"


def test_fbx_without_blender_says_what_to_install(tmp_path, monkeypatch, capsys):
    source = tmp_path / "hero.fbx"
    source.write_bytes(b"Kaydara FBX Binary  \x00")
    monkeypatch.setattr(available, "blender_available", lambda: False)
    assert cli.main(["simplify", str(source), "-o", str(tmp_path / "out.fbx"), "--ratio", "0.5"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install 'skinlod[blender]'" in err[0]
    assert not (tmp_path / "out.fbx").exists()


def test_fbx_usage_errors(tmp_path, capsys):
    source = tmp_path / "hero.fbx"
    source.write_bytes(b"Kaydara FBX Binary  \x00")
    assert cli.main(["lod", str(source), "-o", str(tmp_path / "out.glb")]) == 1
    assert "written as FBX" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["lod", str(source), "-o", str(tmp_path / "out.fbx"), "--weights-type", "u8"])
    assert exit_info.value.code == 2
    assert "--weights-type not available for FBX" in capsys.readouterr().err

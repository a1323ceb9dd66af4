"""skinlod.normals and the writer's faceted normals: the input's own shading survives (issue 10).

A flat-shaded mesh (RobotExpressive's parts: every corner normal within 2.5 degrees of its face's) stays
faceted on every level, written with face normals; ``normals="smooth"`` recomputes smooth normals
(the behaviour before). Creased meshes (a vertex with several normals) keep their creases as seams.
"""
from __future__ import annotations

import numpy as np
import pytest
from conftest import data_file

from skinlod.io import read_gltf, write_gltf
from skinlod.normals import corner_face_angles, face_normals, faceting, normal_style
from skinlod.pipeline import corner_groups, simplify_asset


def test_faceting_is_the_angle_of_corner_normals_to_their_face():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.0]])
    f = np.array([[0, 1, 2], [1, 3, 2], [0, 0, 1]])  # the last one degenerate
    np.testing.assert_allclose(face_normals(v, f)[:2], [[0, 0, 1], [0, 0, 1]])
    tilted = np.array([0.0, np.sin(np.radians(30)), np.cos(np.radians(30))])
    normals = np.tile([0.0, 0.0, 1.0], (3, 3, 1))
    normals[1] = tilted
    angles = corner_face_angles(v, f, normals)
    np.testing.assert_allclose(angles[0], 0.0, atol=1e-6)
    np.testing.assert_allclose(angles[1], 30.0, atol=1e-6)
    assert np.isnan(angles[2]).all()
    assert faceting(v, f, normals) == pytest.approx(15.0)


@pytest.mark.parametrize("relative, mesh_name, style", [
    ("threejs/RobotExpressive.glb", "Torso", "faceted"),
    ("khronos/CesiumMan.glb", "Cesium_Man", "smooth"),
    ("rocketbox/Male_Adult_08.glb", "Mesh", "creased"),
    ("khronos/Fox.glb", "fox1", "none"),
    # One normal per vertex, 2.9 degrees from its faces' on average (the faces are small): smooth.
    ("makehuman/derived/MakeHuman_default_body_subdiv2.glb", "makehuman_body", "smooth"),
])
def test_normal_style_of_real_files(relative, mesh_name, style):
    asset = read_gltf(data_file(relative))
    mesh = next(m for m in asset.all_meshes if m.name == mesh_name)
    assert normal_style(mesh) == style
    if style == "creased":  # the input's hard edges become seams by default
        run_groups = corner_groups(mesh, 5.0)
        assert len(np.unique(run_groups)) > len(np.unique(corner_groups(mesh)))


def written_faceting(path) -> dict[str, float]:
    return {m.name: faceting(m.vertices, m.faces, m.wedge_attributes["NORMAL"][m.face_wedges])
            for m in read_gltf(path).all_meshes}


def test_flat_shaded_parts_stay_faceted_on_every_level(tmp_path):
    asset = read_gltf(data_file("threejs/RobotExpressive.glb"))
    run = simplify_asset(asset, [0.5, 0.25])
    assert set(run.writer_normals().values()) == {"faceted"}
    for i in range(2):
        out = tmp_path / f"robot_{i}.glb"
        write_gltf(asset, out, {k: v[i] for k, v in run.replacements().items()}, normals=run.writer_normals())
        assert max(written_faceting(out).values()) <= 2.0
    smooth = simplify_asset(asset, [0.25], normals="smooth")
    assert set(smooth.writer_normals().values()) == {"recompute"}
    out = tmp_path / "robot_smooth.glb"
    write_gltf(asset, out, {k: v[0] for k, v in smooth.replacements().items()}, normals=smooth.writer_normals())
    assert np.median(list(written_faceting(out).values())) > 20.0  # smooth shading, as before

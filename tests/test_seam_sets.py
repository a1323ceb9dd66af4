"""skinlod.pipeline.seam_sets and skinlod.io.materials: a UV set no texture reads is no seam (issue 10).

A material's textures read TEXCOORD_<texCoord> (KHR_texture_transform may override it); on primitives
whose material reads none, a UV set is neither a seam nor in the cost, and the report says so.
male_base_mesh (one untextured material) and the Fox (a base colour texture) show it on real files.
"""
from __future__ import annotations

import numpy as np
from conftest import data_file

from skinlod.evaluate import surface_distance
from skinlod.io import read_gltf
from skinlod.io.materials import primitive_texcoords_read, texcoords_read
from skinlod.pipeline import corner_groups, simplify_asset, unread_texcoords


def test_materials_say_which_texcoord_sets_their_textures_read():
    gltf = {"materials": [
        {"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}, "normalTexture": {"index": 1, "texCoord": 1}},
        {"pbrMetallicRoughness": {"baseColorFactor": [1, 0, 0, 1]}},
        {"emissiveTexture": {"index": 0, "extensions": {"KHR_texture_transform": {"texCoord": 2}}},
         "extensions": {"KHR_materials_clearcoat": {"clearcoatTexture": {"index": 0, "texCoord": 3}}}},
    ], "meshes": [{"primitives": [{"material": 0}, {"material": 1}, {}, {"material": 2}]}]}
    assert texcoords_read(gltf, 0) == {"TEXCOORD_0", "TEXCOORD_1"}
    assert texcoords_read(gltf, 1) == set() and texcoords_read(gltf, None) == set()
    assert texcoords_read(gltf, 2) == {"TEXCOORD_2", "TEXCOORD_3"}
    assert primitive_texcoords_read(gltf, 0) == {0: {"TEXCOORD_0", "TEXCOORD_1"}, 1: set(), 2: set(),
                                                 3: {"TEXCOORD_2", "TEXCOORD_3"}}


def test_unread_uvs_make_no_seams_and_the_report_says_so():
    asset = read_gltf(data_file("orange_juice_games/male_base_mesh.glb"))
    mesh = asset.meshes[0]
    ignored = unread_texcoords(asset.gltf, mesh)
    assert set(ignored) == {"TEXCOORD_0"} and ignored["TEXCOORD_0"].all()
    assert unread_texcoords(asset.gltf, mesh, keep=["TEXCOORD_0"]) == {}
    blind = corner_groups(mesh, exclude=["TEXCOORD_0"])
    np.testing.assert_array_equal(corner_groups(mesh, ignore=ignored), blind)
    assert len(np.unique(corner_groups(mesh))) > len(np.unique(blind))  # its UV seams, read by nothing

    run = simplify_asset(asset, [0.1])
    assert any("ignored as unused (no texture reads them): TEXCOORD_0" in line for line in run.report)
    kept = simplify_asset(asset, [0.1], keep_seams=["TEXCOORD_0"], hard_seams=True)
    assert any(line.startswith("seams: TEXCOORD_0 (wall)") for line in kept.report)
    assert kept.meshes[0].result.stats["seam_edges"] > 0 == run.meshes[0].result.stats["seam_edges"]


def test_read_uvs_are_priced_seams_unless_hard():
    asset = read_gltf(data_file("khronos/Fox.glb"))
    assert unread_texcoords(asset.gltf, asset.meshes[0]) == {}
    priced = simplify_asset(asset, [0.1])
    hard = simplify_asset(asset, [0.1], hard_seams=True)
    assert any(line.startswith("seams: TEXCOORD_0 (priced)") for line in priced.report)
    assert any(line.startswith("seams: TEXCOORD_0 (wall)") for line in hard.report)
    assert priced.meshes[0].result.stats["wall_edges"] == 0  # one material, closed: nothing is a wall
    assert priced.triangle_counts() == hard.triangle_counts()
    # crossing the seams where they are worth less than the geometry buys a closer surface (rest pose)
    mesh = asset.meshes[0]
    distance = {name: surface_distance(mesh, run.meshes[0].geometries[0], samples=4000)["rms"]
                for name, run in (("priced", priced), ("hard", hard))}
    assert distance["priced"] < 0.9 * distance["hard"]

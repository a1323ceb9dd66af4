"""skinlod.io.level_skins through write_gltf(level_joints=): each level bound to its own skin of only
its joints, same joint nodes and inverse bind matrices, hierarchy and animations untouched."""
from __future__ import annotations

import copy

import numpy as np
import pytest

from bone_lod_files import BUDGETS, skinned, write_bone_lods
from conftest import data_file
from mesh_checks import assert_valid_gltf
from skinlod import InputError


@pytest.fixture(scope="module")
def lods(tmp_path_factory):
    return write_bone_lods(data_file("rocketbox/Male_Adult_08.glb"), tmp_path_factory.mktemp("bone_lod"))


def test_files_validate_and_each_level_has_its_own_skin(lods):
    from skinlod.io import read_gltf

    source = read_gltf(lods.source)
    original_skin = source.skeletons[source.meshes[0].skin_index]
    for path in [*lods.per_level, lods.single]:
        assert_valid_gltf(path)
    written = [read_gltf(p) for p in lods.per_level] + [read_gltf(lods.single)]
    skins = [w.skeletons[w.meshes[0].skin_index] for w in written[:2]]
    single = written[2]
    skins_single = [single.skeletons[m.skin_index] for m in single.meshes]
    assert [s.bone_count for s in skins_single] == [80, *BUDGETS]
    for skin, level, twin in zip(skins, lods.levels, skins_single[1:]):
        assert skin.bone_count == len(level.kept_joints)
        assert skin.joint_nodes.tolist() == original_skin.joint_nodes[level.kept_joints].tolist() == \
            twin.joint_nodes.tolist()
        assert np.array_equal(skin.inverse_bind, original_skin.inverse_bind[level.kept_joints])
    for w in written:  # one animation drives every level: nodes and animations as in the source
        # (--layout single also writes the chain's MSFT_screencoverage in the level-0 node's extras)
        nodes = [{k: v for k, v in n.items() if k not in ("skin", "mesh", "extensions")} for n in w.gltf["nodes"]]
        for node in nodes:
            if "MSFT_screencoverage" in node.get("extras", {}):
                node["extras"] = {k: v for k, v in node["extras"].items() if k != "MSFT_screencoverage"} or None
                if node["extras"] is None:
                    del node["extras"]
        original = [{k: v for k, v in n.items() if k not in ("skin", "mesh", "extensions")}
                    for n in source.gltf["nodes"]]
        assert nodes[:len(original)] == original
        for mine, theirs in zip(w.gltf["animations"], source.gltf["animations"], strict=True):
            assert mine["channels"] == theirs["channels"]  # (sampler accessors are renumbered)
            assert [s.get("interpolation") for s in mine["samplers"]] == \
                [s.get("interpolation") for s in theirs["samplers"]]


def test_a_level_poses_with_its_reduced_skin_as_with_the_whole_skeleton(lods):
    """Read back, each level posed through its own skin lands where the level's weights (bone indices
    of the full skin) put it with the full skeleton's matrices."""
    from skinlod import _core
    from skinlod.io import posing, read_gltf

    source = read_gltf(lods.source)
    clip = source.animations[0]
    time = clip.start + 0.4 * clip.duration
    full = posing.bone_matrices(source, source.meshes[0].skin_index, 0, time)
    for path, geometry in zip(lods.per_level, lods.geometries):
        lod = read_gltf(path)
        mesh = lod.meshes[0]
        ours = skinned(mesh.geometry(), posing.bone_matrices(lod, mesh.skin_index, 0, time))
        expected = skinned(geometry, full)
        d2, face, bary = _core.closest_points(geometry.vertices, geometry.faces, mesh.vertices)
        assert d2.max() < 1e-12  # every written vertex is a level vertex
        corners = geometry.faces[face]
        nearest = corners[np.arange(len(face)), np.argmax(bary, axis=1)]
        scale = np.linalg.norm(np.ptp(expected, axis=0))
        assert np.abs(ours - expected[nearest]).max() < 1e-5 * scale


def test_a_weighted_joint_outside_the_kept_ones_is_refused(lods, tmp_path):
    from skinlod.io import read_gltf, write_gltf

    asset = read_gltf(lods.source)
    mesh = asset.meshes[0]
    geometry = copy.copy(lods.geometries[1])
    dropped = np.setdiff1d(np.unique(geometry.joints[geometry.weights > 0]), [0])[:1]
    kept = np.setdiff1d(lods.levels[1].kept_joints, dropped)
    with pytest.raises(InputError, match="not among the level's kept joints"):
        write_gltf(asset, tmp_path / "bad.glb", {mesh.mesh_index: geometry}, level_joints={mesh.mesh_index: [kept]})
    assert not (tmp_path / "bad.glb").exists()

"""Per-vertex importance (a factor on the quadrics) and locks (vertices that never move), and the
pipeline's masks from joints (issue 5)."""
from __future__ import annotations

import numpy as np
import pytest

import skinlod
from skinlod.errors import InputError
from skinlod.io import read_gltf
from skinlod.pipeline import simplify_asset
from conftest import data_file
from synthetic_gltf import skinned_strip
from test_attributes import seamed_grid


@pytest.mark.parametrize("options", [{}, {"keep_borders": False}, {"host": "openmesh"}, {"method": "static"}],
                         ids=["default", "free-borders", "openmesh-host", "static"])
def test_locked_vertices_stay_exactly_in_every_level(options):
    v, f, j, w, poses, labels = seamed_grid(8)
    lock = np.zeros(len(v), dtype=bool)
    lock[[10, 11, 20, 30, 31, 40]] = True
    result = skinlod.simplify(v, f, j, w, poses, levels=[0.5, 0.2, 10], locked=lock, **options)
    assert result.stats["locked_vertices"] == lock.sum()
    for level in result.levels:
        for i in np.nonzero(lock)[0]:
            assert np.min(np.linalg.norm(level.vertices - v[i], axis=1)) == 0.0
        # two locked vertices never merge
        assert len(np.unique(level.vertex_map[lock])) == lock.sum()


def test_importance_and_lock_validation():
    v, f, j, w, poses, _ = seamed_grid(4)
    with pytest.raises(InputError, match="vertex_importance"):
        skinlod.simplify(v, f, j, w, poses, ratio=0.5, vertex_importance=np.ones(3))
    with pytest.raises(InputError, match="vertex_importance"):
        skinlod.simplify(v, f, j, w, poses, ratio=0.5, vertex_importance=-np.ones(len(v)))
    with pytest.raises(InputError, match="locked"):
        skinlod.simplify(v, f, j, w, poses, ratio=0.5, locked=np.ones(2, dtype=bool))


@pytest.fixture(scope="module")
def fox():
    from skinlod.io import read_gltf

    asset = read_gltf(data_file("khronos/Fox.glb"))
    return asset, asset.meshes[0]


def test_joint_weight_takes_the_joints_below(fox):
    from skinlod.pipeline import joint_weight

    asset, mesh = fox
    head = joint_weight(asset, mesh, ["b_Head_05"])
    neck_and_below = joint_weight(asset, mesh, ["b_Neck_04"])
    neck_only = joint_weight(asset, mesh, ["b_Neck_04"], descendants=False)
    assert (neck_and_below >= head - 1e-12).all() and (neck_and_below >= neck_only - 1e-12).all()
    assert neck_and_below.sum() > neck_only.sum()
    assert np.allclose(joint_weight(asset, mesh, ["_rootJoint"]), 1.0)  # everything hangs below the root
    with pytest.raises(InputError, match="no joint named 'nose'"):
        joint_weight(asset, mesh, ["nose"])


def test_fox_head_importance_and_lock(fox):
    from skinlod.pipeline import joint_weight, simplify_asset

    asset, mesh = fox
    head = joint_weight(asset, mesh, ["b_Head_05"]) >= 0.5
    head_faces = head[mesh.faces].all(axis=1)

    def kept(**kw):
        run = simplify_asset(asset, [0.25], **kw)
        level = run.meshes[0].result.levels[0]
        return level, int(head_faces[level.source_face].sum())

    plain_level, plain = kept()
    _, weighted = kept(importance={"b_Head_05": 10.0})
    locked_level, locked = kept(lock_joints=["b_Head_05"])
    print(f"head faces kept at 25 %: {plain} plain, {weighted} with importance 10, {locked} locked, "
          f"of {head_faces.sum()}")
    assert weighted > plain
    assert locked == head_faces.sum()
    for p in mesh.vertices[head]:
        assert np.min(np.linalg.norm(locked_level.vertices - p, axis=1)) == 0.0
    assert abs(len(locked_level.faces) - len(plain_level.faces)) <= 2  # the budget is still met


def painted_fox(tmp_path, joint: str = "b_Head_05"):
    """The Fox with COLOR_0 painted, as a user's mask: red = the vertex's weight on ``joint`` (and the
    joints below), green and blue 1 - that. Written with pygltflib (a new float VEC4 accessor)."""
    import pygltflib

    from skinlod.io import read_gltf
    from skinlod.pipeline import joint_weight

    source = data_file("khronos/Fox.glb")
    asset = read_gltf(source)
    mesh = asset.meshes[0]
    head = joint_weight(asset, mesh, [joint])[mesh.wedge_vertex]
    colour = np.stack([head, 1.0 - head, 1.0 - head, np.ones_like(head)], axis=1).astype(np.float32)
    gltf = pygltflib.GLTF2().load(str(source))
    blob = bytearray(gltf.binary_blob())
    offset = (len(blob) + 3) // 4 * 4
    blob += bytes(offset - len(blob)) + colour.tobytes()
    gltf.bufferViews.append(pygltflib.BufferView(buffer=0, byteOffset=offset, byteLength=colour.nbytes, target=34962))
    gltf.accessors.append(pygltflib.Accessor(bufferView=len(gltf.bufferViews) - 1, componentType=5126,
                                             count=len(colour), type="VEC4"))
    gltf.meshes[mesh.mesh_index].primitives[0].attributes.COLOR_0 = len(gltf.accessors) - 1
    gltf.buffers[0].byteLength = len(blob)
    gltf.set_binary_blob(bytes(blob))
    path = tmp_path / "painted_fox.glb"
    gltf.save_binary(str(path))
    return path


def test_color_mask_parses_and_rejects():
    from skinlod.pipeline import parse_color_mask

    assert parse_color_mask("COLOR_0") == ("COLOR_0", 0, 9.0)
    assert parse_color_mask("COLOR_1:b=4") == ("COLOR_1", 2, 3.0)
    assert parse_color_mask("COLOR_0:3") == ("COLOR_0", 3, 9.0)
    assert parse_color_mask("COLOR_0:g=0.5") == ("COLOR_0", 1, -0.5)  # painted goes first
    for bad in ("TEXCOORD_0", "COLOR_0:x", "COLOR_0:r=0", "COLOR_0=abc", "COLOR_0:7"):
        with pytest.raises(InputError, match="importance colour"):
            parse_color_mask(bad)


def test_painted_colour_keeps_more_of_the_painted_region(tmp_path):
    """Red = the head's joint weight: COLOR_0:r=10 protects the head as --importance b_Head_05=10 does
    (same factor 1 + 9 x weight); green (1 - head) protects the body instead; factor 1 changes nothing."""
    from skinlod.io import read_gltf
    from skinlod.pipeline import joint_weight, simplify_asset

    asset = read_gltf(painted_fox(tmp_path))
    mesh = asset.meshes[0]
    head_faces = (joint_weight(asset, mesh, ["b_Head_05"]) >= 0.5)[mesh.faces].all(axis=1)

    def kept(**kw) -> int:
        run = simplify_asset(asset, [0.25], attributes="interpolate", **kw)
        return int(head_faces[run.meshes[0].result.levels[0].source_face].sum())

    plain, red, green = kept(), kept(importance_color="COLOR_0:r=10"), kept(importance_color="COLOR_0:g=10")
    by_joint = kept(importance={"b_Head_05": 10.0})
    print(f"head faces kept at 25 %: {plain} plain, {red} red x10, {green} green x10, {by_joint} joint x10")
    assert red > plain and green < plain
    assert abs(red - by_joint) <= 2  # the same mask (up to the colour's float32 storage)
    assert kept(importance_color="COLOR_0:r=1") == plain
    run = simplify_asset(asset, [0.25], importance_color="COLOR_0:r=10")
    assert any("importance from COLOR_0 channel 0 (x10 at full paint) on fox1" in line for line in run.report)
    with pytest.raises(InputError, match="no mesh has a COLOR_1"):
        simplify_asset(asset, [0.25], importance_color="COLOR_1")


def test_cli_importance_color_and_attribute_weight(tmp_path):
    from skinlod.cli import main

    source = painted_fox(tmp_path)
    before = source.read_bytes()
    out = tmp_path / "out.glb"
    assert main(["simplify", str(source), "-o", str(out), "--ratio", "0.3", "-q", "--importance-color", "COLOR_0:g=10",
                 "--attribute-weight", "TEXCOORD_0=0.2,MORPH=1"]) == 0
    assert out.exists() and source.read_bytes() == before
    assert main(["simplify", str(source), "-o", str(out), "--ratio", "0.3", "-q", "--importance-color", "COLOR_3"]) == 1
    with pytest.raises(SystemExit) as exit_info:  # bad syntax is bad usage
        main(["simplify", str(source), "-o", str(out), "--ratio", "0.3", "--importance-color", "COLOR_0:x"])
    assert exit_info.value.code == 2
    with pytest.raises(SystemExit) as exit_info:
        main(["simplify", str(source), "-o", str(out), "--ratio", "0.3", "--attribute-weight", "TANGENT=1"])
    assert exit_info.value.code == 2


def test_simplify_asset_names_a_malformed_importance_or_lock_argument(tmp_path):
    asset = read_gltf(skinned_strip(tmp_path / "strip.glb"))
    for kwargs, words in (({"importance": "head=4"}, "importance must be a mapping"),
                          ({"importance": {"root": -1}}, "importance: expected"),
                          ({"lock_joints": "root"}, "lock_joints must be a list")):
        with pytest.raises(ValueError, match=words):
            simplify_asset(asset, [0.5], **kwargs)

"""skinlod.lod / LodChain.save (python/skinlod/chain.py) and the option groups (options.py): the CLI's
files byte for byte, and every wrong argument one skinlod.ArgumentError naming it (issue 29)."""
from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

from conftest import data_file
from synthetic_gltf import skinned_strip

import skinlod
from skinlod.cli import main
from skinlod.io import read_gltf
from skinlod.pipeline import simplify_asset


def digests(paths) -> dict[str, str]:
    return {Path(p).name: hashlib.sha256(Path(p).read_bytes()).hexdigest() for p in paths}


@pytest.fixture(scope="module")
def strip(tmp_path_factory) -> Path:
    return skinned_strip(tmp_path_factory.mktemp("strip") / "strip.glb")


# --- the raw errors of issue 29, point 2: each one skinlod exception naming the argument

def test_simplify_asset_on_a_path_names_the_asset_argument():
    with pytest.raises(skinlod.ArgumentError, match=r"asset must be a skinlod\.io\.Asset.*skinlod\.lod\('Fox.glb'"):
        simplify_asset("Fox.glb", [0.5])


def test_simplify_asset_with_one_float_names_ratios(strip):
    with pytest.raises(skinlod.ArgumentError, match=r"ratios must be a non-empty list .* got float 0\.5"):
        simplify_asset(read_gltf(strip), 0.5)


def test_simplify_asset_with_a_comma_string_names_ratios(strip):
    with pytest.raises(skinlod.ArgumentError, match=r"ratios must be a non-empty list .* got str '0\.5,0\.25'"):
        simplify_asset(read_gltf(strip), "0.5,0.25")


def test_simplify_asset_with_a_misspelt_keyword_names_it_and_the_right_one(strip):
    with pytest.raises(skinlod.ArgumentError) as info:
        simplify_asset(read_gltf(strip), [0.5], max_influence=4)
    message = str(info.value)
    assert "simplify_asset() got an unknown keyword 'max_influence'" in message
    assert "did you mean 'max_influences'?" in message and "simplify()" not in message.split(";")[0]


def test_argument_errors_are_skinlod_errors_and_the_builtin_kinds():
    with pytest.raises(skinlod.SkinlodError):
        skinlod.Skinning(max_influences=0)
    assert issubclass(skinlod.ArgumentError, TypeError) and issubclass(skinlod.ArgumentError, ValueError)


# --- the same rule on the new API

@pytest.mark.parametrize("call,pattern", [
    (lambda p: skinlod.lod(p, ratio=0.5), r"skinlod\.lod\(\) got an unknown keyword 'ratio' \(did you mean 'ratios'\?\)"),
    (lambda p: skinlod.lod(p, ratios=0.5), r"ratios must be a list of .* got float 0\.5"),
    (lambda p: skinlod.lod(p, ratios="0.5,0.25"), r"ratios must be a list of .* got str"),
    (lambda p: skinlod.lod(p, ratios=[0.25, 0.5]), r"ratios: ratios must decrease"),
    (lambda p: skinlod.lod(p, ratios=[50, 25]), r"ratios: a ratio must be in \(0, 1\].*for triangle counts give targets="),
    (lambda p: skinlod.lod(p, max_influences=8),
     r"unknown keyword 'max_influences': it is an option of skinlod\.Skinning, give it as skinning=skinlod\.Skinning"),
    (lambda p: skinlod.lod(p, ratios=[0.5], targets=[10]), r"ratios or targets, not both"),
    (lambda p: skinlod.lod(p, method="qem"), r"method must be one of 'skinlod', 'static'"),
    (lambda p: skinlod.lod(p, skinning=4), r"skinning must be a skinlod\.Skinning \(or a dict of its fields\), got int"),
    (lambda p: skinlod.lod(p, skinning={"max_influence": 4}), r"unknown keyword 'max_influence'"),
    (lambda p: skinlod.lod(123), r"source must be a path .* got int 123"),
    (lambda p: skinlod.Skinning(max_influences=17), r"Skinning\.max_influences must be an integer from 1 to 16 or None"),
    (lambda p: skinlod.Skinning(max_influences="4"), r"Skinning\.max_influences must be an integer"),
    (lambda p: skinlod.Skinning(max_influence=4), r"skinlod\.Skinning\(\) got an unknown keyword 'max_influence' \(did you mean"),
    (lambda p: skinlod.Skinning(max_joints=[40, 0]), r"Skinning\.max_joints: a joint budget is a count >= 1"),
    (lambda p: skinlod.Skinning(remove_joints="*Finger*"), r"Skinning\.remove_joints must be a list"),
    (lambda p: skinlod.Skinning(keep_joints=["head"]), r"keep_joints protects joints"),
    (lambda p: skinlod.Seams(normals="flat"), r"Seams\.normals must be one of 'auto', 'smooth', 'copy', got 'flat'"),
    (lambda p: skinlod.Seams(hard_seams=1), r"Seams\.hard_seams must be True or False, got 1"),
    (lambda p: skinlod.Seams(attribute_weight={"UV": 1}), r"Seams\.attribute_weight: expected ATTR = W"),
    (lambda p: skinlod.Seams(ignore_seams=True, hard_seams=True), r"choose one"),
    (lambda p: skinlod.Sampling(poses="anim:0"), r"Sampling\.poses: "),
    (lambda p: skinlod.Limits(max_memory="lots"), r"Limits\.max_memory: "),
    (lambda p: skinlod.Limits(error_floor=-1), r"Limits\.error_floor: expected a percentage > 0"),
    (lambda p: skinlod.Limits(allow_path="/tmp"), r"Limits\.allow_path must be a list of folders"),
])
def test_wrong_arguments_raise_one_argument_error_naming_them(strip, call, pattern):
    with pytest.raises(skinlod.ArgumentError, match=pattern):
        call(strip)


def test_save_checks_its_arguments(strip, tmp_path):
    chain = skinlod.lod(strip, ratios=[0.5])
    with pytest.raises(skinlod.ArgumentError, match=r"layout must be one of 'files', 'single', got 'lod_siblings'"):
        chain.save(tmp_path / "x.glb", layout="lod_siblings")
    with pytest.raises(skinlod.ArgumentError, match=r"LodChain\.save\(\) got an unknown keyword 'nameing'"):
        chain.save(tmp_path / "x.glb", nameing="unity")
    with pytest.raises(skinlod.ArgumentError, match=r"path must end in \.glb or \.gltf"):
        chain.save(tmp_path / "x.fbx")
    with pytest.raises(skinlod.ArgumentError, match=r"screen_coverage is for layout='single'"):
        chain.save(tmp_path / "x.glb", screen_coverage=[0.5, 0.1])
    with pytest.raises(skinlod.InputError, match="refus|input"):
        chain.save(strip, layout="single")  # never over the input
    assert not list(tmp_path.iterdir())


def test_the_chain_starts_with_lod0_as_the_cli_does(strip, tmp_path):
    chain = skinlod.lod(strip, ratios=[0.5, 0.25])
    assert len(chain) == 3 and chain.ratios == [1.0, 0.5, 0.25]
    assert chain.triangles[0] == len(read_gltf(strip).meshes[0].faces) > chain.triangles[1] > chain.triangles[2]
    written = chain.save(tmp_path / "out" / "strip.glb")
    assert [p.name for p in written] == ["strip_LOD0.glb", "strip_LOD1.glb", "strip_LOD2.glb"]


# --- byte for byte the CLI's files

@pytest.mark.parametrize("cli,api,save", [
    ([], {}, {}),  # the defaults: ratios 0.5,0.25,0.1,0.05, one file per level
    (["--ratios", "0.5,0.2", "--layout", "single", "--naming", "unity"], {"ratios": [0.5, 0.2]},
     {"layout": "single", "naming": "unity"}),
    (["--ratio", "0.4,0.2", "--hard-seams", "--max-influences", "2", "--poses", "anim:8", "--normals", "recompute",
      "--weights-type", "u8", "--no-lod-animations"],
     {"ratios": [0.4, 0.2], "seams": skinlod.Seams(hard_seams=True, normals="smooth"),
      "skinning": {"max_influences": 2}, "sampling": skinlod.Sampling(poses="anim:8")},
     {"weights_type": "u8", "no_lod_animations": True}),
], ids=["defaults", "single-unity", "options"])
def test_lod_and_save_write_the_cli_files_byte_for_byte(tmp_path, cli, api, save):
    fox = data_file("khronos/Fox.glb")
    assert main(["lod", str(fox), "-o", str(tmp_path / "cli" / "fox.glb"), "-q", *cli]) == 0
    written = skinlod.lod(fox, **api).save(tmp_path / "api" / "fox.glb", **save)
    made_by_cli = sorted((tmp_path / "cli").iterdir())
    assert [p.name for p in written] == [p.name for p in made_by_cli]
    assert digests(written) == digests(made_by_cli)


def test_targets_and_max_error_as_the_cli(tmp_path):
    fox = data_file("khronos/Fox.glb")
    assert main(["lod", str(fox), "-o", str(tmp_path / "cli" / "fox.glb"), "-q", "--targets", "300,120",
                 "--max-error", "1.5"]) == 0
    written = skinlod.lod(fox, targets=[300, 120], limits=skinlod.Limits(max_error=1.5)).save(tmp_path / "api" / "fox.glb")
    assert digests(written) == digests(sorted((tmp_path / "cli").iterdir()))


# --- the array-level simplify takes the same groups

def test_array_simplify_takes_the_groups_and_refuses_file_fields(strip):
    mesh = read_gltf(strip).meshes[0]
    poses = np.broadcast_to(np.eye(4), (2, int(mesh.joints.max()) + 1, 4, 4)).copy()
    args = (mesh.vertices, mesh.faces, mesh.joints, mesh.weights, poses)
    flat = skinlod.simplify(*args, levels=[0.5], max_influences=2, keep_borders=False)
    grouped = skinlod.simplify(*args, levels=[0.5], skinning=skinlod.Skinning(max_influences=2),
                               seams=skinlod.Seams(free_borders=True))
    assert np.array_equal(flat.faces, grouped.faces) and np.array_equal(flat.weights, grouped.weights)
    with pytest.raises(skinlod.ArgumentError, match=r"Skinning\.importance is for files .* vertex_importance="):
        skinlod.simplify(*args, ratio=0.5, skinning=skinlod.Skinning(importance={"head": 4}))
    with pytest.raises(skinlod.ArgumentError, match=r"max_influences is given twice"):
        skinlod.simplify(*args, ratio=0.5, max_influences=2, skinning={"max_influences": 2})
    with pytest.raises(skinlod.ArgumentError, match=r"unknown keyword 'corner_group' \(did you mean 'corner_groups'"):
        skinlod.simplify(*args, ratio=0.5, corner_group=None)

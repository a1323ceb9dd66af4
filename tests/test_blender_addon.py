"""The Blender add-on (blender/skinlod_lod): installed as an extension into Blender's Python module (bpy from
PyPI), run on CesiumMan and Male_Adult_08 imported with Blender's glTF importer, against the command line.

All Blender work happens in ONE subprocess (tests/blender_driver.py addon); the tests assert on its JSON.
"""
from __future__ import annotations

import pytest

from blender_support import build_extension_module, data_path, read_json, require_bpy, run_driver
from skinlod import cli
from skinlod.evaluate import pose_errors
from skinlod.io import read_gltf
from skinlod.poses import held_out_split

FILES = {"CesiumMan.glb": "khronos/CesiumMan.glb", "Male_Adult_08.glb": "rocketbox/Male_Adult_08.glb"}
RATIOS = [0.5, 0.25, 0.1]
# Blender's deformation of a LOD object vs skinlod's posing of the same object's rest positions and vertex
# groups, at a mid-animation frame: float32 storage of positions, weights and bone matrices.
MID_FRAME_TOLERANCE_PERCENT = 1e-3  # of the rest bounding-box diagonal


@pytest.fixture(scope="module")
def addon(tmp_path_factory):
    require_bpy()
    paths = [str(data_path(p)) for p in FILES.values()]
    tmp = tmp_path_factory.mktemp("blender_addon")
    package = build_extension_module().build(tmp / "skinlod_lod.zip", None)
    out = tmp / "addon.json"
    run_driver(["addon", str(package), str(out), "--files", *paths, "--ratios", ",".join(map(str, RATIOS))], tmp)
    return read_json(out)


@pytest.fixture(scope="module")
def command_line(tmp_path_factory):
    """The CLI's LODs of the same files with the same (default) settings, and their held-out errors."""
    tmp = tmp_path_factory.mktemp("blender_cli")
    out = {}
    for name, relative in FILES.items():
        source = data_path(relative)
        target = tmp / name
        assert cli.main(["lod", str(source), "-o", str(target), "--ratios", ",".join(map(str, RATIOS)), "-q"]) == 0
        original = read_gltf(source)
        mesh = original.meshes[0]
        poses = held_out_split(original, mesh.skin_index, 16, 32)[1].matrices
        levels = []
        for i in range(1, len(RATIOS) + 1):
            level = read_gltf(target.with_name(f"{target.stem}_LOD{i}.glb")).meshes[0]
            errors = pose_errors(mesh, (level.vertices, level.faces, level.joints, level.weights), poses)
            levels.append({"triangles": len(level.faces), "held_out_rms_percent": float(errors.mean_rms)})
        out[name] = levels
    return out


def test_extension_installs_and_runs(addon):
    assert addon["installed"] and addon["operator"]
    for entry in addon["files"].values():
        assert entry["status"] == ["FINISHED"]
        assert len(entry["levels"]) == len(RATIOS)


@pytest.mark.parametrize("name", FILES)
def test_lod_objects(addon, name):
    entry = addon["files"][name]
    for ratio, level, target in zip(RATIOS, entry["levels"], entry["targets"]):
        assert level["name"].endswith(f"_LOD{RATIOS.index(ratio) + 1}")
        assert level["collection"].endswith("_LODs")
        assert target == round(ratio * entry["source_triangles"])
        assert abs(level["triangles"] - target) <= 0.02 * target
        assert level["armature"] == entry["armature"] and level["parent"] == entry["parent"]
        assert level["max_groups"] <= 4
        assert abs(level["weight_sum_min"] - 1) < 1e-6 and abs(level["weight_sum_max"] - 1) < 1e-6
        assert level["materials"] == entry["materials"] and level["uv_maps"] == entry["uv_maps"]
        assert level["shape_keys"][1:] == ["skinlod_test_lift"] and level["shape_key_values"][1] == 0.0
        assert level["lift"] == pytest.approx(entry["lift"], rel=1e-4)


@pytest.mark.parametrize("name", FILES)
def test_blender_deforms_lods_as_skinlod_poses_them(addon, name):
    for level in addon["files"][name]["levels"]:
        assert level["mid_frame_distance_percent"] < MID_FRAME_TOLERANCE_PERCENT, level["name"]


@pytest.mark.parametrize("name", FILES)
def test_addon_and_command_line_agree(addon, command_line, name):
    ours, theirs = addon["files"][name]["levels"], command_line[name]
    # A collapse removes two triangles, one at a border: the same budget lands one or two apart.
    assert all(abs(a["triangles"] - b["triangles"]) <= 2 for a, b in zip(ours, theirs)), (ours, theirs)
    # Not the same input: Blender's importer stores positions in float32 and splits wedges its own way, so
    # the greedy order parts from the command line's at the first near-tie, either way. Measured after
    # issue 28's rounding floor (ties now go to the edge index): Male_Adult_08 50 % 0.0278 vs 0.0286
    # (2.7 %); at the third stop of 2026-12-22 CesiumMan 25 % 0.0256 vs 0.0269 (the add-on 5.0 % better).
    # What a user must not get is a worse level from the add-on: at most 5 % above the command line's (a
    # rest-pose method is 30-60 % worse, far outside); the triangle counts are the same (above).
    for mine, cli_level in zip(ours, theirs):
        assert mine["held_out_rms_percent"] <= 1.05 * cli_level["held_out_rms_percent"], (mine, cli_level)


def test_error_per_level_is_shown(addon):
    for entry in addon["files"].values():
        shown = [lv["error_shown"] for lv in entry["levels"]]
        assert all(e > 0 for e in shown) and shown == sorted(shown)
        for level in entry["levels"]:  # 8 poses x 4,000 samples shown, 32 x 10,000 measured here
            assert level["error_shown"] == pytest.approx(level["held_out_rms_percent"], rel=0.15)

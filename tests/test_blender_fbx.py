"""FBX in the command line through Blender's Python module: ``skinlod lod`` on an FBX with actions (CesiumMan,
exported by Blender) and ``skinlod simplify`` on a third-party FBX (Rocketbox Male_Adult_08), each output
re-imported into Blender: bones, actions, the influence cap and the triangle counts survive the round trip."""
from __future__ import annotations

import re

import pytest

from blender_support import data_path, read_json, require_bpy, run_cli, run_driver

LOD_RATIOS = [0.5, 0.1]
SIMPLIFY_RATIO = 0.25


@pytest.fixture(scope="module")
def round_trip(tmp_path_factory):
    require_bpy()
    tmp = tmp_path_factory.mktemp("blender_fbx")
    cesium, male = data_path("khronos/CesiumMan.glb"), data_path("rocketbox/source/Male_Adult_08.fbx")
    run_driver(["make-fbx", str(cesium), str(tmp / "cesium.fbx")], tmp)
    lod = run_cli(["lod", str(tmp / "cesium.fbx"), "-o", str(tmp / "out" / "cesium_lods.fbx"), "--layout", "single",
                   "--ratios", ",".join(map(str, LOD_RATIOS))], tmp)
    simplify = run_cli(["simplify", str(male), "-o", str(tmp / "out" / "male.fbx"), "--ratio", str(SIMPLIFY_RATIO)],
                       tmp)
    files = [tmp / "cesium.fbx", tmp / "out" / "cesium_lods.fbx", male, tmp / "out" / "male.fbx"]
    run_driver(["inspect-fbx", str(tmp / "fbx.json"), *map(str, files)], tmp)
    return {"lod": lod, "simplify": simplify, "scenes": read_json(tmp / "fbx.json")}


def _reported(stdout: str) -> list[tuple[int, int]]:
    return [(int(a), int(b)) for a, b in re.findall(r": (\d+) triangles \(target (\d+)\)", stdout)]


def test_commands_succeed_quietly(round_trip):
    for name in ("lod", "simplify"):
        done = round_trip[name]
        assert done.returncode == 0, done.stderr
        # only skinlod's own lines: Blender's importer and exporter chatter stays off stdout
        assert all(line.startswith(("note: ", "/")) for line in done.stdout.splitlines()), done.stdout


def test_lod_round_trip_keeps_bones_actions_cap_and_counts(round_trip):
    source, out = round_trip["scenes"]["cesium.fbx"], round_trip["scenes"]["cesium_lods.fbx"]
    assert out["bones"] == source["bones"]
    assert out["actions"].keys() == source["actions"].keys()
    for name, frames in source["actions"].items():
        assert out["actions"][name] == pytest.approx(frames, abs=1.0)
    (mesh_name,) = source["meshes"]
    levels = [out["meshes"][f"{mesh_name}_LOD{i}"] for i in range(len(LOD_RATIOS) + 1)]
    reported = _reported(round_trip["lod"].stdout)
    assert [count for count, _ in reported] == [lv["triangles"] for lv in levels]
    assert levels[0]["triangles"] == source["meshes"][mesh_name]["triangles"]
    for (count, target), ratio in zip(reported[1:], LOD_RATIOS):
        assert target == round(ratio * levels[0]["triangles"]) and abs(count - target) <= 0.02 * target
    for level in levels:
        assert level["max_groups"] <= 4 and abs(level["weight_sum_min"] - 1) < 1e-5
        assert level["armature"] in [o for o in out["objects"] if o in source["objects"]]
    # nothing but the armature, the levels and what the file had (no bone shapes, no source mesh)
    assert set(out["objects"]) - set(source["objects"]) == {f"{mesh_name}_LOD{i}" for i in range(3)}
    assert mesh_name not in out["objects"]


def test_simplify_third_party_fbx(round_trip):
    source, out = round_trip["scenes"]["Male_Adult_08.fbx"], round_trip["scenes"]["male.fbx"]
    assert out["bones"] == source["bones"]
    assert out["meshes"].keys() == source["meshes"].keys()  # the level takes the mesh's own name
    (name,) = source["meshes"]
    target = round(SIMPLIFY_RATIO * source["meshes"][name]["triangles"])
    assert abs(out["meshes"][name]["triangles"] - target) <= 0.02 * target
    assert out["meshes"][name]["max_groups"] <= 4
    assert _reported(round_trip["simplify"].stdout) == [(out["meshes"][name]["triangles"], target)]

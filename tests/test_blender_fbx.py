"""FBX in the command line through Blender's Python module: ``skinlod lod`` on an FBX with actions (CesiumMan,
exported by Blender) and ``skinlod simplify`` on a third-party FBX (Rocketbox Male_Adult_08), each output
re-imported into Blender: bones, actions, the influence cap and the triangle counts survive the round trip,
and so does the geometry: each level, as Blender deforms it at rest and in a pose, stays where the source
mesh is (two-sided surface RMS in % of the source's rest diagonal)."""
from __future__ import annotations

import re

import numpy as np
import pytest

from blender_support import data_path, read_json, require_bpy, run_cli, run_driver
from skinlod.evaluate import surface_distance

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
    with np.load(tmp / "fbx.npz") as geometry:
        arrays = {key: geometry[key] for key in geometry.files}
    return {"lod": lod, "simplify": simplify, "scenes": read_json(tmp / "fbx.json"), "geometry": arrays}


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


def _distance_percent(geometry, source: tuple[str, str], level: tuple[str, str], what: str) -> float:
    """Two-sided surface RMS between two meshes of the re-imported files (``(file, mesh)``) as Blender
    deformed them (``what``: "rest" or "posed"), in % of the source's rest bounding-box diagonal."""
    def surface(key):
        return geometry["|".join((*key, what))], geometry["|".join((*key, "faces"))]
    rest = geometry["|".join((*source, "rest"))]
    diagonal = float(np.linalg.norm(rest.max(axis=0) - rest.min(axis=0)))
    return 100 * surface_distance(surface(source), surface(level), samples=20000, rng=1)["rms"] / diagonal


# Measured (rest / posed), % of the source's rest diagonal: CesiumMan LOD0 0.00000 / 0.00007 (the original,
# re-exported), LOD1 (50 %) 0.00285 / 0.00292, LOD2 (10 %) 0.111 / 0.123. Bounds: 1.5x the larger of the two
# (LOD0: 0.001, float noise). A scrambled mesh (right counts, vertices in the wrong places) is off by percents.
FBX_GEOMETRY_BOUND = [0.001, 0.0044, 0.185]
MALE_FBX_MISS = ("skinlod simplify on the third-party Rocketbox FBX writes a mesh that Blender re-imports 100x "
                 "too large and turned 180 degrees about x (rest z from -179 to 3.4 where the source spans 0 to "
                 "1.83): 4557 % of the diagonal off the source, at rest and posed (issue 27's report)")


def _check_level(geometry, source, level, bound) -> None:
    for what in ("rest", "posed"):
        percent = _distance_percent(geometry, source, level, what)
        print(f"{level[0]} {level[1]} {what}: {percent:.5f} %")
        assert percent <= bound, (level, what, percent, bound)


def test_the_lod_geometry_survives_the_round_trip_at_rest_and_posed(round_trip):
    geometry, scenes = round_trip["geometry"], round_trip["scenes"]
    assert scenes["cesium.fbx"]["pose"] == scenes["cesium_lods.fbx"]["pose"] and scenes["cesium.fbx"]["pose"]
    (mesh,) = scenes["cesium.fbx"]["meshes"]
    for i, bound in enumerate(FBX_GEOMETRY_BOUND):
        _check_level(geometry, ("cesium.fbx", mesh), ("cesium_lods.fbx", f"{mesh}_LOD{i}"), bound)


@pytest.mark.xfail(reason=MALE_FBX_MISS, strict=True, raises=AssertionError)
def test_the_simplified_third_party_fbx_stays_where_the_source_is(round_trip):
    geometry, scenes = round_trip["geometry"], round_trip["scenes"]
    (mesh,) = scenes["Male_Adult_08.fbx"]["meshes"]
    assert scenes["male.fbx"]["pose"] == scenes["Male_Adult_08.fbx"]["pose"]
    rest = geometry[f"Male_Adult_08.fbx|{mesh}|rest"]
    ours = geometry[f"male.fbx|{mesh}|rest"]
    # the size first (one clear number), then the surface: 25 % of the triangles, bound as CesiumMan's 10 %
    assert np.ptp(ours, axis=0).max() <= 1.01 * np.ptp(rest, axis=0).max(), (np.ptp(ours, axis=0), np.ptp(rest, axis=0))
    _check_level(geometry, ("Male_Adult_08.fbx", mesh), ("male.fbx", mesh), FBX_GEOMETRY_BOUND[2])


"""--naming: every scheme's node and mesh names, re-read from the written files; MSFT_screencoverage."""
from __future__ import annotations

from pathlib import Path

import pytest

from batch_assets import glb_json
from conftest import data_file
from skinlod.characters import bent_cylinder
from skinlod.cli import main
from skinlod.io.character_export import write_character_glb
from skinlod.io.naming import default_coverage


def _robot() -> Path:
    return data_file("threejs/RobotExpressive.glb")


@pytest.fixture(scope="module")
def cylinder(tmp_path_factory):
    return write_character_glb(bent_cylinder(bones=3, rings_per_bone=6), tmp_path_factory.mktemp("c") / "cyl.glb")


def _mesh_nodes(doc):
    return {i: n for i, n in enumerate(doc["nodes"]) if "mesh" in n}


EXPECTED_FILES = {"plain": ["{}", "{}", "{}"], "unity": ["{}_LOD0", "{}_LOD1", "{}_LOD2"],
                  "unreal": ["{}", "{}_LOD1", "{}_LOD2"], "godot": ["{}_LOD0", "{}_LOD1", "{}_LOD2"]}


@pytest.mark.parametrize("scheme", sorted(EXPECTED_FILES))
def test_files_layout_names(cylinder, tmp_path, scheme):
    original = glb_json(cylinder)
    node_name = next(n["name"] for n in original["nodes"] if "mesh" in n)
    mesh_name = original["meshes"][0]["name"]
    assert main(["lod", str(cylinder), "-o", str(tmp_path / "c.glb"), "--ratios", "0.5,0.25", "--naming", scheme,
                 "-q"]) == 0
    for level, pattern in enumerate(EXPECTED_FILES[scheme]):
        doc = glb_json(tmp_path / f"c_LOD{level}.glb")
        assert [n["name"] for n in _mesh_nodes(doc).values()] == [pattern.format(node_name)]
        assert doc["meshes"][0]["name"] == pattern.format(mesh_name)
        joints = [doc["nodes"][j]["name"] for j in doc["skins"][0]["joints"]]
        assert joints == [original["nodes"][j]["name"] for j in original["skins"][0]["joints"]]  # never renamed


@pytest.mark.parametrize("scheme", ["plain", "unity", "unreal", "godot"])
def test_single_layout_names_places_and_coverage(tmp_path, scheme):
    robot = _robot()
    original = glb_json(robot)
    out = tmp_path / "robot.glb"
    assert main(["lod", str(robot), "-o", str(out), "--ratios", "0.5,0.25", "--layout", "single", "--naming", scheme,
                 "-q"]) == 0
    doc = glb_json(out)
    parents = {c: p for p, n in enumerate(doc["nodes"]) for c in n.get("children", [])}
    in_scene = set()
    stack = list(doc["scenes"][doc.get("scene", 0)]["nodes"])
    while stack:
        n = stack.pop()
        in_scene.add(n)
        stack += doc["nodes"][n].get("children", [])
    chains = {i: n for i, n in enumerate(doc["nodes"]) if "MSFT_lod" in n.get("extensions", {})}
    assert len(chains) == len([n for n in original["nodes"] if "mesh" in n])
    for index, node in chains.items():
        base = original["nodes"][index]["name"]
        lods = node["extensions"]["MSFT_lod"]["ids"]
        names = [node["name"]] + [doc["nodes"][i]["name"] for i in lods]
        first = f"{base}_LOD0" if scheme in ("unity", "godot") else base
        assert names == [first, f"{base}_LOD1", f"{base}_LOD2"]
        coverage = node["extras"]["MSFT_screencoverage"]
        assert len(coverage) == 3 and coverage == sorted(coverage, reverse=True) and 0 < coverage[-1] < 1
        for lod in lods:
            if scheme in ("unity", "godot"):  # siblings in the scene: same parent, so a rigid part keeps its bone
                assert lod in in_scene and parents.get(lod) == parents.get(index)
            else:  # out of the scene: viewers without MSFT_lod draw level 0 only
                assert lod not in in_scene


def test_screen_coverage_option_and_default_rule(cylinder, tmp_path):
    out = tmp_path / "c.glb"
    assert main(["lod", str(cylinder), "-o", str(out), "--ratios", "0.5,0.25", "--layout", "single",
                 "--screen-coverage", "0.6,0.3,0.1", "-q"]) == 0
    node = next(n for n in glb_json(out)["nodes"] if "MSFT_lod" in n.get("extensions", {}))
    assert node["extras"]["MSFT_screencoverage"] == [0.6, 0.3, 0.1]
    assert default_coverage([1000, 250, 40]) == [0.25, 0.1, 0.05]

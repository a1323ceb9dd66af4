"""The command line as a user meets it (issue 18): inspect of an LOD file, a short report, evaluate's
--plot checked before the work, and LOD files without repeated animations."""
from __future__ import annotations

import json
import sys
import time

import pytest
from cli_helpers import run_cli
from conftest import data_file
from mesh_checks import assert_valid_gltf

from skinlod.cli import main
from skinlod.io import read_gltf
from skinlod.io.summary import inspect



@pytest.fixture(scope="module")
def robot_single(tmp_path_factory):
    out = tmp_path_factory.mktemp("robot") / "robot.glb"
    assert main(["lod", str(data_file("threejs/RobotExpressive.glb")), "-o", str(out), "--ratios", "0.5,0.1",
                 "--layout", "single", "-q"]) == 0
    return out


def test_inspect_of_an_msft_lod_file_lists_each_chain_and_keeps_level_0_totals(robot_single, capsys):
    code, out, err = run_cli(capsys, "inspect", robot_single)
    assert code == 0, err
    lines = out.splitlines()
    assert "triangles:        3237 (544 skinned, 2693 rigid in 12 unskinned meshes)" in lines  # not 3 levels summed
    assert any(line.startswith("LOD chains (MSFT_lod): 14, levels 1.. hold") for line in lines)
    head = next(i for i, line in enumerate(lines) if line.startswith("  Head (node 13): 3 levels, screen coverage ["))
    assert lines[head + 1].startswith("    level 0: Head (mesh 2): 810 triangles")
    # The coarser levels of a rigid part are skinned to its joint (one bone, weight 1: io.lod_scene).
    assert lines[head + 2].startswith("    level 1: Head_LOD1") and \
        lines[head + 2].endswith("1 joints, max 1 influences, 3 morph targets")
    hand = next(i for i, line in enumerate(lines) if line.startswith("  Hand.R (node"))
    assert "joints, max 4 influences" in lines[hand + 3]
    info = inspect(read_gltf(robot_single))
    chain = next(c for c in info["lod_chains"] if c["name"] == "Hand.R")
    assert [lv["node_name"] for lv in chain["levels"]] == ["Hand.R", "Hand.R_LOD1", "Hand.R_LOD2"]
    assert chain["levels"][0]["triangles"] > chain["levels"][1]["triangles"] > chain["levels"][2]["triangles"]


def test_inspect_names_the_morph_targets(capsys):
    code, out, _ = run_cli(capsys, "inspect", data_file("threejs/RobotExpressive.glb"))
    assert code == 0
    head = next(line for line in out.splitlines() if line.startswith("  Head (mesh 2"))
    assert head.endswith("3 morph targets (Angry, Surprised, Sad)")
    assert not any(line.startswith("note:") and "welded" in line for line in out.splitlines())  # --json has them


def test_lod_notes_fit_one_line_per_mesh_and_level(tmp_path, capsys):
    """RobotExpressive printed about 38 note lines, some twice; now: at most one per mesh, one per level,
    one summary; --verbose and the timings JSON keep every note."""
    source = data_file("threejs/RobotExpressive.glb")
    timings = tmp_path / "t.json"
    code, out, err = run_cli(capsys, "lod", source, "-o", tmp_path / "r.glb", "--ratios", "0.5,0.25,0.1",
                             "--timings-json", timings)
    assert code == 0, err
    lines = out.splitlines()
    notes = [line for line in lines if line.startswith("note: ")]
    meshes = [line.split(":")[1].strip() for line in notes]
    assert len(meshes) == len(set(meshes)) <= 14
    assert not any("welded" in line or "seam corners released" in line for line in notes)
    assert len(lines) <= len(notes) + 4 + 1
    assert lines[-1].startswith("14 meshes, 4 levels in ") and "(--verbose: every note)" in lines[-1]
    recorded = json.loads(timings.read_text())["notes"]
    assert sum("welded" in n for n in recorded) == 14
    code, verbose, _ = run_cli(capsys, "lod", source, "-o", tmp_path / "r.glb", "--ratios", "0.5,0.25,0.1",
                               "--verbose")
    assert code == 0
    assert sum(line.startswith("note: ") for line in verbose.splitlines()) == len(recorded)
    assert any(line.startswith("mesh Head (rigid") for line in verbose.splitlines())


def test_evaluate_plot_without_matplotlib_fails_before_the_work(tmp_path, capsys, monkeypatch):
    source = data_file("khronos/Fox.glb")
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # what an install without the extra looks like

    def no_work(*args, **kwargs):
        raise AssertionError("evaluate_files ran although --plot cannot be made")

    monkeypatch.setattr("skinlod.cli.evaluate.evaluate_files", no_work)
    start = time.perf_counter()
    code, out, err = run_cli(capsys, "evaluate", source, source, "--plot", tmp_path / "p.png")
    seconds = time.perf_counter() - start
    assert code == 1 and out == ""
    assert err.strip() == "skinlod: error: --plot needs matplotlib: pip install 'skinlod[plot]'"
    assert seconds < 1.0
    assert not (tmp_path / "p.png").exists()


def test_no_lod_animations_leaves_the_clips_in_lod0_only(tmp_path, capsys):
    source = data_file("rocketbox/Male_Adult_08.glb")
    code, _, err = run_cli(capsys, "lod", source, "-o", tmp_path / "a" / "m.glb", "--ratios", "0.5,0.1", "-q")
    assert code == 0, err
    code, _, err = run_cli(capsys, "lod", source, "-o", tmp_path / "b" / "m.glb", "--ratios", "0.5,0.1", "-q",
                           "--no-lod-animations")
    assert code == 0, err
    for i in range(3):
        kept, lean = read_gltf(tmp_path / "a" / f"m_LOD{i}.glb"), read_gltf(tmp_path / "b" / f"m_LOD{i}.glb")
        assert len(kept.animations) == 1
        assert len(lean.animations) == (1 if i == 0 else 0)
        assert [len(m.faces) for m in lean.meshes] == [len(m.faces) for m in kept.meshes]
        if i:
            assert_valid_gltf(tmp_path / "b" / f"m_LOD{i}.glb")
            assert (tmp_path / "b" / f"m_LOD{i}.glb").stat().st_size < 0.5 * (tmp_path / "a" / f"m_LOD{i}.glb").stat().st_size

"""The ``skinlod`` command line on the real data files and on bad input.

Every data file goes through ``skinlod lod`` at 0.5 / 0.25 / 0.1 (in-process through
``skinlod.cli.main``; once through the installed console script): exit 0, every output passes the
Khronos validator, whole-file triangle counts within 2 % of ratio x input triangles, influences capped,
UV sets kept, animations and skins untouched. Then the layouts, weight encodings, bad input (exit codes,
one-line messages, the input never modified), ``--help``, ``inspect`` and ``simplify --target-faces``.
"""
from __future__ import annotations

import hashlib
import json
import re
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import run_cli
from conftest import SLOW, data_file, require_program, slow_cases
from mesh_checks import assert_valid_gltf
from synthetic_gltf import Builder, skinned_strip, strip_geometry

from skinlod.cli import main
from skinlod.io._container import load_source
from skinlod.io.accessors import read_accessor

RATIOS = [0.5, 0.25, 0.1]
# (file, ratios): subdiv1 (107k triangles) at one ratio only; subdiv2 (428k) only with SKINLOD_SLOW=1.
LOD_CASES = [
    ("khronos/RiggedSimple.glb", RATIOS),
    ("khronos/RiggedFigure.glb", RATIOS),
    ("khronos/Fox.glb", RATIOS),
    ("orange_juice_games/male_base_mesh.glb", RATIOS),
    ("threejs/RobotExpressive.glb", RATIOS),
    ("khronos/CesiumMan.glb", RATIOS),
    ("rocketbox/Male_Adult_08.glb", RATIOS),
    ("godot_tps_demo/red_robot.glb", RATIOS),
    ("makehuman/MakeHuman_default_body.glb", RATIOS),
    ("makehuman/derived/MakeHuman_default_body_subdiv1.glb", RATIOS if SLOW else [0.1]),
    *slow_cases(("makehuman/derived/MakeHuman_default_body_subdiv2.glb", RATIOS)),  # 428k triangles
]
CASE_IDS = [Path(getattr(c, "values", c)[0]).stem for c in LOD_CASES]


# ---------------------------------------------------------------------------------------------- helpers

def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()





def gltf_of(path: Path):
    return load_source(path)


def file_triangles(gltf: dict) -> int:
    """Triangles of every TRIANGLES primitive, from index counts (the writer emits mode 4 only)."""
    total = 0
    for mesh in gltf["meshes"]:
        for prim in mesh["primitives"]:
            mode = prim.get("mode", 4)
            ref = prim.get("indices", prim["attributes"]["POSITION"])
            count = gltf["accessors"][ref]["count"]
            total += count // 3 if mode == 4 else max(count - 2, 0)
    return total


def within_budget(count: int, target: int) -> bool:
    """2 % of the target, or one triangle (a closed mesh has an even number of triangles)."""
    return abs(count - target) <= max(0.02 * target, 1.0)


def stored_influences(source, prim: dict) -> np.ndarray:
    """Non-zero weights per stored vertex of one primitive, from the raw WEIGHTS_n accessors."""
    sets = sorted(int(k.split("_")[1]) for k in prim["attributes"] if k.startswith("WEIGHTS_"))
    raw = [read_accessor(source, prim["attributes"][f"WEIGHTS_{s}"], "weights") for s in sets]
    return sum((w > 0).sum(axis=1) for w in raw)


def skinned_nodes(gltf: dict) -> dict[int, int]:
    """mesh index -> skin of the nodes instancing it (only skinned nodes)."""
    return {n["mesh"]: n["skin"] for n in gltf["nodes"] if "mesh" in n and "skin" in n}


def accessor_bytes(source, index: int) -> bytes:
    return read_accessor(source, index, f"accessor {index}").tobytes()


def animation_signature(source) -> list:
    """Per clip: channel targets and the decoded sampler data (input times, output values)."""
    out = []
    for animation in source.gltf.get("animations", []):
        samplers = [(s.get("interpolation", "LINEAR"), accessor_bytes(source, s["input"]),
                     accessor_bytes(source, s["output"])) for s in animation["samplers"]]
        channels = [((c["target"].get("node"), c["target"]["path"]), samplers[c["sampler"]])
                    for c in animation["channels"]]
        out.append((animation.get("name"), channels))
    return out


def skin_signature(source) -> list:
    return [(s["joints"], s.get("skeleton"), accessor_bytes(source, s["inverseBindMatrices"])
             if "inverseBindMatrices" in s else None) for s in source.gltf.get("skins", [])]


_LOD_CACHE: dict = {}


@pytest.fixture(scope="module")
def lod_run(tmp_path_factory):
    """Runs ``skinlod lod`` once per (file, ratios, options) for every test of the module."""

    def run(relative: str, ratios, *options: str):
        key = (relative, tuple(ratios), options)
        if key not in _LOD_CACHE:
            source = data_file(relative)
            folder = tmp_path_factory.mktemp(Path(relative).stem)
            out = folder / Path(relative).name
            timings = folder / "timings.json"
            digest = sha256(source)
            code = main(["lod", str(source), "-o", str(out), "--ratios", ",".join(f"{r:g}" for r in ratios),
                         "--timings-json", str(timings), "-q", *options])
            assert sha256(source) == digest, "the input must never be modified"
            paths = [folder / f"{out.stem}_LOD{i}{out.suffix}" for i in range(len(ratios) + 1)]
            _LOD_CACHE[key] = (code, source, paths, json.loads(timings.read_text()) if code == 0 else None)
        return _LOD_CACHE[key]

    return run


# ---------------------------------------------------------------------------------------------- every data file

@pytest.mark.parametrize("relative, ratios", LOD_CASES, ids=CASE_IDS)
def test_lod_triangle_budget(lod_run, relative, ratios):
    code, source, paths, timings = lod_run(relative, ratios)
    assert code == 0
    total = file_triangles(gltf_of(source).gltf)
    assert all(p.is_file() for p in paths)
    for level, (path, ratio) in enumerate(zip(paths, [1.0, *ratios])):
        target = max(1, round(ratio * total))
        count = file_triangles(gltf_of(path).gltf)
        # A level may stop short where meshes are at their error floor (the run says which).
        held = level in timings["stopped_short"] and count > target and timings["floors"]
        assert within_budget(count, target) or held, f"{path.name}: {count} triangles for {target} ({ratio} x {total})"
    # The timings file says what it did: seconds of each stage, counts, and every mesh's targets.
    assert set(timings["seconds"]) >= {"read", "poses", "decimate", "write", "total"}
    assert timings["triangles"] == [file_triangles(gltf_of(p).gltf) for p in paths]
    for mesh in timings["meshes"]:
        assert len(mesh["targets"]) == len(mesh["reached"]) == len(paths)


@pytest.mark.parametrize("relative, ratios", LOD_CASES, ids=CASE_IDS)
def test_lod_outputs_are_valid(lod_run, relative, ratios):
    _, _, paths, _ = lod_run(relative, ratios)
    for path in paths:
        assert_valid_gltf(path)


@pytest.mark.parametrize("relative, ratios", LOD_CASES, ids=CASE_IDS)
def test_lod_keeps_influence_cap_uvs_animations_skins(lod_run, relative, ratios):
    _, source_path, paths, _ = lod_run(relative, ratios)
    source = gltf_of(source_path)
    skinned = skinned_nodes(source.gltf)
    for path in paths:
        out = gltf_of(path)
        assert skinned_nodes(out.gltf) == skinned
        for mesh_index, (before, after) in enumerate(zip(source.gltf["meshes"], out.gltf["meshes"])):
            for prim in after["primitives"]:
                attributes = set(prim["attributes"])
                if mesh_index in skinned:
                    assert stored_influences(out, prim).max() <= 4
                    assert "JOINTS_1" not in attributes and "WEIGHTS_1" not in attributes
                # The input primitives of the same material: their UV and colour sets are all still there.
                same = [p for p in before["primitives"] if p.get("material") == prim.get("material")]
                assert same, f"{path.name}: mesh {mesh_index} has a primitive of a new material"
                kept = {a for p in same for a in p["attributes"] if a.startswith(("TEXCOORD_", "COLOR_"))}
                assert kept <= attributes, f"{path.name}: mesh {mesh_index} lost {kept - attributes}"
        assert animation_signature(out) == animation_signature(source)
        assert skin_signature(out) == skin_signature(source)


def test_lod_through_the_console_script(tmp_path):
    source = data_file("khronos/Fox.glb")
    script = console_script()
    digest = sha256(source)
    out = tmp_path / "fox.glb"
    done = subprocess.run([str(script), "lod", str(source), "-o", str(out), "--ratios", "0.5,0.25,0.1"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert sha256(source) == digest
    lines = done.stdout.splitlines()
    assert any(re.match(r"1 mesh, 4 levels in [0-9.]+ s \(read ", line) and "decimate" in line and "write" in line
               for line in lines)
    for i, ratio in enumerate([1.0, 0.5, 0.25, 0.1]):
        path = tmp_path / f"fox_LOD{i}.glb"
        assert within_budget(file_triangles(gltf_of(path).gltf), round(576 * ratio))
        assert_valid_gltf(path)


def console_script() -> str:
    script = Path(sys.executable).parent / "skinlod"
    if script.is_file():
        return str(script)
    return require_program("skinlod", "the console script: pip install -e . (scripts/dev setup) installs it")


def test_console_script_exit_codes(tmp_path):
    """The installed script's real exit codes and stderr: 0, 1 on bad input, 2 on bad usage."""
    script = console_script()
    source = skinned_strip(tmp_path / "strip.glb")
    digest = sha256(source)

    def run(*argv):
        return subprocess.run([script, *map(str, argv)], capture_output=True, text=True, timeout=120)

    done = run("simplify", source, "-o", tmp_path / "half.glb", "--ratio", "0.5", "-q")
    assert done.returncode == 0 and done.stderr == "" and (tmp_path / "half.glb").is_file()
    done = run("simplify", tmp_path / "missing.glb", "-o", tmp_path / "x.glb", "--ratio", "0.5")
    assert done.returncode == 1 and done.stderr.startswith("skinlod: error: ") and done.stderr.count("\n") == 1
    done = run("simplify", source, "-o", source, "--ratio", "0.5")
    assert done.returncode == 1 and "refusing to overwrite the input" in done.stderr
    done = run("lod", source, "-o", tmp_path / "x.glb", "--ratios", "0")
    assert done.returncode == 2 and "a ratio must be in (0, 1]" in done.stderr
    assert sha256(source) == digest


def test_rigid_parts_follow_the_budget_or_stay(tmp_path, capsys, lod_run):
    """RobotExpressive is mostly rigid parts parented to joints: they are simplified too (without
    JOINTS/WEIGHTS), or left exactly as they were with --skinned-only."""
    relative = "threejs/RobotExpressive.glb"
    _, source_path, paths, timings = lod_run(relative, RATIOS)
    source = gltf_of(source_path)
    rigid = {m["mesh_index"] for m in timings["meshes"] if m["kind"] == "rigid"}
    assert len(rigid) == 12 and all(m["method"] == "static-optimal" for m in timings["meshes"]
                                    if m["kind"] == "rigid")
    last = gltf_of(paths[-1]).gltf
    for mesh_index in rigid:
        for prim in last["meshes"][mesh_index]["primitives"]:
            assert not any(a.startswith(("JOINTS_", "WEIGHTS_")) for a in prim["attributes"])
    assert sum(m["reached"][-1] for m in timings["meshes"] if m["kind"] == "rigid") < 0.2 * 2693

    out = tmp_path / "robot.glb"
    code, stdout, _ = run_cli(capsys, "lod", source_path, "-o", out, "--ratios", "0.5,0.1", "--skinned-only")
    assert code == 0
    for i, ratio in enumerate([1.0, 0.5, 0.1]):
        result = gltf_of(tmp_path / f"robot_LOD{i}.glb").gltf
        skinned_triangles = sum(result["accessors"][p["indices"]]["count"] // 3
                                for m in (12, 13) for p in result["meshes"][m]["primitives"])
        # the two hands may stop at their error floor, which the report says
        assert within_budget(skinned_triangles, round(544 * ratio)) or \
            "stopped short of the ratio within the error floors" in stdout
        written = gltf_of(tmp_path / f"robot_LOD{i}.glb")
        for mesh_index in rigid:  # rigid meshes: the input's primitives, data unchanged
            before, after = source.gltf["meshes"][mesh_index], result["meshes"][mesh_index]
            assert len(before["primitives"]) == len(after["primitives"])
            for p, q in zip(before["primitives"], after["primitives"]):
                assert p.get("material") == q.get("material") and p["attributes"].keys() == q["attributes"].keys()
                for name in p["attributes"]:
                    assert accessor_bytes(source, p["attributes"][name]) == \
                        accessor_bytes(written, q["attributes"][name])
                assert accessor_bytes(source, p["indices"]) == accessor_bytes(written, q["indices"])
        assert file_triangles(result) == 2693 + skinned_triangles
    assert "kept 2693 triangles as they are (rigid meshes, skinned only)" in stdout


def test_budget_moves_to_meshes_that_can_take_it(lod_run):
    """red_robot at 0.1: two small shells stop above their share (no legal collapse left, or at their
    error floor); the body takes the difference."""
    _, _, paths, timings = lod_run("godot_tps_demo/red_robot.glb", RATIOS)
    meshes = {m["name"]: m for m in timings["meshes"]}
    for shell in ("Sphere.000", "Sphere.006"):
        m = meshes[shell]
        share = round(0.1 * m["input_triangles"])
        assert m["stalled"][-1] or timings["floors"].get(str(m["mesh_index"])) == m["reached"][-1] > share \
            or m["reached"][-1] > share * 1.5
    body = meshes["Sphere.002"]
    assert body["runs"] >= 2 and body["targets"][-1] < round(0.1 * body["input_triangles"])
    assert within_budget(timings["triangles"][-1], round(0.1 * 12836))
    assert abs(timings["triangles"][-1] - 1284) <= 2


# ---------------------------------------------------------------------------------------------- options

def test_max_influences_two(tmp_path, capsys):
    source = data_file("khronos/CesiumMan.glb")
    out = tmp_path / "man.glb"
    code, _, err = run_cli(capsys, "lod", source, "-o", out, "--ratios", "0.5,0.1", "--max-influences", "2", "-q")
    assert code == 0, err
    for i in range(3):
        path = tmp_path / f"man_LOD{i}.glb"
        result = gltf_of(path)
        for prim in result.gltf["meshes"][0]["primitives"]:
            assert stored_influences(result, prim).max() <= 2
        assert_valid_gltf(path)


def test_layout_single(tmp_path, capsys):
    source = data_file("threejs/RobotExpressive.glb")
    out = tmp_path / "robot_lods.glb"
    code, stdout, err = run_cli(capsys, "lod", source, "-o", out, "--ratios", "0.5,0.25", "--layout", "single")
    assert code == 0, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["robot_lods.glb"]
    assert_valid_gltf(out)
    original = gltf_of(source).gltf
    result = gltf_of(out).gltf
    names = [m["name"] for m in result["meshes"]]
    for mesh in original["meshes"]:
        assert names.count(mesh["name"]) == 1  # level 0 keeps its name
        for level in (1, 2):
            assert names.count(f"{mesh['name']}_LOD{level}") == 1
    # Each level of a skinned mesh is instanced with the original node's skin; a rigid part keeps none at
    # level 0, and its coarser levels (outside the default scene, without a parent) are skinned to the
    # joint it hangs from with the character's skin (io.lod_scene).
    node_skin = {}
    for node in result["nodes"]:
        if "mesh" in node:
            node_skin[result["meshes"][node["mesh"]]["name"]] = node.get("skin")
    original_skin = {original["meshes"][n["mesh"]]["name"]: n.get("skin") for n in original["nodes"] if "mesh" in n}
    for name, skin in original_skin.items():
        levels = [node_skin[name], node_skin[f"{name}_LOD1"], node_skin[f"{name}_LOD2"]]
        assert levels == ([skin] * 3 if skin is not None else [None] + [levels[1]] * 2)
        assert levels[1] is not None
    assert skin_signature(gltf_of(out)) == skin_signature(gltf_of(source))


@pytest.mark.parametrize("weights_type, total", [("u8", 255), ("u16", 65535)])
def test_quantized_weights_sum_exactly(tmp_path, capsys, weights_type, total):
    source = data_file("khronos/CesiumMan.glb")
    out = tmp_path / "man.glb"
    code, _, err = run_cli(capsys, "simplify", source, "-o", out, "--ratio", "0.25", "--weights-type", weights_type,
                           "-q")
    assert code == 0, err
    result = gltf_of(out)
    prim = result.gltf["meshes"][0]["primitives"][0]
    accessor = result.gltf["accessors"][prim["attributes"]["WEIGHTS_0"]]
    assert accessor["componentType"] == (5121 if total == 255 else 5123) and accessor["normalized"]
    raw = read_accessor(result, prim["attributes"]["WEIGHTS_0"], "weights").astype(np.int64)
    assert np.all(raw.sum(axis=1) == total)
    joints = read_accessor(result, prim["attributes"]["JOINTS_0"], "joints")
    assert np.all(joints[raw == 0] == 0)
    assert_valid_gltf(out)


def test_simplify_target_faces(tmp_path, capsys):
    for relative, target in (("khronos/CesiumMan.glb", 1000), ("threejs/RobotExpressive.glb", 700)):
        source = data_file(relative)
        out = tmp_path / f"{Path(relative).stem}_lo.glb"
        timings = tmp_path / "t.json"
        code, stdout, err = run_cli(capsys, "simplify", source, "-o", out, "--target-faces", target,
                                    "--timings-json", timings)
        assert code == 0, err
        count = file_triangles(gltf_of(out).gltf)
        assert within_budget(count, target), (relative, count)
        assert f"{out}: {count} triangles" in stdout
        assert json.loads(timings.read_text())["triangles"] == [count]
        assert_valid_gltf(out)


# ---------------------------------------------------------------------------------------------- inspect

def test_inspect_text_and_json(capsys):
    source = data_file("threejs/RobotExpressive.glb")
    code, text, _ = run_cli(capsys, "inspect", source)
    assert code == 0
    for fragment in ("triangles:        3237 (544 skinned, 2693 rigid in 12 unskinned meshes)",
                     "vertices:         1108 stored / 276 welded", "7214 / ",
                     "joints:           43 (2 skins", "max influences:   4",
                     "influences:       356/272/237/243", "weight sums:      1.000-1.755",
                     "animations:       14 clips: Dance 81 keys 3.33 s", "232 boundary / 0 non-manifold edges"):
        assert fragment in text, fragment
    code, text, _ = run_cli(capsys, "inspect", source, "--json")
    assert code == 0
    info = json.loads(text)
    assert info["all_triangles"] == 3237 and info["triangles"] == 544 and info["rigid_triangles"] == 2693
    assert info["all_vertices_stored"] == 7214 and info["all_boundary_edges"] == 232
    assert len(info["animations"]) == 14 and len(info["rigid_meshes"]) == 12


def test_inspect_cesium_man(capsys):
    code, text, _ = run_cli(capsys, "inspect", data_file("khronos/CesiumMan.glb"))
    assert code == 0
    for fragment in ("triangles:        4672 (4672 skinned)", "3273 stored / 2338 welded", "joints:           19",
                     "458/1678/717/420", "weight sums:      0.185-1.000", "1 clip: animation0 49 keys 2.00 s",
                     "closed 2-manifold", "renormalised weights on 210 of 3273 vertices"):
        assert fragment in text, fragment


# ---------------------------------------------------------------------------------------------- bad input

def tiny_png() -> bytes:
    import zlib

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    header = struct.pack(">IIBBBBB", 1, 1, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(b"\0\0\0\0")) + \
        chunk(b"IEND", b"")


def unskinned_file(path: Path) -> Path:
    positions, triangles, _, _ = strip_geometry(2)
    b = Builder()
    b.gltf["meshes"] = [{"name": "plain", "primitives": [{"attributes": {
        "POSITION": b.accessor(positions, bounds=True)}, "indices": b.accessor(triangles.ravel())}]}]
    b.gltf["nodes"] = [{"name": "plain", "mesh": 0}]
    b.gltf["scenes"] = [{"nodes": [0]}]
    return b.finish_glb(path)


def bad_inputs(folder: Path) -> dict[str, Path]:
    whole = skinned_strip(folder / "whole.glb").read_bytes()
    truncated = folder / "truncated.glb"
    truncated.write_bytes(whole[:len(whole) // 2])
    png = folder / "picture.glb"
    png.write_bytes(tiny_png())
    empty = folder / "empty.glb"
    empty.write_bytes(b"")
    return {"truncated": truncated, "png": png, "no skin": unskinned_file(folder / "plain.glb"), "empty": empty}


@pytest.mark.parametrize("command", ["simplify", "lod", "inspect"])
def test_bad_files_exit_1_with_one_line(tmp_path, capsys, command):
    for what, path in bad_inputs(tmp_path).items():
        digest = sha256(path)
        argv = {"simplify": ["simplify", path, "-o", tmp_path / "out.glb", "--ratio", "0.5"],
                "lod": ["lod", path, "-o", tmp_path / "out.glb", "--ratios", "0.5"],
                "inspect": ["inspect", path]}[command]
        code, _, err = run_cli(capsys, *argv)
        assert code == 1, (what, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("skinlod: error: "), (what, err)
        assert "Traceback" not in err
        assert sha256(path) == digest
    assert not list(tmp_path.glob("out*.glb"))


def test_missing_file_and_no_skin_messages(tmp_path, capsys):
    code, _, err = run_cli(capsys, "lod", tmp_path / "nope.glb", "-o", tmp_path / "out.glb")
    assert code == 1 and err.strip() == f"skinlod: error: {tmp_path / 'nope.glb'}: no such file"
    plain = unskinned_file(tmp_path / "plain.glb")
    code, _, err = run_cli(capsys, "simplify", plain, "-o", tmp_path / "out.glb", "--ratio", "0.5")
    assert code == 1 and "no skinned mesh" in err


@pytest.mark.parametrize("argv", [
    ["simplify", "{src}", "-o", "{out}", "--ratio", "0"],
    ["simplify", "{src}", "-o", "{out}", "--ratio", "2"],
    ["lod", "{src}", "-o", "{out}", "--ratios", "0.5,0"],
    ["lod", "{src}", "-o", "{out}", "--ratios", "2"],
    ["simplify", "{src}", "-o", "{out}", "--target-faces", "0"],
    ["simplify", "{src}", "-o", "{out}"],  # neither --ratio nor --target-faces
    ["lod", "{src}", "-o", "{out}", "--max-influences", "17"],
    ["lod", "{src}", "-o", "{out}", "--ratios", "0.1,0.5"],  # levels come finest first
    ["lod", "{src}", "-o", "{out}", "--ratios", "0.5,,0.2"],
    ["lod", "{src}", "-o", "{out}", "--rat", "0.5"],  # no abbreviation of --ratios
    ["simplify", "{src}", "-o", "{out}", "--ratios", "0.5,0.25"],  # simplify writes one level
    ["simplify", "{src}", "-o", "{out}", "--ratio", "0.5", "--poses", "anim:0"],
    ["simplify", "{src}", "-o", "{out}", "--ratio", "0.5", "--poses", "foo:3"],
    ["simplify", "{src}", "-o", "{out}", "--ratio", "0.5", "--poses", "random:4:400"],
    ["simplify", "{src}", "-o", "{out}", "--ratio", "0.5", "--poses", "random:4:45:-1"],
    ["evaluate", "{src}", "{src}", "--poses", "anim"],
    ["simplify", "{src}", "-o", "{out}", "--ratio", "0.5", "--crease-angle", "500"],
    ["simplify", "{src}", "-o", "{out}", "--ratio", "0.5", "--importance-color", "TEXCOORD_0:r=10"],
    ["simplify", "{src}", "-o", "{out}", "--ratio", "0.5", "--attributes", "solved", "--ignore-seams"],
])
def test_bad_usage_exits_2(tmp_path, capsys, argv):
    source = skinned_strip(tmp_path / "strip.glb")
    digest = sha256(source)
    code, _, err = run_cli(capsys, *[a.format(src=source, out=tmp_path / "out.glb") for a in argv])
    assert code == 2
    # one line naming the problem, then where to look (not the whole usage block)
    lines = err.strip().splitlines()
    assert len(lines) == 2 and lines[0].startswith("skinlod") and "error:" in lines[0], err
    assert lines[1].startswith("(see 'skinlod")
    assert sha256(source) == digest and not list(tmp_path.glob("out*"))


def test_output_equal_to_input_is_refused(tmp_path, capsys):
    source = tmp_path / "strip.glb"
    skinned_strip(source)
    digest = sha256(source)
    for argv in (["simplify", source, "-o", source, "--ratio", "0.5"],
                 ["lod", source, "-o", source, "--ratios", "0.5", "--layout", "single"],
                 ["simplify", source, "-o", tmp_path / "." / "strip.glb", "--ratio", "0.5"],
                 ["simplify", source, "-o", tmp_path / "out.glb", "--ratio", "0.5", "--timings-json", source]):
        code, _, err = run_cli(capsys, *argv)
        assert code == 1, argv
        assert err.startswith("skinlod: error: ") and len(err.strip().splitlines()) == 1
        assert sha256(source) == digest
    assert sorted(p.name for p in tmp_path.iterdir()) == ["strip.glb"]


def test_lod_named_like_the_input_writes_only_the_level_files(tmp_path, capsys):
    """-o input.glb with one file per level writes input_LOD0.., never input.glb itself: allowed."""
    source = tmp_path / "strip.glb"
    skinned_strip(source)
    digest = sha256(source)
    code, _, err = run_cli(capsys, "lod", source, "-o", source, "--ratios", "0.5", "-q")
    assert code == 0, err
    assert sha256(source) == digest
    assert sorted(p.name for p in tmp_path.iterdir()) == ["strip.glb", "strip_LOD0.glb", "strip_LOD1.glb"]


def test_output_inside_a_file_is_a_clear_error(tmp_path, capsys):
    source = skinned_strip(tmp_path / "strip.glb")
    code, _, err = run_cli(capsys, "simplify", source, "-o", tmp_path / "strip.glb" / "x.glb", "--ratio", "0.5")
    assert code == 1 and "is a file, not a folder" in err and len(err.strip().splitlines()) == 1


def test_budget_notes_only_when_a_level_is_really_off(capsys):
    """RiggedSimple at 10 %: 18 triangles for 19 (a closed mesh loses two per collapse) is on budget;
    a weight on an attribute the file lacks is reported, not silently dropped."""
    from conftest import SLOW, data_file, require_program, slow_cases

    source = data_file("khronos/RiggedSimple.glb")
    code, out, _ = run_cli(capsys, "lod", source, "-o", "/dev/null/unused.glb", "--ratios", "0.5,0.1")
    assert code == 1  # /dev/null is not a folder: refused before any work
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        code, out, err = run_cli(capsys, "lod", source, "-o", f"{tmp}/r.glb", "--ratios", "0.5,0.1",
                                 "--attribute-weight", "COLOR_0=0.3")
    assert code == 0, err
    assert "could not remove more" not in out
    assert "attribute weight of COLOR_0 has no effect: no mesh has a COLOR_0 attribute" in out


@pytest.mark.parametrize("command", ["simplify", "lod", "inspect", "evaluate", "demo"])
def test_help_of_every_command(capsys, command):
    code, out, _ = run_cli(capsys, command, "--help")
    assert code == 0
    assert "examples:" in out and f"skinlod {command}" in out


def test_top_level_help_and_no_command(capsys):
    code, out, _ = run_cli(capsys, "--help")
    assert code == 0 and "simplify" in out and "lod" in out and "inspect" in out
    code, _, _ = run_cli(capsys)
    assert code == 2


# ---------------------------------------------------------------------------------------------- evaluate

def test_evaluate_compares_files_and_methods(tmp_path, capsys):
    source = data_file("khronos/CesiumMan.glb")
    ours, static = tmp_path / "ours.glb", tmp_path / "static.glb"
    assert run_cli(capsys, "simplify", source, "-o", ours, "--ratio", "0.25", "-q")[0] == 0
    assert run_cli(capsys, "simplify", source, "-o", static, "--ratio", "0.25", "-q", "--method", "static")[0] == 0
    code, out, _ = run_cli(capsys, "evaluate", source, ours, static, "--json", "--plot", tmp_path / "e.png")
    assert code == 0
    table = json.loads(out)
    errors = {Path(f["file"]).name: f["meshes"][0] for f in table["files"]}
    assert errors["ours.glb"]["simplified_faces"] == errors["static.glb"]["simplified_faces"]
    assert len(errors["ours.glb"]["rms_percent"]) == 32  # held-out frames
    assert errors["ours.glb"]["mean_rms_percent"] < errors["static.glb"]["mean_rms_percent"]
    assert (tmp_path / "e.png").stat().st_size > 0
    code, out, _ = run_cli(capsys, "evaluate", source, ours)
    assert code == 0 and "ours.glb" in out and "RMS" in out


def test_evaluate_refuses_another_skeleton(capsys):
    code, _, err = run_cli(capsys, "evaluate", data_file("khronos/Fox.glb"), data_file("khronos/CesiumMan.glb"))
    assert code == 1
    assert err.startswith("skinlod: error:") and "different skeleton" in err


def test_seam_importance_and_lock_options(tmp_path, capsys):
    source = data_file("khronos/Fox.glb")
    out = tmp_path / "fox.glb"
    code, _, _ = run_cli(capsys, "lod", source, "-o", out, "--ratios", "0.25", "--importance", "b_Head_05=4",
                         "--lock-joints", "b_Tail01_012", "--crease-angle", "60", "-q")
    assert code == 0
    assert_valid_gltf(tmp_path / "fox_LOD1.glb")

    def level(name, *options, source=source, ratio="0.25"):
        """LOD1's bytes and the run's stdout, written to tmp_path/name."""
        code, stdout, err = run_cli(capsys, "lod", source, "-o", tmp_path / name / "x.glb", "--ratios", ratio, *options)
        assert code == 0, err
        return (tmp_path / name / "x_LOD1.glb").read_bytes(), stdout

    # Each option reaches the core: on a file where it applies, it changes the level.
    assert level("ignore", "--ignore-seams")[0] != level("default")[0]  # the Fox's UV seams
    male = data_file("rocketbox/Male_Adult_08.glb")  # 36 open border edges (the Fox has none)
    assert level("free", "--free-borders", source=male)[0] != level("male", source=male)[0]
    # With the seams as walls the Fox stalls (at 84 triangles) on the way to 6: released by default, not
    # with --no-relax-seams, which stops where the default run released them.
    _, relaxed = level("relaxed", "--hard-seams", "-v", ratio="0.01")
    _, stalled = level("stalled", "--hard-seams", "--no-relax-seams", ratio="0.01")
    stop = int(re.search(r"x_LOD1\.glb: (\d+) triangles", stalled).group(1))
    assert "x_LOD1.glb: 6 triangles" in relaxed and f"seam corners released at {stop} faces" in relaxed, relaxed
    assert stop > 10 * 6, stalled
    code, _, err = run_cli(capsys, "lod", source, "-o", out, "--lock-joints", "nosuchjoint", "-q")
    assert code == 1 and "no joint named 'nosuchjoint'" in err
    code, _, err = run_cli(capsys, "lod", source, "-o", out, "--importance", "head")
    assert code == 2 and "JOINT=FACTOR" in err


def test_evaluate_an_msft_lod_file_measures_every_mesh_and_level(tmp_path, capsys):
    """RobotExpressive in one file (--layout single): level 0 keeps the names, levels 1.. are
    <name>_LOD<i>; evaluate reports the two skinned hands and the 12 rigid parts (posed with the joint
    that carries them) at both levels, then the whole file per level, and says what it measures."""
    source = data_file("threejs/RobotExpressive.glb")
    out = tmp_path / "robot.glb"
    code, _, err = run_cli(capsys, "lod", source, "-o", out, "--ratios", "0.5", "--layout", "single", "-q")
    assert code == 0, err
    code, stdout, err = run_cli(capsys, "evaluate", source, out, "--poses", "random:2", "--plot",
                                tmp_path / "new" / "plot.png")
    assert code == 0, err
    lines = stdout.splitlines()
    assert lines[0].startswith("errors in % of each original mesh's rest bounding-box diagonal")
    assert any(line.startswith("test poses (skin 0): pose spec 'random:2'") for line in lines)
    rows = {line.split()[1]: line.split()[2] for line in lines if line.startswith("robot.glb") and len(line.split()) == 8}
    assert rows["Hand.R"] == rows["Hand.L_LOD1"] == "skinned"
    assert rows["Head"] == rows["Head_LOD1"] == rows["Foot.L_LOD1"] == "rigid"
    assert len(rows) == 28, rows
    whole = [line.split() for line in lines[lines.index(next(x for x in lines if x.startswith("whole file"))) + 2:]
             if line.startswith("robot.glb")]
    assert [w[1] for w in whole] == ["0", "1"] and whole[0][2] == "3237"
    assert abs(int(whole[1][2]) - 1618) <= 0.02 * 1618
    assert float(whole[0][3]) < 1e-6 < float(whole[1][3]) < 1.0  # level 0 is the input itself
    assert (tmp_path / "new" / "plot.png").exists()

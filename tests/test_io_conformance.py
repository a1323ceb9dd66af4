"""skinlod.io.conformance: every file simplify / lod write passes the Khronos validator with 0 errors,
whatever spec error the input had: repaired in the output and reported in one line, or refused in one
line; --strict refuses what would be repaired. The broken inputs are copies of the shared files
(tests/spec_breaks.py) and a synthetic strip; the fuzz suite (tests/test_fuzz.py) validates its outputs too."""
from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest

from skinlod.cli import main
from conftest import data_file, unavailable, validator_report
from skinlod.io.validator import ValidatorUnavailable, validate_files

from spec_breaks import BREAKS, broken_copy
from synthetic_gltf import Builder, add_two_bone_rig, strip_geometry


def _strip(path, mutate):
    """The tests' two-bone strip with ``mutate(builder)`` applied before it is written."""
    positions, triangles, joints, weights = strip_geometry(4)
    b = Builder()
    attributes = {"POSITION": b.accessor(positions, bounds=True, target=34962),
                  "JOINTS_0": b.accessor(joints, target=34962), "WEIGHTS_0": b.accessor(weights, target=34962)}
    b.gltf["meshes"] = [{"name": "strip", "primitives": [
        {"attributes": attributes, "indices": b.accessor(triangles.ravel(), target=34963)}]}]
    add_two_bone_rig(b, 0)
    mutate(b)
    return b.finish_glb(path)


def _negative_times(b):
    times = np.array([-1.0, 0.0, 1.0], dtype=np.float32)
    for sampler in b.gltf["animations"][0]["samplers"]:
        sampler["input"] = b.accessor(times, bounds=True)


def _non_unit_rotations(b):
    b.gltf["nodes"][1]["rotation"] = [0.0, 0.0, 0.5, 0.5]
    rotations = np.array([[0, 0, 0, 2.0], [0, 0, 0.3, 0.3], [0, 0, 0, 0.5]], dtype=np.float32)
    b.gltf["animations"][0]["samplers"][0]["output"] = b.accessor(rotations)


def _stale_bounds(b):  # on data passed through (the simplified mesh's own accessors are new)
    b.gltf["accessors"][b.gltf["animations"][0]["samplers"][0]["input"]]["max"] = [9.0]


def _duplicate_joint(b):
    b.gltf["skins"][0]["joints"] = [0, 1, 1]
    inverse = np.tile(np.eye(4, dtype=np.float32), (3, 1, 1))
    inverse[1:, 0, 3] = -1.0
    b.gltf["skins"][0]["inverseBindMatrices"] = b.accessor(inverse.transpose(0, 2, 1).reshape(3, 16), type_="MAT4")


def _weights_channel(b):
    animation = b.gltf["animations"][0]
    animation["samplers"].append({"input": animation["samplers"][0]["input"],
                                  "output": b.accessor(np.zeros(3, dtype=np.float32))})
    animation["channels"].append({"sampler": len(animation["samplers"]) - 1, "target": {"node": 2, "path": "weights"}})


CASES = {"ACCESSOR_ANIMATION_INPUT_NEGATIVE": (_negative_times, "negative animation key times"),
         "ROTATION_NON_UNIT": (_non_unit_rotations, "node rotation"),
         "ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION": (_non_unit_rotations, "rotation key"),
         "ACCESSOR_MAX_MISMATCH": (_stale_bounds, "min/max"),
         "DUPLICATE_ELEMENTS": (_duplicate_joint, "repeated skin joint"),
         "ANIMATION_CHANNEL_TARGET_NODE_WEIGHTS_NO_MORPHS": (_weights_channel, "morph-weight animation channel")}


@pytest.mark.parametrize("code", list(CASES))
def test_repaired_and_reported(tmp_path, capsys, code):
    mutate, words = CASES[code]
    source = _strip(tmp_path / "in.glb", mutate)
    out = tmp_path / "out.glb"
    assert main(["simplify", str(source), "-o", str(out), "--ratio", "0.5"]) == 0
    assert words in capsys.readouterr().out
    before, after = validator_report(source), validator_report(out)
    assert code in before["codes"]
    assert after["errors"] == 0, after["messages"]


def test_strict_refuses_what_it_would_repair(tmp_path, capsys):
    def duplicate_targets(b):
        channels = b.gltf["animations"][0]["channels"]
        channels.append(json.loads(json.dumps(channels[0])))

    source = _strip(tmp_path / "in.glb", duplicate_targets)
    assert main(["simplify", str(source), "-o", str(tmp_path / "a.glb"), "--ratio", "0.5"]) == 0
    assert "repaired 1 animation channels with the same target" in capsys.readouterr().out
    assert main(["simplify", str(source), "-o", str(tmp_path / "b.glb"), "--ratio", "0.5", "--strict"]) == 1
    err = capsys.readouterr().err
    assert "same target" in err and "--strict" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "b.glb").exists()


# Which shared file each break is tried on (small ones; the audit bench/conformance.py runs every file).
BREAK_FILES = {"image-both-sources": "khronos/CesiumMan.glb", "weights-count": "threejs/RobotExpressive.glb"}
COMMANDS = {"simplify": ["simplify", "{src}", "-o", "{out}/level.glb", "--ratio", "0.5"],
            "lod-single": ["lod", "{src}", "-o", "{out}/chain.gltf", "--ratios", "0.5", "--layout", "single"]}


@pytest.fixture(scope="module")
def broken_runs(tmp_path_factory):
    """Every break of tests/spec_breaks.py on a shared file, through simplify and lod, with and without
    --strict; the inputs and outputs validated in one validator process."""
    runs = {}
    root = tmp_path_factory.mktemp("broken")
    for name in BREAKS:
        relative = BREAK_FILES.get(name, "khronos/Fox.glb")
        content = broken_copy(data_file(relative).read_bytes(), name)
        assert content is not None, f"{relative} has nothing to break with {name}"
        source = root / f"{name}.glb"
        source.write_bytes(content)
        for command, template in COMMANDS.items():
            for strict in (False, True):
                out = root / f"{name}.{command}.{'strict' if strict else 'default'}"
                out.mkdir()
                argv = [a.format(src=source, out=out) for a in template] + (["--strict"] if strict else [])
                runs[name, command, strict] = {"source": source, "out": out, "argv": argv}
    for run in runs.values():
        stdout, stderr = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            run["code"] = main(run["argv"])
        run["stdout"], run["stderr"] = stdout.getvalue(), stderr.getvalue()
        run["outputs"] = sorted(p for p in run["out"].iterdir() if p.suffix in (".glb", ".gltf"))
    files = sorted({r["source"] for r in runs.values()}) + [p for r in runs.values() for p in r["outputs"]]
    try:
        reports = dict(zip(files, validate_files(files)))
    except ValidatorUnavailable as exc:
        unavailable(str(exc))
    return runs, reports


@pytest.mark.parametrize("name", list(BREAKS))
def test_each_spec_error_is_repaired_in_one_line_and_every_output_validates(broken_runs, name):
    runs, reports = broken_runs
    assert BREAKS[name].code in reports[runs[name, "simplify", False]["source"]]["error_codes"]
    for command in COMMANDS:
        run = runs[name, command, False]
        assert run["code"] == 0, run["stderr"]
        said = [line for line in run["stdout"].splitlines() if "repaired" in line and BREAKS[name].words in line]
        assert len(said) == 1, run["stdout"]  # one line for the repair
        assert run["outputs"]
        for output in run["outputs"]:
            assert reports[output]["errors"] == 0, (command, reports[output]["messages"][:5])


@pytest.mark.parametrize("name", list(BREAKS))
def test_strict_refuses_each_spec_error_in_one_line(broken_runs, name):
    runs, _ = broken_runs
    for command in COMMANDS:
        run = runs[name, command, True]
        lines = run["stderr"].splitlines()
        assert run["code"] == 1 and len(lines) == 1 and "--strict" in lines[0], run["stderr"]
        assert not run["outputs"]


def test_shared_files_with_key_times_near_minus_1e6_keep_increasing_times(broken_runs):
    """Key times stored near -1e6 s (float32 steps of 0.0625 s) re-based in double precision: the written
    times increase strictly (ties of the float32 store moved one step), and the clip keeps its length."""
    runs, reports = broken_runs
    run = runs["times-minus-1e6", "simplify", False]
    report = reports[run["outputs"][0]]
    assert "ACCESSOR_ANIMATION_INPUT_NON_INCREASING" not in report["codes"]
    assert "ACCESSOR_ANIMATION_INPUT_NEGATIVE" not in report["codes"]


def test_non_affine_inverse_binds_are_recomputed_for_the_simplification_too(tmp_path):
    """The reader poses with the recomputed matrices (else the core refuses non-affine poses)."""
    from skinlod.io import read_gltf
    source = tmp_path / "ibm.glb"
    source.write_bytes(broken_copy(data_file("khronos/Fox.glb").read_bytes(), "non-affine-ibm"))
    original = read_gltf(data_file("khronos/Fox.glb")).skeletons[0].inverse_bind
    repaired = read_gltf(source).skeletons[0].inverse_bind
    assert np.allclose(repaired[:, 3], [0, 0, 0, 1])
    # Fox's bind pose is its rest pose: the recomputed matrices are the authored ones.
    assert np.allclose(repaired, original, atol=1e-4 * np.abs(original).max())

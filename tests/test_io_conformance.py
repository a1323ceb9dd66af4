"""skinlod.io.conformance: validator errors of the input that skinlod can repair are repaired in the output
and reported; the rest are warned about, or refused with --strict."""
from __future__ import annotations

import json

import numpy as np
import pytest

from skinlod.cli import main
from conftest import validator_report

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


def test_unrepaired_problems_warn_or_are_refused_with_strict(tmp_path, capsys):
    def duplicate_targets(b):
        channels = b.gltf["animations"][0]["channels"]
        channels.append(json.loads(json.dumps(channels[0])))

    source = _strip(tmp_path / "in.glb", duplicate_targets)
    assert main(["simplify", str(source), "-o", str(tmp_path / "a.glb"), "--ratio", "0.5"]) == 0
    assert "warning: animation 0 channel 2" in capsys.readouterr().err
    assert main(["simplify", str(source), "-o", str(tmp_path / "b.glb"), "--ratio", "0.5", "--strict"]) == 1
    err = capsys.readouterr().err
    assert "ANIMATION_DUPLICATE_TARGETS" in err and "--strict" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "b.glb").exists()

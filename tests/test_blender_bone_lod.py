"""Blender as a client of bone LOD output: Blender's glTF importer (bpy 5.0.1 from PyPI) binds every
level, each with its own reduced skin, to ONE armature of the whole skeleton, in the per-file and the
MSFT_lod layouts. Blender runs in a subprocess (its own interpreter state), on the levels the CLI wrote.

bpy comes with the development lock (requirements/ci.txt); a missing one is conftest's missing component.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import data_file, require_bpy

REPO = Path(__file__).resolve().parents[1]

SCRIPT = r"""
import json, sys
import bpy
out = {}
for path in sys.argv[1:]:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=path)
    out[path] = {
        "armatures": {o.name: sorted(b.name for b in o.data.bones) for o in bpy.data.objects if o.type == "ARMATURE"},
        "meshes": {o.name: {"groups": sorted(g.name for g in o.vertex_groups), "faces": len(o.data.polygons),
                            "armature": [m.object.name for m in o.modifiers if m.type == "ARMATURE" and m.object]}
                   for o in bpy.data.objects if o.type == "MESH" and o.vertex_groups},
    }
print("RESULT" + json.dumps(out))
"""


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    require_bpy()
    from skinlod.cli import main

    source = data_file("rocketbox/Male_Adult_08.glb")
    folder = tmp_path_factory.mktemp("blender_bones")
    common = ["--ratios", "0.25,0.1", "--max-joints", "40,20", "--poses", "anim:8", "-q"]
    assert main(["lod", str(source), "-o", str(folder / "male.glb"), *common]) == 0
    assert main(["lod", str(source), "-o", str(folder / "single.glb"), "--layout", "single", *common]) == 0
    paths = [str(folder / f"male_LOD{i}.glb") for i in range(3)] + [str(folder / "single.glb")]
    proc = subprocess.run([sys.executable, "-c", SCRIPT, *paths], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    line = [x for x in proc.stdout.splitlines() if x.startswith("RESULT")][-1]
    return paths, json.loads(line[len("RESULT"):])


def test_every_level_is_bound_to_the_same_whole_armature(imported):
    from skinlod.io import read_gltf

    paths, result = imported
    source = read_gltf(data_file("rocketbox/Male_Adult_08.glb"))
    joints = sorted(source.skeletons[source.meshes[0].skin_index].joint_names)
    for path, budget in zip(paths[:3], (80, 40, 20)):
        scene = result[path]
        assert list(scene["armatures"].values()) == [joints]  # one armature, the whole skeleton
        (mesh,) = scene["meshes"].values()
        assert mesh["armature"] == list(scene["armatures"])
        assert len(mesh["groups"]) == budget and set(mesh["groups"]) <= set(joints)
    single = result[paths[3]]
    assert list(single["armatures"].values()) == [joints]
    groups = sorted(len(m["groups"]) for m in single["meshes"].values())
    assert groups == [20, 40, 80]  # all three levels, each with its own joints, one armature
    assert all(m["armature"] == list(single["armatures"]) for m in single["meshes"].values())

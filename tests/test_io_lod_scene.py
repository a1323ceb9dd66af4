"""--layout single in Blender (bpy from PyPI): level 0 shows, the other levels are imported hidden, and
every rigid part's levels stay on their bone at level 0's place; the file still validates."""
from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import shared_data_dir
from skinlod.cli import main

BLENDER_SCRIPT = r"""
import json, sys
import bpy
from mathutils import Vector
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=sys.argv[1])
layer = bpy.context.view_layer
def centre(obj):
    depsgraph = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(depsgraph)
    mesh = ev.to_mesh()
    points = [ev.matrix_world @ v.co for v in mesh.vertices]
    ev.to_mesh_clear()
    return [sum(p[i] for p in points) / len(points) for i in range(3)] if points else None
facts = {"visible": sorted(o.name for o in bpy.data.objects if o.type == "MESH" and o.visible_get()),
         "meshes": {}}
for o in bpy.data.objects:
    if o.type != "MESH":
        continue
    arm = [m for m in o.modifiers if m.type == "ARMATURE"]
    facts["meshes"][o.name] = {"parent_type": o.parent_type if o.parent else None,
                               "parent_bone": o.parent_bone or None,
                               "armature": arm[0].object.name if arm and arm[0].object else None,
                               "groups": [g.name for g in o.vertex_groups][:2]}
# Show the hidden levels to measure where they are.
def unexclude(children):
    for c in children:
        c.exclude = False
        unexclude(c.children)
unexclude(layer.layer_collection.children)
layer.update()
for name, info in facts["meshes"].items():
    info["centre"] = centre(bpy.data.objects[name])
print("FACTS" + json.dumps(facts))
"""


def _robot() -> Path:
    path = shared_data_dir() / "threejs" / "RobotExpressive.glb"
    if not path.is_file():
        if os.environ.get("CI") == "true":
            pytest.fail(f"{path} is missing (CI needs the shared data)")
        pytest.skip(f"third-party data file not available: {path}")
    return path


def _need_bpy() -> None:
    if importlib.util.find_spec("bpy") is None:
        if os.environ.get("CI") == "true":
            pytest.fail("bpy (Blender as a Python module, PyPI) is not installed")
        pytest.skip("bpy is not installed")


@pytest.fixture(scope="module")
def blender_facts(tmp_path_factory):
    _need_bpy()
    out = tmp_path_factory.mktemp("single") / "robot.glb"
    assert main(["lod", str(_robot()), "-o", str(out), "--ratios", "0.5,0.25", "--layout", "single", "-q"]) == 0
    done = subprocess.run([sys.executable, "-c", BLENDER_SCRIPT, str(out)], capture_output=True, text=True, timeout=300)
    line = next((x for x in done.stdout.splitlines() if x.startswith("FACTS")), None)
    assert line is not None, done.stderr[-2000:]
    return json.loads(line[5:])


def test_blender_shows_level_0_only(blender_facts):
    visible = blender_facts["visible"]
    assert visible and not [n for n in visible if "_LOD" in n]
    hidden = [n for n in blender_facts["meshes"] if "_LOD" in n]
    assert len(hidden) == 2 * len(visible)  # both coarser levels imported, hidden


def test_blender_rigid_levels_stay_on_their_bone(blender_facts):
    meshes = blender_facts["meshes"]
    rigid = {n: m for n, m in meshes.items() if "_LOD" not in n and m["parent_type"] == "BONE"}
    assert len(rigid) >= 10  # RobotExpressive: head, torso, limbs hang from joints
    for name, info in rigid.items():
        level0 = info["centre"]
        scale = max(1e-6, max(abs(c) for c in level0))
        for level in (1, 2):
            lod = meshes[f"{name}_LOD{level}"]
            assert lod["armature"] is not None and lod["groups"] == [info["parent_bone"]]
            offset = max(abs(a - b) for a, b in zip(lod["centre"], level0))
            assert offset < 0.05 * scale + 0.02, (name, level, lod["centre"], level0)

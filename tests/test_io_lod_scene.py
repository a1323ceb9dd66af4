"""--layout single in Blender (bpy from PyPI): level 0 shows, the other levels are imported hidden, and
every rigid part's levels are bound to the bone level 0 hangs from, where the glTF puts level 0.

Blender itself places RobotExpressive's bone-parented parts away from where the glTF (and three.js)
puts them once the clip poses them (its bone-parent import with the armature's x100 scale); the levels
follow the glTF, so they are compared with the glTF's level-0 place, computed here."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import data_file, require_bpy
from skinlod.cli import main
from skinlod.io import read_gltf
from skinlod.io.lod_scene import local_matrix
from skinlod.io.posing import skin_matrices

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
    # the bounding box's centre: a level keeps the part's extent, not its vertices' mean
    return [(min(p[i] for p in points) + max(p[i] for p in points)) / 2 for i in range(3)] if points else None
facts = {"visible": sorted(o.name for o in bpy.data.objects if o.type == "MESH" and o.visible_get()),
         "meshes": {}}
for o in bpy.data.objects:
    if o.type != "MESH":
        continue
    arm = [m for m in o.modifiers if m.type == "ARMATURE"]
    facts["meshes"][o.name] = {"parent_type": o.parent_type if o.parent else None,
                               "parent_bone": o.parent_bone or None,
                               "armature": arm[0].object.name if arm and arm[0].object else None,
                               "groups": sorted({o.vertex_groups[g.group].name for v in o.data.vertices
                                                 for g in v.groups if g.weight > 0})}
# Show the hidden levels to measure where they are.
def unexclude(children):
    for c in children:
        c.exclude = False
        unexclude(c.children)
unexclude(layer.layer_collection.children)
bpy.context.scene.frame_set(1)
for name, info in facts["meshes"].items():
    info["centre"] = centre(bpy.data.objects[name])
print("FACTS" + json.dumps(facts))
"""


def _robot() -> Path:
    return data_file("threejs/RobotExpressive.glb")


@pytest.fixture(scope="module")
def blender_facts(tmp_path_factory):
    require_bpy()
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


def _gltf_centres(path: Path) -> dict[str, list[float]]:
    """Bounding-box centre of every rigid part hanging from a joint at the first clip's start, as the glTF places it,
    in Blender's axes (x, -z, y)."""
    asset = read_gltf(path)
    doc = asset.gltf
    skin_index = sorted(asset.skeletons)[0]
    skeleton = asset.skeletons[skin_index]
    posed = skin_matrices(asset, skin_index, [(0, 0.0)])[0]
    out = {}
    for mesh in asset.rigid_meshes:
        node = mesh.node_indices[0]
        parent = next((p for p, n in enumerate(doc["nodes"]) if node in n.get("children", [])), None)
        if parent not in list(skeleton.joint_nodes):
            continue
        slot = list(skeleton.joint_nodes).index(parent)
        world = posed[slot] @ np.linalg.inv(skeleton.inverse_bind[slot]) @ local_matrix(doc["nodes"][node])
        placed = mesh.vertices @ world[:3, :3].T + world[:3, 3]
        c = (placed.min(axis=0) + placed.max(axis=0)) / 2
        out[doc["nodes"][node]["name"]] = [c[0], -c[2], c[1]]
    return out


def test_blender_rigid_levels_stay_on_their_bone(blender_facts):
    meshes = blender_facts["meshes"]
    rigid = {n: m for n, m in meshes.items() if "_LOD" not in n and m["parent_type"] == "BONE"}
    assert len(rigid) >= 10  # RobotExpressive: head, torso, limbs hang from joints
    centres = _gltf_centres(_robot())
    height = 4.0  # RobotExpressive is about 4.6 units tall in Blender
    for name, info in rigid.items():
        for level in (1, 2):
            lod = meshes[f"{name}_LOD{level}"]
            assert lod["armature"] == "RobotArmature" and lod["groups"] == [info["parent_bone"]], (name, lod)
            offset = max(abs(a - b) for a, b in zip(lod["centre"], centres[name]))
            assert offset < 0.03 * height, (name, level, lod["centre"], centres[name])

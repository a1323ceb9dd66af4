"""Runs inside Blender's Python module for tests/test_blender_addon.py and tests/test_blender_fbx.py.

bpy takes seconds to import and cannot be reset cleanly, so each test module runs this script once in
a subprocess and asserts on the JSON it writes:

    python tests/blender_driver.py addon ZIP OUT.json --files A.glb B.glb --ratios 0.5,0.25,0.1
    python tests/blender_driver.py make-fbx IN.glb OUT.fbx
    python tests/blender_driver.py inspect-fbx OUT.json A.fbx B.fbx ...
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import bpy
import numpy as np

from skinlod.blender.fbx import helper_objects
from skinlod.blender.lods import LodJob, held_out_poses
from skinlod.blender.asset import LodSettings
from skinlod.blender.scene import armature_modifier, deformed_meshes
from skinlod.evaluate import pose_errors, skin
from skinlod.io.posing import skin_matrices

# Shape key added to every source mesh before the operator runs: a lift of the top tenth of the
# mesh, the same for vertices at the same place (so it makes no new seam).
TEST_KEY = "skinlod_test_lift"


def clear_scene() -> None:
    for collection in (bpy.data.objects, bpy.data.meshes, bpy.data.armatures, bpy.data.actions,
                       bpy.data.materials, bpy.data.collections, bpy.data.images):
        for item in list(collection):
            collection.remove(item)


def object_arrays(obj, bone_names: list[str]) -> dict:
    """Rest vertices, triangles and (joints, weights) from the vertex groups of a mesh object."""
    mesh = obj.data
    mesh.calc_loop_triangles()
    n = len(mesh.vertices)
    co = np.empty(3 * n, dtype=np.float32)
    mesh.vertices.foreach_get("co", co)
    tris = np.empty(3 * len(mesh.loop_triangles), dtype=np.int32)
    mesh.loop_triangles.foreach_get("vertices", tris)
    index = {name: b for b, name in enumerate(bone_names)}
    group_bone = {g.index: index.get(g.name, -1) for g in obj.vertex_groups}
    joints, weights = np.zeros((n, 8), dtype=np.int64), np.zeros((n, 8))
    counts = np.zeros(n, dtype=np.int64)
    for v in mesh.vertices:
        for element in v.groups:
            if element.weight > 0 and group_bone.get(element.group, -1) >= 0:
                joints[v.index, counts[v.index]] = group_bone[element.group]
                weights[v.index, counts[v.index]] = element.weight
                counts[v.index] += 1
    sums = weights.sum(axis=1, keepdims=True)
    weights = np.where(sums > 0, weights / np.where(sums > 0, sums, 1.0), 0.0)  # Blender normalises
    return {"vertices": co.reshape(-1, 3).astype(np.float64), "faces": tris.reshape(-1, 3).astype(np.int64),
            "joints": joints, "weights": weights, "counts": counts}


def add_test_key(obj) -> None:
    co = np.array([v.co for v in obj.data.vertices])
    top = co[:, 2] > np.quantile(co[:, 2], 0.9)
    obj.shape_key_add(name="Basis", from_mix=False)
    key = obj.shape_key_add(name=TEST_KEY, from_mix=False)
    lifted = co + top[:, None] * np.array([0.0, 0.0, 0.02 * np.ptp(co[:, 2])])
    key.data.foreach_set("co", lifted.astype(np.float32).ravel())
    key.value = 0.0  # the rest shape is what skinlod poses; the LOD must carry the key and its value


def addon(args) -> dict:
    result = bpy.ops.extensions.package_install_files(filepath=args.zip, repo="user_default", enable_on_install=True)
    out = {"installed": "FINISHED" in result, "operator": hasattr(bpy.ops.object, "skinlod_generate_lods"),
           "files": {}}
    for path in args.files:
        clear_scene()
        bpy.ops.import_scene.gltf(filepath=path)
        scene = bpy.context.scene
        source = deformed_meshes(list(scene.objects))[0]
        armature = armature_modifier(source).object
        add_test_key(source)
        for obj in scene.objects:
            obj.select_set(obj == source)
        bpy.context.view_layer.objects.active = source
        scene.skinlod_lod.ratios = args.ratios
        status = bpy.ops.object.skinlod_generate_lods()
        job = LodJob.read(source, LodSettings(levels=[1.0]), scene)  # the same asset the operator built
        bones = job.bone_names
        lods = [o for o in scene.objects if o.name.startswith(source.name + "_LOD")]
        lods.sort(key=lambda o: o["skinlod_level"])
        action = armature.animation_data.action
        start, end = action.frame_range
        mid = int(round((start + end) / 2))
        scene.frame_set(mid)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        fps = scene.render.fps / scene.render.fps_base
        pose = skin_matrices(job.asset, 0, [(0, mid / fps)])
        original = job.asset.meshes[0]
        diagonal = float(np.linalg.norm(original.vertices.max(0) - original.vertices.min(0)))
        held_out = held_out_poses(job.asset, 32)
        entry = {"status": sorted(status), "source_triangles": len(original.faces), "levels": []}
        for obj in lods:
            arrays = object_arrays(obj, bones)
            evaluated = obj.evaluated_get(depsgraph)
            deformed = np.array([v.co for v in evaluated.to_mesh().vertices])
            evaluated.to_mesh_clear()
            ours = skin(arrays["vertices"], arrays["joints"], arrays["weights"], pose)[0]
            keys = obj.data.shape_keys
            lift = 0.0
            if keys is not None and TEST_KEY in keys.key_blocks:
                lifted = np.array([d.co for d in keys.key_blocks[TEST_KEY].data])
                lift = float(np.abs(lifted - arrays["vertices"]).max())
            modifier = armature_modifier(obj)
            errors = pose_errors(original, (arrays["vertices"], arrays["faces"], arrays["joints"], arrays["weights"]),
                                 held_out)
            entry["levels"].append({
                "name": obj.name, "collection": obj.users_collection[0].name, "triangles": len(arrays["faces"]),
                "armature": modifier.object.name if modifier else None, "parent": obj.parent.name if obj.parent else None,
                "max_groups": int(arrays["counts"].max()), "weight_sum_min": float(arrays["weights"].sum(1).min()),
                "weight_sum_max": float(arrays["weights"].sum(1).max()),
                "materials": [m.name for m in obj.data.materials], "uv_maps": [u.name for u in obj.data.uv_layers],
                "shape_keys": [k.name for k in keys.key_blocks] if keys else [], "lift": lift,
                "shape_key_values": [k.value for k in keys.key_blocks] if keys else [],
                "mid_frame_distance_percent": float(100 * np.linalg.norm(deformed - ours, axis=1).max() / diagonal),
                "error_shown": float(obj["skinlod_error_percent"]), "held_out_rms_percent": float(errors.mean_rms)})
        entry.update(armature=armature.name, parent=source.parent.name if source.parent else None,
                     materials=[m.name for m in source.data.materials], uv_maps=[u.name for u in source.data.uv_layers],
                     lift=0.02 * float(np.ptp(np.array([v.co for v in source.data.vertices])[:, 2])),
                     targets=[r.target for r in scene.skinlod_lod.results], mid_frame=mid)
        out["files"][Path(path).name] = entry
    return out


def make_fbx(args) -> dict:
    """An FBX with actions, as a user would export one from Blender (the glTF importer's bone-shape
    helper removed first, as the FBX path does)."""
    clear_scene()
    bpy.ops.import_scene.gltf(filepath=args.input)
    for helper in helper_objects(bpy.context.scene):
        bpy.data.objects.remove(helper)
    bpy.ops.export_scene.fbx(filepath=args.output, add_leaf_bones=False)
    return {}


def set_test_pose(armature) -> str:
    """The pose the geometry is compared in: the middle frame of the armature's action, or (no action)
    a fixed rotation of every bone by its name, the same in every file with those bones."""
    data = armature.animation_data
    if data is not None and data.action is not None:
        start, end = data.action.frame_range
        frame = int(round((start + end) / 2))
        bpy.context.scene.frame_set(frame)
        return f"frame {frame}"
    for i, bone in enumerate(sorted(armature.pose.bones, key=lambda b: b.name)):
        bone.rotation_mode = "XYZ"
        bone.rotation_euler = (0.3 * np.sin(i), 0.3 * np.cos(1.7 * i), 0.0)
    bpy.context.view_layer.update()
    return "bone rotations by name"


def world_positions(obj) -> np.ndarray:
    """(n, 3) the object's vertices as the scene deforms them now (modifiers applied), in world space."""
    evaluated = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    mesh = evaluated.to_mesh()
    co = np.empty(3 * len(mesh.vertices), dtype=np.float32)
    mesh.vertices.foreach_get("co", co)
    evaluated.to_mesh_clear()
    matrix = np.array(obj.matrix_world)
    co = co.reshape(-1, 3).astype(np.float64)
    return co @ matrix[:3, :3].T + matrix[:3, 3]


def inspect_fbx(args) -> dict:
    """Per file: objects, bones, actions, and per deformed mesh its counts and groups; its triangles and
    world-space vertices at rest and in the test pose go to ``OUT.npz`` (keys ``file|mesh|what``)."""
    out, geometry = {}, {}
    for path in args.files:
        clear_scene()
        bpy.ops.import_scene.fbx(filepath=path)
        scene = bpy.context.scene
        name = Path(path).name
        armatures = [o for o in scene.objects if o.type == "ARMATURE"]
        meshes = {}
        for obj in deformed_meshes(list(scene.objects)):
            bones = [b.name for b in armature_modifier(obj).object.data.bones]
            arrays = object_arrays(obj, bones)
            meshes[obj.name] = {"triangles": len(arrays["faces"]), "max_groups": int(arrays["counts"].max()),
                                "weight_sum_min": float(arrays["weights"].sum(1).min()),
                                "armature": armature_modifier(obj).object.name}
            geometry[f"{name}|{obj.name}|faces"] = arrays["faces"]
        for armature in armatures:
            armature.data.pose_position = "REST"
        bpy.context.view_layer.update()
        for obj in deformed_meshes(list(scene.objects)):
            geometry[f"{name}|{obj.name}|rest"] = world_positions(obj)
        poses = []
        for armature in armatures:
            armature.data.pose_position = "POSE"
            poses.append(set_test_pose(armature))
        for obj in deformed_meshes(list(scene.objects)):
            geometry[f"{name}|{obj.name}|posed"] = world_positions(obj)
        out[name] = {
            "objects": sorted(o.name for o in scene.objects),
            "bones": sorted(b.name for a in armatures for b in a.data.bones),
            "actions": {a.name: list(a.frame_range) for a in bpy.data.actions}, "meshes": meshes, "pose": poses}
    np.savez(Path(args.out).with_suffix(".npz"), **geometry)
    return out


def main() -> int:
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="job", required=True)
    p = sub.add_parser("addon")
    p.add_argument("zip")
    p.add_argument("out")
    p.add_argument("--files", nargs="+", required=True)
    p.add_argument("--ratios", required=True)
    p = sub.add_parser("make-fbx")
    p.add_argument("input")
    p.add_argument("output")
    p = sub.add_parser("inspect-fbx")
    p.add_argument("out")
    p.add_argument("files", nargs="+")
    args = parser.parse_args()
    result = {"addon": addon, "make-fbx": make_fbx, "inspect-fbx": inspect_fbx}[args.job](args)
    if hasattr(args, "out"):
        Path(args.out).write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

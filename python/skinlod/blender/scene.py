"""Blender objects <-> skinlod arrays, through ``foreach_get`` / ``foreach_set`` (imports ``bpy``).

Reading: an armature-deformed mesh object -> :class:`~skinlod.blender.asset.BlenderMesh`, its armature
and actions -> :class:`~skinlod.blender.asset.BlenderArmature` (each action baked by evaluating the
scene at its frames, so constraints and drivers count as Blender plays them). Writing: one LOD level
(:class:`~skinlod.io.MeshGeometry`) -> a new object bound to the same armature with an Armature
modifier, vertex groups of the solved weights, the materials, UVs, colours and shape keys.
"""
from __future__ import annotations

import math
from typing import Callable, Sequence

import bpy
import numpy as np

from skinlod.errors import InputError
from skinlod.io import MeshGeometry, SkinnedMesh

from .asset import UNWEIGHTED_JOINT, BlenderArmature, BlenderClip, BlenderMesh, influence_arrays

# Frames baked per action at most (evenly thinned beyond: 600 frames is 20 s at 30 fps).
MAX_BAKED_FRAMES = 600
# Source corners whose normals differ by more than this (degrees) make a hard edge of the LOD.
HARD_EDGE_DEG = 1.0


def armature_modifier(obj):
    """The first enabled Armature modifier of ``obj`` that names an armature, or None."""
    if obj is None or obj.type != "MESH":
        return None
    for modifier in obj.modifiers:
        if modifier.type == "ARMATURE" and modifier.object is not None and modifier.show_viewport:
            return modifier
    return None


def deformed_meshes(objects: Sequence) -> list:
    """The mesh objects of ``objects`` deformed by an armature (Armature modifier), in order."""
    return [o for o in objects if armature_modifier(o) is not None]


def _floats(collection, prop: str, count: int, width: int) -> np.ndarray:
    buffer = np.empty(count * width, dtype=np.float32)
    collection.foreach_get(prop, buffer)
    return buffer.reshape(count, width).astype(np.float64) if width > 1 else buffer.astype(np.float64)


def _ints(collection, prop: str, count: int, width: int = 1) -> np.ndarray:
    buffer = np.empty(count * width, dtype=np.int32)
    collection.foreach_get(prop, buffer)
    return buffer.reshape(count, width).astype(np.int64) if width > 1 else buffer.astype(np.int64)


def _matrices(collection, prop: str, count: int) -> np.ndarray:
    """(count,4,4) row-major matrices (Blender stores them column by column)."""
    return _floats(collection, prop, count, 16).reshape(count, 4, 4).transpose(0, 2, 1)


def read_mesh(obj, bone_names: Sequence[str]) -> BlenderMesh:
    """The data of mesh object ``obj`` (its own mesh, before modifiers) with bone groups of ``bone_names``."""
    mesh = obj.data
    mesh.calc_loop_triangles()
    n, c, m = len(mesh.vertices), len(mesh.loops), len(mesh.loop_triangles)
    positions = _floats(mesh.vertices, "co", n, 3)
    corner_vertex = _ints(mesh.loops, "vertex_index", c)
    triangles = _ints(mesh.loop_triangles, "loops", m, 3)
    material = _ints(mesh.loop_triangles, "material_index", m)
    attributes: dict[str, np.ndarray] = {}
    for i, layer in enumerate(mesh.uv_layers):
        attributes[f"TEXCOORD_{i}"] = _floats(layer.data, "uv", c, 2)
    for i, layer in enumerate(mesh.color_attributes):
        if layer.domain not in ("CORNER", "POINT"):
            continue
        values = _floats(layer.data, "color", len(layer.data), 4)
        attributes[f"COLOR_{i}"] = values if layer.domain == "CORNER" else values[corner_vertex]
    attributes["NORMAL"] = _floats(mesh.corner_normals, "vector", c, 3)

    bone_index = {name: b for b, name in enumerate(bone_names)}
    group_bone = {g.index: bone_index.get(g.name, -1) for g in obj.vertex_groups}
    all_groups = {g.index: g.name for g in obj.vertex_groups}
    rows, bones, weights, groups = [], [], [], {name: np.zeros(n) for name in all_groups.values()}
    for vertex in mesh.vertices:  # vertex group weights have no foreach_get
        for element in vertex.groups:
            name = all_groups.get(element.group)
            if name is None:
                continue
            groups[name][vertex.index] = element.weight
            bone = group_bone[element.group]
            if bone >= 0 and element.weight > 0:
                rows.append(vertex.index)
                bones.append(bone)
                weights.append(element.weight)
    joints, weight_table = influence_arrays(n, np.array(rows, dtype=np.int64), np.array(bones, dtype=np.int64),
                                            np.array(weights, dtype=np.float64))
    shape_keys = []
    if mesh.shape_keys is not None and len(mesh.shape_keys.key_blocks) > 1:
        basis = mesh.shape_keys.reference_key
        basis_co = _floats(basis.data, "co", n, 3)
        for block in mesh.shape_keys.key_blocks:
            if block != basis:
                shape_keys.append((block.name, _floats(block.data, "co", n, 3) - basis_co))
    uv_names = [f"TEXCOORD_{i}" for i in range(len(mesh.uv_layers))]
    textured = [m is not None and m.node_tree is not None and any(n.type == "TEX_IMAGE" for n in m.node_tree.nodes)
                for m in mesh.materials]
    return BlenderMesh(name=obj.name, material_texcoords=[set(uv_names) if t else set() for t in textured],
                       positions=positions, corner_vertex=corner_vertex, triangles=triangles,
                       triangle_material=material, corner_attributes=attributes, group_joints=joints,
                       group_weights=weight_table, shape_keys=shape_keys, vertex_groups=groups)


def _fcurves(action) -> list:
    """Every F-curve of ``action`` (layered actions of Blender 4.4+, or the older flat list)."""
    flat = getattr(action, "fcurves", None)
    if flat is not None and len(flat):
        return list(flat)
    out = []
    for layer in getattr(action, "layers", []):
        for strip in layer.strips:
            for bag in getattr(strip, "channelbags", []):
                out.extend(bag.fcurves)
    return out


def armature_actions(armature) -> list:
    """The armature's actions: the active one, those of its NLA strips, else every action animating
    one of its bones."""
    found = []
    data = armature.animation_data
    if data is not None:
        if data.action is not None:
            found.append(data.action)
        for track in data.nla_tracks:
            found += [s.action for s in track.strips if s.action is not None]
    if not found:
        bones = {b.name for b in armature.data.bones}
        found = [a for a in bpy.data.actions if any(_bone_of(f.data_path) in bones for f in _fcurves(a))]
    return list(dict.fromkeys(found))


def _bone_of(data_path: str) -> str | None:
    """The bone an F-curve path such as ``pose.bones["Hips"].rotation_quaternion`` animates."""
    prefix = 'pose.bones["'
    return data_path[len(prefix):].split('"]', 1)[0] if data_path.startswith(prefix) else None


def _action_frames(action) -> np.ndarray:
    """The frames to bake: the keys where they are at least one per frame (baked motion capture),
    else every frame and every key; at most MAX_BAKED_FRAMES, evenly thinned."""
    start, end = (float(x) for x in action.frame_range)
    keys = []
    for curve in _fcurves(action):
        co = np.empty(2 * len(curve.keyframe_points), dtype=np.float32)
        curve.keyframe_points.foreach_get("co", co)
        keys.append(co[0::2].astype(np.float64))
    frames = np.unique(np.concatenate([*keys, [start, end]]))
    whole = np.arange(math.ceil(start), math.floor(end) + 1, dtype=np.float64)
    if len(frames) < len(whole):
        frames = np.unique(np.concatenate([frames, whole]))
    frames = frames[(frames >= start) & (frames <= end)]
    if len(frames) > MAX_BAKED_FRAMES:
        frames = frames[np.round(np.linspace(0, len(frames) - 1, MAX_BAKED_FRAMES)).astype(np.int64)]
    return frames


def _assign(data, action) -> None:
    data.action = action
    slots = getattr(action, "slots", None)
    if slots is not None and len(slots) and getattr(data, "action_slot", True) is None:
        data.action_slot = slots[0]


def read_armature(armature, mesh_obj, scene, actions: Sequence | None = None,
                  progress: Callable[[str, int, int], None] | None = None) -> BlenderArmature:
    """Bones, rest matrices and the baked ``actions`` (default :func:`armature_actions`) of ``armature``,
    relative to ``mesh_obj``. The scene's frame and the armature's action are restored afterwards."""
    bones = armature.data.bones
    names = [b.name for b in bones]
    index = {name: i for i, name in enumerate(names)}
    parents = np.array([index[b.parent.name] if b.parent is not None else -1 for b in bones], dtype=np.int64)
    rest = _matrices(bones, "matrix_local", len(bones))
    mesh_from_armature = np.array(mesh_obj.matrix_world.inverted() @ armature.matrix_world, dtype=np.float64)
    result = BlenderArmature(bone_names=names, parents=parents, rest=rest, mesh_from_armature=mesh_from_armature)
    actions = armature_actions(armature) if actions is None else list(actions)
    if not actions:
        return result
    fps = scene.render.fps / scene.render.fps_base
    created = armature.animation_data is None  # actions found by their bone paths, not assigned
    data = armature.animation_data or armature.animation_data_create()
    rest_basis = [b.matrix_basis.copy() for b in armature.pose.bones] if created else []
    saved = (data.action, getattr(data, "action_slot", None), data.use_nla, scene.frame_current,
             scene.frame_subframe)
    pose_bones = armature.pose.bones
    # Meshes need not deform while the bones are sampled (a third of each frame's evaluation).
    deforming = [m for o in scene.objects if o.type == "MESH" for m in o.modifiers if m.show_viewport]
    try:
        for modifier in deforming:
            modifier.show_viewport = False
        data.use_nla = False  # the action alone, not blended with the NLA stack
        for a, action in enumerate(actions):
            _assign(data, action)
            frames = _action_frames(action)
            poses = np.empty((len(frames), len(names), 4, 4))
            for k, frame in enumerate(frames):
                whole = math.floor(frame)
                scene.frame_set(int(whole), subframe=float(frame - whole))
                poses[k] = _matrices(pose_bones, "matrix", len(names))
                if progress is not None and k % 16 == 0:
                    progress(f"action {action.name}", a * len(frames) + k, len(actions) * len(frames))
            result.clips.append(BlenderClip(name=action.name, times=frames / fps, poses=poses))
    finally:
        for modifier in deforming:
            modifier.show_viewport = True
        data.action = saved[0]
        if saved[1] is not None:
            data.action_slot = saved[1]
        data.use_nla = saved[2]
        scene.frame_set(saved[3], subframe=saved[4])
        if created:  # as it was: no animation data, the pose it had
            armature.animation_data_clear()
            for bone, basis in zip(armature.pose.bones, rest_basis):
                bone.matrix_basis = basis
    return result


# ---------------------------------------------------------------------------------------------- writing

def _corner_values(mesh: SkinnedMesh, geometry: MeshGeometry, name: str) -> np.ndarray:
    """(m*3, c) values of attribute ``name`` at every corner of the level."""
    if geometry.corner_attributes and name in geometry.corner_attributes:
        values = geometry.corner_attributes[name]
    else:
        values = mesh.wedge_attributes[name][geometry.face_wedges]
    return np.nan_to_num(values.reshape(-1, values.shape[-1]))


def _split_vertices(geometry: MeshGeometry, deltas: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(Blender vertex of every corner (m*3,), skinlod vertex of every Blender vertex): a vertex whose
    corners carry different shape-key deltas is split, as the source mesh's vertices were."""
    corner_vertex = geometry.faces.reshape(-1)
    if not deltas:
        used, inverse = np.unique(corner_vertex, return_inverse=True)
        return inverse.ravel(), used
    keys = np.concatenate([corner_vertex[:, None].astype(np.float64), *[d.reshape(-1, 3) for d in deltas]], axis=1)
    rows, inverse = np.unique(keys, axis=0, return_inverse=True)
    return inverse.ravel(), rows[:, 0].astype(np.int64)


def _sharp_edges(corner_vertex: np.ndarray, normals: np.ndarray, edges: np.ndarray, limit_deg: float) -> np.ndarray:
    """(e,) bool: the edges whose two faces' corners have normals differing by more than ``limit_deg``
    at one end (the source's hard edges). ``corner_vertex`` (m*3,), ``normals`` (m*3,3), ``edges`` (e,2)."""
    m = len(corner_vertex) // 3
    face_corner = np.arange(3 * m).reshape(m, 3)
    a, b = face_corner.ravel(), face_corner[:, [1, 2, 0]].ravel()
    va, vb = corner_vertex[a], corner_vertex[b]
    lo, hi = np.minimum(va, vb), np.maximum(va, vb)
    span = int(corner_vertex.max(initial=0)) + 1
    key = lo * span + hi
    order = np.argsort(key, kind="stable")
    key_sorted = key[order]
    pair = np.nonzero(key_sorted[1:] == key_sorted[:-1])[0]
    h0, h1 = order[pair], order[pair + 1]
    unit = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-30)

    def corner_at(h: np.ndarray, vertex: np.ndarray) -> np.ndarray:
        return np.where(va[h] == vertex, a[h], b[h])

    cos_limit = math.cos(math.radians(limit_deg))
    low_differs = np.sum(unit[corner_at(h0, lo[h0])] * unit[corner_at(h1, lo[h0])], axis=1) < cos_limit
    high_differs = np.sum(unit[corner_at(h0, hi[h0])] * unit[corner_at(h1, hi[h0])], axis=1) < cos_limit
    sharp_keys = key_sorted[pair][low_differs | high_differs]
    edge_keys = np.minimum(edges[:, 0], edges[:, 1]) * span + np.maximum(edges[:, 0], edges[:, 1])
    return np.isin(edge_keys, sharp_keys)


def write_lod(source, armature, data: BlenderMesh, mesh: SkinnedMesh, geometry: MeshGeometry, name: str,
              collection, bone_names: Sequence[str], normals: str = "recompute",
              crease_angle: float | None = None):
    """A new object ``name`` in ``collection``: the level's geometry where ``source`` is, deformed by
    ``armature`` (Armature modifier, vertex groups of the level's weights), with the source's
    materials, UV maps, colour attributes and shape keys."""
    deltas = [t["POSITION"] for t in (geometry.corner_morph_deltas or [])] if mesh.morph_targets else []
    if mesh.morph_targets and not deltas:  # corners copy their wedge's deltas
        deltas = [t["POSITION"][geometry.face_wedges] for t in mesh.morph_targets]
    corner_vertex, vertex_source = _split_vertices(geometry, deltas)
    m, n = len(geometry.faces), len(vertex_source)
    positions = np.asarray(geometry.vertices, dtype=np.float64)[vertex_source]
    out = bpy.data.meshes.new(name)
    out.vertices.add(n)
    out.vertices.foreach_set("co", positions.astype(np.float32).ravel())
    out.loops.add(3 * m)
    out.loops.foreach_set("vertex_index", corner_vertex.astype(np.int32))
    out.polygons.add(m)
    out.polygons.foreach_set("loop_start", np.arange(0, 3 * m, 3, dtype=np.int32))
    for material in source.data.materials:
        out.materials.append(material)
    if len(source.data.materials):
        out.polygons.foreach_set("material_index", np.asarray(geometry.face_primitive, dtype=np.int32))
    for i, layer in enumerate(source.data.uv_layers):
        uv = out.uv_layers.new(name=layer.name)
        uv.data.foreach_set("uv", _corner_values(mesh, geometry, f"TEXCOORD_{i}").astype(np.float32).ravel())
    for i, layer in enumerate(source.data.color_attributes):
        if f"COLOR_{i}" in mesh.wedge_attributes:
            color = out.color_attributes.new(name=layer.name, type=layer.data_type, domain="CORNER")
            color.data.foreach_set("color", _corner_values(mesh, geometry, f"COLOR_{i}").astype(np.float32).ravel())
    out.update(calc_edges=True)
    out.validate(clean_customdata=False)

    corner_normals = _corner_values(mesh, geometry, "NORMAL")
    if normals == "copy":
        out.normals_split_custom_set(corner_normals.tolist())
    else:
        out.shade_smooth()
        edges = np.empty(2 * len(out.edges), dtype=np.int32)
        out.edges.foreach_get("vertices", edges)
        sharp = _sharp_edges(corner_vertex, corner_normals, edges.reshape(-1, 2).astype(np.int64), HARD_EDGE_DEG)
        attribute = out.attributes.get("sharp_edge") or out.attributes.new("sharp_edge", "BOOLEAN", "EDGE")
        attribute.data.foreach_set("value", sharp)
        if crease_angle is not None:
            out.set_sharp_from_angle(angle=math.radians(crease_angle))

    obj = bpy.data.objects.new(name, out)
    collection.objects.link(obj)
    obj.parent = source.parent
    obj.parent_type = source.parent_type
    if source.parent_type == "BONE":
        obj.parent_bone = source.parent_bone
    obj.matrix_parent_inverse = source.matrix_parent_inverse.copy()
    obj.matrix_basis = source.matrix_basis.copy()

    joints = np.asarray(geometry.joints)[vertex_source]
    weights = np.asarray(geometry.weights)[vertex_source]
    groups = {}
    for b in np.unique(joints[weights > 0]):
        if bone_names[b] != UNWEIGHTED_JOINT:
            groups[int(b)] = obj.vertex_groups.new(name=bone_names[b])
    rows, slots = np.nonzero(weights > 0)
    for v, b, w in zip(rows.tolist(), joints[rows, slots].tolist(), weights[rows, slots].tolist()):
        group = groups.get(int(b))
        if group is not None:
            group.add([int(v)], float(w), "REPLACE")
    modifier = obj.modifiers.new("Armature", "ARMATURE")
    modifier.object = armature
    original = armature_modifier(source)
    modifier.use_deform_preserve_volume = original.use_deform_preserve_volume
    modifier.use_vertex_groups, modifier.use_bone_envelopes = True, False

    if deltas and source.data.shape_keys is not None:
        keys = source.data.shape_keys
        obj.shape_key_add(name=keys.reference_key.name, from_mix=False)
        blocks = [b for b in keys.key_blocks if b != keys.reference_key]
        for block, delta in zip(blocks, deltas):
            per_vertex = np.zeros((n, 3))
            per_vertex[corner_vertex] = delta.reshape(-1, 3)
            key = obj.shape_key_add(name=block.name, from_mix=False)
            key.data.foreach_set("co", (positions + per_vertex).astype(np.float32).ravel())
            key.value = block.value
    return obj


def lod_collection(scene, name: str):
    """The collection ``name`` in the scene (made and linked when missing)."""
    collection = bpy.data.collections.get(name)
    if collection is None:
        collection = bpy.data.collections.new(name)
    if collection.name not in scene.collection.children and collection != scene.collection:
        scene.collection.children.link(collection)
    return collection


def check_armature_modifier(obj) -> list[str]:
    """What of the Armature modifier skinlod does not reproduce, as report lines."""
    modifier = armature_modifier(obj)
    if modifier is None:
        raise InputError(f"object {obj.name!r} is not deformed by an armature (no Armature modifier)")
    notes = []
    if modifier.use_bone_envelopes:
        notes.append("bone envelopes are ignored (vertex groups only)")
    if modifier.use_deform_preserve_volume:
        notes.append("Preserve Volume is on: skinlod's error is measured with linear blend skinning")
    before = [mod.name for mod in obj.modifiers if mod.show_viewport][:list(obj.modifiers).index(modifier)]
    if before:
        notes.append(f"modifiers before the Armature modifier are not applied: {', '.join(before)}")
    return notes

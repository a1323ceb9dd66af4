"""Where the coarser MSFT_lod levels live in a one-file LOD chain, so that every importer shows level 0.

The LOD nodes go into a second glTF scene ("LOD levels", with the skeletons their skins use); the
default scene holds level 0 only:
viewers without MSFT_lod draw level 0, and Blender's importer puts a non-default scene in a collection
it excludes from the view layer (hidden, not deleted), where it would otherwise put scene-less nodes
at the world origin. A scene root has no parent, so a RIGID part's levels (a mesh hanging from a joint
node) are written skinned to that joint with the character's own skin, one influence of weight 1:
their vertices are moved into the joint's bind space (its inverse bind matrix, inverted, times the
part's local matrix), so they follow the bone exactly where level 0 is and an importer treats them
like the skinned levels (Blender: the same armature, an Armature modifier). A rigid part under a
plain node, or instanced twice, keeps its transform and no parent.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from .accessors import FLOAT, UNSIGNED_BYTE, UNSIGNED_SHORT

ARRAY_BUFFER = 34962
LOD_SCENE_NAME = "LOD levels (MSFT_lod)"


def local_matrix(node: dict) -> np.ndarray:
    """(4, 4) float64 local transform of a glTF node (matrix, or T x R x S)."""
    if "matrix" in node:
        return np.asarray(node["matrix"], dtype=np.float64).reshape(4, 4).T
    x, y, z, w = node.get("rotation", [0.0, 0.0, 0.0, 1.0])
    rotation = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    out = np.eye(4)
    out[:3, :3] = rotation * np.asarray(node.get("scale", [1.0, 1.0, 1.0]), dtype=np.float64)[None, :]
    out[:3, 3] = node.get("translation", [0.0, 0.0, 0.0])
    return out


def _add_skin_attributes(doc: dict, builder, mesh_index: int, slot: int, done: set[int]) -> None:
    """JOINTS_0 = (slot, 0, 0, 0) and WEIGHTS_0 = (1, 0, 0, 0) on every primitive of a rigid LOD mesh (once)."""
    if mesh_index in done:
        return
    done.add(mesh_index)
    for primitive in doc["meshes"][mesh_index]["primitives"]:
        count = doc["accessors"][primitive["attributes"]["POSITION"]]["count"]
        weights = np.zeros((count, 4), dtype=np.float32)
        weights[:, 0] = 1.0
        joints = np.zeros((count, 4), dtype=np.uint16 if slot > 255 else np.uint8)
        joints[:, 0] = slot
        primitive["attributes"]["JOINTS_0"] = builder.add(joints, "VEC4",
                                                          UNSIGNED_SHORT if slot > 255 else UNSIGNED_BYTE,
                                                          target=ARRAY_BUFFER)
        primitive["attributes"]["WEIGHTS_0"] = builder.add(weights, "VEC4", FLOAT, target=ARRAY_BUFFER)


def rigid_binding(asset, doc: dict, mesh) -> tuple[int, int, np.ndarray] | None:
    """(skin, joint slot in it, the matrix taking the part's vertices into that joint's bind space) for
    the levels of a rigid ``mesh`` hanging from a joint of a character's skin, or None."""
    if mesh.is_skinned or len(mesh.node_indices) != 1:
        return None
    node = mesh.node_indices[0]
    parent = next((p for p, n in enumerate(doc["nodes"]) if node in n.get("children", [])), None)
    for skin_index in sorted(asset.skeletons):
        skeleton = asset.skeletons[skin_index]
        hits = np.nonzero(np.asarray(skeleton.joint_nodes) == parent)[0]
        if parent is not None and len(hits):
            inverse_bind = np.asarray(skeleton.inverse_bind[hits[0]], dtype=np.float64)
            return skin_index, int(hits[0]), np.linalg.inv(inverse_bind) @ local_matrix(doc["nodes"][node])
    return None


def to_bind_space(geometry, matrix: np.ndarray):
    """A copy of a level's geometry with its vertices (and morph deltas, by the linear part) moved by
    ``matrix`` (4 x 4)."""
    vertices = np.asarray(geometry.vertices, dtype=np.float64) @ matrix[:3, :3].T + matrix[:3, 3]
    morph = None
    if geometry.corner_morph_deltas is not None:
        morph = [{name: np.asarray(d, dtype=np.float64) @ matrix[:3, :3].T for name, d in target.items()}
                 for target in geometry.corner_morph_deltas]
    return replace(geometry, vertices=vertices, corner_morph_deltas=morph)


def bind_rigid_levels(asset, doc: dict, mesh, levels: list, bindings: dict[int, tuple[int, int]]) -> list:
    """``levels`` with the coarser ones in their joint's bind space when ``mesh`` is a rigid part on a
    joint (recorded in ``bindings``: level-0 node -> skin, joint slot); else ``levels`` unchanged."""
    binding = rigid_binding(asset, doc, mesh)
    if binding is None:
        return levels
    bindings[mesh.node_indices[0]] = binding[:2]
    return levels[:1] + [to_bind_space(g, binding[2]) for g in levels[1:]]


def move_lods_to_their_scene(doc: dict, builder, chains: dict[int, list[int]],
                             bindings: dict[int, tuple[int, int]]) -> None:
    """Put every LOD node of ``chains`` (level-0 node -> LOD nodes) in a scene of their own, the default
    scene unchanged; ``bindings`` (level-0 node -> skin, joint slot): the rigid parts whose levels were
    moved into their joint's bind space, skinned to that joint of that skin here."""
    nodes = doc["nodes"]
    parents = {c: p for p, node in enumerate(nodes) for c in node.get("children", [])}
    skinned_meshes: set[int] = set()
    roots = []
    for node_index, lods in chains.items():
        if node_index in bindings:
            skin_index, slot = bindings[node_index]
            for lod in lods:
                for key in ("translation", "rotation", "scale", "matrix"):
                    nodes[lod].pop(key, None)
                nodes[lod]["skin"] = skin_index
                _add_skin_attributes(doc, builder, nodes[lod]["mesh"], slot, skinned_meshes)
        roots.extend(lods)
    if not roots:
        return
    # A skinned node must share a scene with its joints: the skeletons' root nodes are in both scenes
    # (what hangs from them, level 0 included, too; an importer shows each node once, from the default).
    skeleton_roots = []
    for skin_index in sorted({nodes[n]["skin"] for n in roots if "skin" in nodes[n]}):
        for joint in doc["skins"][skin_index].get("joints", []):
            top = joint
            while top in parents:
                top = parents[top]
            if top not in skeleton_roots:
                skeleton_roots.append(top)
    doc.setdefault("scene", 0)
    scenes = doc.setdefault("scenes", [{"nodes": [n for n in range(len(nodes)) if n not in parents and n not in roots]}])
    scenes.append({"name": LOD_SCENE_NAME, "nodes": skeleton_roots + roots})

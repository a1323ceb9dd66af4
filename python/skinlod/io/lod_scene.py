"""Where the coarser MSFT_lod levels live in a one-file LOD chain, so that every importer shows level 0.

The LOD nodes go into a second glTF scene ("LOD levels", with the skeletons their skins use); the
default scene holds level 0 only:
viewers without MSFT_lod draw level 0, and Blender's importer puts a non-default scene in a collection
it excludes from the view layer (hidden, not deleted), where it would otherwise put scene-less nodes
at the world origin. A scene root has no parent, so a RIGID part's levels (a mesh hanging from a joint
node) are written skinned to that joint, one influence of weight 1 with the part's own local matrix as
inverse bind matrix: they follow the bone exactly where level 0 is (Blender: an Armature modifier on
the same armature). A rigid part under a plain (non-joint) node keeps its transform and no parent.
"""
from __future__ import annotations

import numpy as np

from .accessors import FLOAT, UNSIGNED_BYTE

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


def _add_skin_attributes(doc: dict, builder, mesh_index: int, done: set[int]) -> None:
    """JOINTS_0 = 0 and WEIGHTS_0 = (1, 0, 0, 0) on every primitive of a rigid LOD mesh (once)."""
    if mesh_index in done:
        return
    done.add(mesh_index)
    for primitive in doc["meshes"][mesh_index]["primitives"]:
        count = doc["accessors"][primitive["attributes"]["POSITION"]]["count"]
        weights = np.zeros((count, 4), dtype=np.float32)
        weights[:, 0] = 1.0
        primitive["attributes"]["JOINTS_0"] = builder.add(np.zeros((count, 4), dtype=np.uint8), "VEC4", UNSIGNED_BYTE,
                                                          target=ARRAY_BUFFER)
        primitive["attributes"]["WEIGHTS_0"] = builder.add(weights, "VEC4", FLOAT, target=ARRAY_BUFFER)


def move_lods_to_their_scene(doc: dict, builder, chains: dict[int, list[int]]) -> None:
    """Put every LOD node of ``chains`` (level-0 node -> LOD nodes) in a scene of their own, the default
    scene unchanged; rigid parts' levels skinned to their joint (see the module docstring)."""
    nodes = doc["nodes"]
    parents = {c: p for p, node in enumerate(nodes) for c in node.get("children", [])}
    joints = {j for skin in doc.get("skins", []) for j in skin.get("joints", [])}
    skinned_meshes: set[int] = set()
    roots = []
    for node_index, lods in chains.items():
        node = nodes[node_index]
        parent = parents.get(node_index)
        if "skin" not in node and parent in joints:
            inverse_bind = local_matrix(node).T.reshape(1, 16)  # column-major, as glTF stores matrices
            doc.setdefault("skins", []).append({
                "name": f"{node.get('name') or f'node{node_index}'}_LOD", "joints": [parent],
                "inverseBindMatrices": builder.add(inverse_bind.astype(np.float32), "MAT4", FLOAT)})
            skin_index = len(doc["skins"]) - 1
            for lod in lods:
                for key in ("translation", "rotation", "scale", "matrix"):
                    nodes[lod].pop(key, None)
                nodes[lod]["skin"] = skin_index
                _add_skin_attributes(doc, builder, nodes[lod]["mesh"], skinned_meshes)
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

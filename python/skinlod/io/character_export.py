"""Write a procedural :class:`skinlod.characters.Character` as a skinned, animated glTF 2.0 binary.

This is how the project makes its own test and demo assets (no third-party file is committed): a
mesh with POSITION, NORMAL, TEXCOORD_0 (split at the UV seams), JOINTS_0/WEIGHTS_0, a joint
hierarchy, inverse bind matrices and one looping animation clip of the character's own motion.
"""
from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np

from skinlod.files import write_bytes

from .posing import matrix_to_quaternion

FLOAT, UNSIGNED_SHORT, UNSIGNED_INT = 5126, 5123, 5125
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963


def _wedges(character) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unique (vertex, uv) corners -> glTF vertices: (w,) source vertex, (w, 2) uv, (m, 3) indices."""
    corners_v = character.faces.reshape(-1)
    corners_uv = character.corner_uvs.reshape(-1, 2)
    keys = np.concatenate([corners_v[:, None].astype(np.float64), np.round(corners_uv, 9)], axis=1)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    return corners_v[first], corners_uv[first], inverse.reshape(-1, 3)


def _smooth_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    n = np.zeros_like(vertices)
    fn = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    for k in range(3):
        np.add.at(n, faces[:, k], fn)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)


class _Blob:
    def __init__(self):
        self.data = bytearray()
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def add(self, array: np.ndarray, type_: str, component: int, target: int | None = None, bounds: bool = False) -> int:
        raw = np.ascontiguousarray(array).tobytes()
        while len(self.data) % 4:
            self.data.append(0)
        view = {"buffer": 0, "byteOffset": len(self.data), "byteLength": len(raw)}
        if target is not None:
            view["target"] = target
        self.data += raw
        self.views.append(view)
        count = array.shape[0]
        acc = {"bufferView": len(self.views) - 1, "componentType": component, "count": int(count), "type": type_}
        if bounds:
            flat = array.reshape(count, -1)
            acc["min"] = flat.min(axis=0).tolist()
            acc["max"] = flat.max(axis=0).tolist()
        self.accessors.append(acc)
        return len(self.accessors) - 1


def character_gltf(character, *, keys: int = 25, duration: float = 1.0) -> tuple[dict, bytes]:
    """The glTF JSON document and its binary buffer for ``character``."""
    blob = _Blob()
    src, uv, idx = _wedges(character)
    normals = _smooth_normals(character.vertices, character.faces)[src]
    attributes = {
        "POSITION": blob.add(character.vertices[src].astype(np.float32), "VEC3", FLOAT, ARRAY_BUFFER, bounds=True),
        "NORMAL": blob.add(normals.astype(np.float32), "VEC3", FLOAT, ARRAY_BUFFER),
        "TEXCOORD_0": blob.add(uv.astype(np.float32), "VEC2", FLOAT, ARRAY_BUFFER),
        "JOINTS_0": blob.add(character.joints[src].astype(np.uint16), "VEC4", UNSIGNED_SHORT, ARRAY_BUFFER),
        "WEIGHTS_0": blob.add(character.weights[src].astype(np.float32), "VEC4", FLOAT, ARRAY_BUFFER),
    }
    index_type = UNSIGNED_SHORT if len(src) < 65536 else UNSIGNED_INT
    indices = blob.add(idx.reshape(-1).astype(np.uint16 if index_type == UNSIGNED_SHORT else np.uint32),
                       "SCALAR", index_type, ELEMENT_ARRAY_BUFFER)

    B = character.n_bones
    inverse_bind = np.tile(np.eye(4), (B, 1, 1))
    inverse_bind[:, :3, 3] = -character.heads
    ibm = blob.add(np.transpose(inverse_bind, (0, 2, 1)).astype(np.float32).reshape(B, 16), "MAT4", FLOAT)

    # Nodes: 0 = the skinned mesh node, 1.. = joints (offset from the parent, identity rotation).
    nodes = [{"name": character.name, "mesh": 0, "skin": 0}]
    joint_node = [1 + b for b in range(B)]
    for b in range(B):
        parent = character.parents[b]
        offset = character.heads[b] - (character.heads[parent] if parent >= 0 else 0.0)
        nodes.append({"name": character.bone_names[b], "translation": offset.tolist()})
    for b in range(B):
        children = [joint_node[c] for c in range(B) if character.parents[c] == b]
        if children:
            nodes[joint_node[b]]["children"] = children
    roots = [joint_node[b] for b in range(B) if character.parents[b] < 0]

    times = np.linspace(0.0, duration, keys).astype(np.float32)
    rotations = character.swing_rotations(np.linspace(0.0, 1.0, keys))  # (T, B, 3, 3); loops: last = first
    quats = matrix_to_quaternion(rotations).astype(np.float32)  # (T, B, 4) xyzw
    time_acc = blob.add(times[:, None], "SCALAR", FLOAT, bounds=True)
    samplers, channels = [], []
    for b in range(B):
        if character.swing_amplitude[b] == 0.0:
            continue
        out = blob.add(np.ascontiguousarray(quats[:, b]), "VEC4", FLOAT)
        samplers.append({"input": time_acc, "output": out, "interpolation": "LINEAR"})
        channels.append({"sampler": len(samplers) - 1, "target": {"node": joint_node[b], "path": "rotation"}})

    doc = {
        "asset": {"version": "2.0", "generator": "skinlod procedural characters"},
        "scene": 0,
        "scenes": [{"name": character.name, "nodes": [0] + roots}],
        "nodes": nodes,
        "meshes": [{"name": character.name, "primitives": [{"attributes": attributes, "indices": indices,
                                                             "material": 0, "mode": 4}]}],
        "materials": [{"name": f"{character.name}_skin", "pbrMetallicRoughness": {
            "baseColorFactor": [0.8, 0.55, 0.35, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.8}}],
        "skins": [{"name": f"{character.name}_skeleton", "joints": joint_node, "inverseBindMatrices": ibm,
                   "skeleton": roots[0]}],
        "animations": [{"name": "swing", "samplers": samplers, "channels": channels}] if channels else [],
        "accessors": blob.accessors,
        "bufferViews": blob.views,
        "buffers": [{"byteLength": len(blob.data)}],
    }
    if not doc["animations"]:
        del doc["animations"]
    return doc, bytes(blob.data)


def write_character_glb(character, path: str | Path, **kwargs) -> Path:
    """Write ``character`` to a .glb file; returns the path."""
    doc, data = character_gltf(character, **kwargs)
    while len(data) % 4:
        data += b"\0"
    doc["buffers"][0]["byteLength"] = len(data)
    text = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    while len(text) % 4:
        text += b" "
    out = struct.pack("<III", 0x46546C67, 2, 12 + 8 + len(text) + 8 + len(data))
    out += struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(data), 0x004E4942) + data
    path = Path(path)
    write_bytes(path, out)
    return path

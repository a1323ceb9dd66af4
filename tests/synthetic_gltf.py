"""Tiny glTF files built in the tests (no skinlod code): a builder for buffers / accessors and a
two-bone skinned strip used by the reader, writer and pose tests."""
from __future__ import annotations

import base64
import json
import struct
from pathlib import Path

import numpy as np

CTYPE = {np.dtype("int8"): 5120, np.dtype("uint8"): 5121, np.dtype("int16"): 5122, np.dtype("uint16"): 5123,
         np.dtype("uint32"): 5125, np.dtype("float32"): 5126}
TYPE = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4", 16: "MAT4"}


class Builder:
    """Accumulates one binary buffer and the JSON objects pointing into it."""

    def __init__(self):
        self.blob = bytearray()
        self.gltf: dict = {"asset": {"version": "2.0", "generator": "skinlod tests"}, "buffers": [],
                           "bufferViews": [], "accessors": [], "meshes": [], "nodes": [], "scenes": [],
                           "scene": 0}

    def view(self, data: bytes, stride: int | None = None, target: int | None = None) -> int:
        self.blob += b"\0" * (-len(self.blob) % 4)
        view = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)}
        if stride:
            view["byteStride"] = stride
        if target:
            view["target"] = target
        self.blob += data
        self.gltf["bufferViews"].append(view)
        return len(self.gltf["bufferViews"]) - 1

    def accessor(self, values: np.ndarray, *, normalized: bool = False, bounds: bool = False,
                 target: int | None = None, type_: str | None = None) -> int:
        values = np.ascontiguousarray(values)
        if values.ndim == 1:
            values = values[:, None]
        acc = {"bufferView": self.view(values.tobytes(), target=target), "componentType": CTYPE[values.dtype],
               "count": len(values), "type": type_ or TYPE[values.shape[1]]}
        if normalized:
            acc["normalized"] = True
        if bounds:
            acc["min"] = [float(x) for x in values.min(axis=0)]
            acc["max"] = [float(x) for x in values.max(axis=0)]
        self.gltf["accessors"].append(acc)
        return len(self.gltf["accessors"]) - 1

    def raw_accessor(self, acc: dict) -> int:
        self.gltf["accessors"].append(acc)
        return len(self.gltf["accessors"]) - 1

    def finish_glb(self, path: Path) -> Path:
        self.blob += b"\0" * (-len(self.blob) % 4)
        self.gltf["buffers"] = [{"byteLength": len(self.blob)}]
        text = json.dumps(self.gltf).encode()
        text += b" " * (-len(text) % 4)
        body = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(self.blob), 0x004E4942) \
            + bytes(self.blob)
        path.write_bytes(b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body)
        return path

    def finish_gltf(self, path: Path, embed: bool = False) -> Path:
        self.blob += b"\0" * (-len(self.blob) % 4)
        if embed:
            uri = "data:application/octet-stream;base64," + base64.b64encode(bytes(self.blob)).decode()
        else:
            uri = path.stem + " data.bin"  # a space: the URI must be percent-decoded
            (path.parent / uri).write_bytes(bytes(self.blob))
            uri = uri.replace(" ", "%20")
        self.gltf["buffers"] = [{"byteLength": len(self.blob), "uri": uri}]
        path.write_text(json.dumps(self.gltf))
        return path


def strip_geometry(columns: int = 4):
    """A 2 x ``columns`` grid of quads along x, two bones (x<0.5*len and the rest), smooth weights."""
    xs = np.linspace(0.0, 2.0, columns + 1)
    positions = np.array([(x, y, 0.0) for x in xs for y in (0.0, 0.5, 1.0)], dtype=np.float32)
    triangles = []
    for c in range(columns):
        for r in range(2):
            a, b = c * 3 + r, (c + 1) * 3 + r
            triangles += [(a, b, a + 1), (a + 1, b, b + 1)]
    t = positions[:, 0] / 2.0
    weights = np.zeros((len(positions), 4), dtype=np.float32)
    weights[:, 0] = 1.0 - t
    weights[:, 1] = t
    joints = np.zeros((len(positions), 4), dtype=np.uint8)
    joints[:, 1] = 1
    return positions, np.array(triangles, dtype=np.uint16), joints, weights


def add_two_bone_rig(builder: Builder, mesh_index: int, *, animation: bool = True,
                     ibm: bool = True, interpolation: str = "LINEAR") -> None:
    """Nodes: 0 root joint at origin, 1 child joint at x=1 (rotating about z), 2 the skinned mesh node."""
    g = builder.gltf
    g["nodes"] = [
        {"name": "root", "children": [1], "translation": [0.0, 0.0, 0.0]},
        {"name": "elbow", "translation": [1.0, 0.0, 0.0]},
        {"name": "body", "mesh": mesh_index, "skin": 0},
    ]
    g["scenes"] = [{"nodes": [0, 2]}]
    skin = {"joints": [0, 1], "name": "rig"}
    if ibm:
        inverse_bind = np.stack([np.eye(4), np.eye(4)]).astype(np.float32)
        inverse_bind[1, 0, 3] = -1.0  # row-major: translate by -1 in x
        skin["inverseBindMatrices"] = builder.accessor(inverse_bind.transpose(0, 2, 1).reshape(2, 16),
                                                       type_="MAT4")
    g["skins"] = [skin]
    if animation:
        times = np.array([0.0, 1.0, 2.0], dtype=np.float32)
        angles = np.radians([0.0, 90.0, 200.0]) / 2
        rotations = np.stack([np.zeros(3), np.zeros(3), np.sin(angles), np.cos(angles)], axis=1).astype(np.float32)
        translations = np.array([[0, 0, 0], [0, 1, 0], [0, 2, 0]], dtype=np.float32)
        if interpolation == "CUBICSPLINE":
            def cubic(values):
                tangents = np.ones_like(values) * 0.1
                return np.stack([tangents, values, -tangents], axis=1).reshape(-1, values.shape[1])
            rotations, translations = cubic(rotations), cubic(translations)
        g["animations"] = [{
            "name": "Bend",
            "samplers": [{"input": builder.accessor(times, bounds=True), "output": builder.accessor(rotations),
                          "interpolation": interpolation},
                         {"input": builder.accessor(times, bounds=True), "output": builder.accessor(translations),
                          "interpolation": "STEP" if interpolation == "LINEAR" else interpolation}],
            "channels": [{"sampler": 0, "target": {"node": 1, "path": "rotation"}},
                         {"sampler": 1, "target": {"node": 0, "path": "translation"}}],
        }]


def skinned_strip(path: Path, *, columns: int = 4, animation: bool = True, extra_attributes: bool = True,
                  interpolation: str = "LINEAR") -> Path:
    """A valid two-bone skinned strip (.glb or .gltf by suffix) with NORMAL, TEXCOORD_0 and a material."""
    positions, triangles, joints, weights = strip_geometry(columns)
    b = Builder()
    attributes = {"POSITION": b.accessor(positions, bounds=True, target=34962),
                  "JOINTS_0": b.accessor(joints, target=34962),
                  "WEIGHTS_0": b.accessor(weights, target=34962)}
    if extra_attributes:
        normals = np.tile(np.array([0.0, 0.0, 1.0], dtype=np.float32), (len(positions), 1))
        attributes["NORMAL"] = b.accessor(normals, target=34962)
        attributes["TEXCOORD_0"] = b.accessor(positions[:, :2] / 2.0, target=34962)
    b.gltf["materials"] = [{"name": "skin", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.5, 0.4, 1.0]}}]
    b.gltf["meshes"] = [{"name": "strip", "primitives": [
        {"attributes": attributes, "indices": b.accessor(triangles.ravel(), target=34963), "material": 0}]}]
    add_two_bone_rig(b, 0, animation=animation, interpolation=interpolation)
    return b.finish_glb(path) if path.suffix == ".glb" else b.finish_gltf(path)


def skinned_chain(path: Path, *, bones: int = 6, influences: int = 6, seed: int = 0) -> Path:
    """A strip skinned to a chain of ``bones`` joints along x, ``influences`` random non-zero weights per
    vertex (JOINTS_1 / WEIGHTS_1 when more than 4), with a TANGENT attribute and one morph target."""
    positions, triangles, _, _ = strip_geometry(8)
    n = len(positions)
    rng = np.random.default_rng(seed)
    sets = -(-influences // 4)
    joints = np.zeros((n, 4 * sets), dtype=np.uint8)
    weights = np.zeros((n, 4 * sets), dtype=np.float32)
    for v in range(n):
        joints[v, :influences] = rng.choice(bones, size=influences, replace=False)
        w = rng.uniform(0.05, 1.0, size=influences)
        weights[v, :influences] = w / w.sum()
    b = Builder()
    attributes = {"POSITION": b.accessor(positions, bounds=True, target=34962),
                  "NORMAL": b.accessor(np.tile(np.array([0, 0, 1], np.float32), (n, 1)), target=34962),
                  "TANGENT": b.accessor(np.tile(np.array([1, 0, 0, 1], np.float32), (n, 1)), target=34962)}
    for s in range(sets):
        attributes[f"JOINTS_{s}"] = b.accessor(np.ascontiguousarray(joints[:, 4 * s:4 * s + 4]), target=34962)
        attributes[f"WEIGHTS_{s}"] = b.accessor(np.ascontiguousarray(weights[:, 4 * s:4 * s + 4]), target=34962)
    deltas = np.zeros((n, 3), dtype=np.float32)
    deltas[:, 2] = positions[:, 0] * 0.1
    target = {"POSITION": b.accessor(deltas, bounds=True, target=34962)}
    b.gltf["meshes"] = [{"name": "chain", "weights": [0.5], "extras": {"targetNames": ["bulge"]},
                         "primitives": [{"attributes": attributes, "indices": b.accessor(triangles.ravel()),
                                         "targets": [target]}]}]
    g = b.gltf
    g["nodes"] = [{"name": f"bone{i}", "translation": [0.0 if i == 0 else 2.0 / bones, 0, 0],
                   **({"children": [i + 1]} if i + 1 < bones else {})} for i in range(bones)]
    g["nodes"].append({"name": "chain_mesh", "mesh": 0, "skin": 0})
    g["scenes"] = [{"nodes": [0, bones]}]
    inverse_bind = np.tile(np.eye(4, dtype=np.float32), (bones, 1, 1))
    inverse_bind[:, 0, 3] = -np.arange(bones) * 2.0 / bones
    g["skins"] = [{"joints": list(range(bones)),
                   "inverseBindMatrices": b.accessor(inverse_bind.transpose(0, 2, 1).reshape(bones, 16), type_="MAT4")}]
    return b.finish_glb(path) if path.suffix == ".glb" else b.finish_gltf(path)


def skinned_cube(path: Path, *, hard: bool = True) -> Path:
    """A unit cube on one bone: hard = 24 wedges with per-face normals, else 8 with corner normals."""
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=np.float32)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    b = Builder()
    if hard:
        positions, normals, triangles = [], [], []
        for quad in quads:
            p = corners[list(quad)]
            normal = np.cross(p[1] - p[0], p[2] - p[0])
            base = len(positions)
            positions += list(p)
            normals += [normal / np.linalg.norm(normal)] * 4
            triangles += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
        positions = np.array(positions, np.float32)
        normals = np.array(normals, np.float32)
    else:
        positions = corners
        normals = (corners - 0.5) / np.linalg.norm(corners - 0.5, axis=1, keepdims=True)
        triangles = [t for q in quads for t in ((q[0], q[1], q[2]), (q[0], q[2], q[3]))]
    n = len(positions)
    joints = np.zeros((n, 4), np.uint8)
    weights = np.tile(np.array([1, 0, 0, 0], np.float32), (n, 1))
    b.gltf["meshes"] = [{"name": "cube", "primitives": [{"attributes": {
        "POSITION": b.accessor(positions, bounds=True), "NORMAL": b.accessor(normals.astype(np.float32)),
        "JOINTS_0": b.accessor(joints), "WEIGHTS_0": b.accessor(weights)},
        "indices": b.accessor(np.array(triangles, np.uint16).ravel())}]}]
    b.gltf["nodes"] = [{"name": "bone"}, {"name": "cube_node", "mesh": 0, "skin": 0}]
    b.gltf["scenes"] = [{"nodes": [0, 1]}]
    b.gltf["skins"] = [{"joints": [0]}]
    return b.finish_glb(path)


def run_gltfpack(source: Path, target: Path, *args: str) -> Path:
    """``gltfpack -i source -o target args`` from tools/node_modules (pytest-skips when unavailable)."""
    import shutil
    import subprocess

    from conftest import unavailable

    cli = Path(__file__).resolve().parents[1] / "tools" / "node_modules" / "gltfpack" / "cli.js"
    if shutil.which("node") is None or not cli.is_file():
        unavailable("node or tools/node_modules/gltfpack missing (run npm ci in tools/)")
    subprocess.run(["node", str(cli), "-i", str(source), "-o", str(target), *args], check=True,
                   capture_output=True, timeout=120)
    return target

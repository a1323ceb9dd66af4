"""A generated asset library for `skinlod batch`: the shared files, copies with renamed nodes, rigid-only
copies (skins stripped), a .gltf with its .bin, and broken files mixed in. Written into a temporary
folder by bench/batch.py and tests/test_batch.py; never committed.
"""
from __future__ import annotations

import json
import struct
from pathlib import Path

GLB_MAGIC = b"glTF"
JSON_CHUNK, BIN_CHUNK = 0x4E4F534A, 0x004E4942
SMALL = ["khronos/RiggedSimple.glb", "khronos/RiggedFigure.glb", "khronos/Fox.glb", "khronos/CesiumMan.glb",
         "orange_juice_games/male_base_mesh.glb", "threejs/RobotExpressive.glb"]
LARGER = ["rocketbox/Male_Adult_08.glb", "godot_tps_demo/red_robot.glb", "makehuman/MakeHuman_default_body.glb"]


def read_glb(path: Path) -> tuple[dict, bytes]:
    data = path.read_bytes()
    length, kind = struct.unpack("<II", data[12:20])
    doc = json.loads(data[20:20 + length])
    rest = data[20 + length:]
    blob = b""
    if len(rest) >= 8:
        blob_length, _ = struct.unpack("<II", rest[:8])
        blob = rest[8:8 + blob_length]
    return doc, blob


def write_glb(path: Path, doc: dict, blob: bytes) -> None:
    text = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    text += b" " * (-len(text) % 4)
    blob += b"\0" * (-len(blob) % 4)
    chunks = struct.pack("<II", len(text), JSON_CHUNK) + text
    if blob:
        chunks += struct.pack("<II", len(blob), BIN_CHUNK) + blob
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(GLB_MAGIC + struct.pack("<II", 2, 12 + len(chunks)) + chunks)


def renamed(doc: dict, tag: str) -> dict:
    """Every node and mesh renamed (joints included): the same geometry under other names."""
    out = json.loads(json.dumps(doc))
    for i, node in enumerate(out.get("nodes", [])):
        node["name"] = f"{tag}_{node.get('name') or i}"
    for i, mesh in enumerate(out.get("meshes", [])):
        mesh["name"] = f"{tag}_{mesh.get('name') or i}"
    return out


def rigid_only(doc: dict) -> dict:
    """Skins, skinning attributes and animations removed: every mesh is a rigid part."""
    out = json.loads(json.dumps(doc))
    for node in out.get("nodes", []):
        node.pop("skin", None)
    out.pop("skins", None)
    out.pop("animations", None)
    for mesh in out.get("meshes", []):
        for prim in mesh.get("primitives", []):
            for key in [k for k in prim.get("attributes", {}) if k.startswith(("JOINTS_", "WEIGHTS_"))]:
                del prim["attributes"][key]
    return out


def make_corpus(data: Path, dest: Path, copies: int = 3, larger: bool = True) -> dict[str, list[str]]:
    """Write the library under ``dest``; returns {"good": [...], "broken": [...]} relative paths."""
    good, broken = [], []
    files = SMALL + (LARGER if larger else [])
    for relative in files:
        source = data / relative
        doc, blob = read_glb(source)
        stem = Path(relative).stem
        target = dest / "original" / relative
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(source.read_bytes())
        good.append(f"original/{relative}")
        for k in range(copies):
            name = f"renamed/{stem}_v{k}.glb"
            write_glb(dest / name, renamed(doc, f"v{k}"), blob)
            good.append(name)
        name = f"rigid/{stem}_rigid.glb"
        write_glb(dest / name, rigid_only(doc), blob)
        good.append(name)
    # A .gltf with an external .bin (its fingerprint covers both).
    doc, blob = read_glb(data / "khronos/Fox.glb")
    doc["buffers"] = [{"byteLength": len(blob), "uri": "Fox.bin"}]
    (dest / "gltf").mkdir(parents=True, exist_ok=True)
    (dest / "gltf" / "Fox.bin").write_bytes(blob)
    (dest / "gltf" / "Fox.gltf").write_text(json.dumps(doc))
    good.append("gltf/Fox.gltf")
    # Broken files: truncated, not glTF at all, bad JSON, a missing buffer, an index out of range.
    whole = (data / "khronos/CesiumMan.glb").read_bytes()
    (dest / "broken").mkdir(parents=True, exist_ok=True)
    (dest / "broken/truncated.glb").write_bytes(whole[: len(whole) // 3])
    (dest / "broken/noise.glb").write_bytes(bytes(range(256)) * 8)
    (dest / "broken/bad_json.gltf").write_text('{"asset": {"version": "2.0"}, "meshes": [')
    missing = json.loads(json.dumps(doc))
    missing["buffers"] = [{"byteLength": len(blob), "uri": "nowhere.bin"}]
    (dest / "broken/missing_bin.gltf").write_text(json.dumps(missing))
    doc, blob = read_glb(data / "khronos/RiggedSimple.glb")
    for accessor in doc["accessors"]:
        accessor["bufferView"] = 99
    write_glb(dest / "broken/bad_index.glb", doc, blob)
    broken += ["broken/truncated.glb", "broken/noise.glb", "broken/bad_json.gltf", "broken/missing_bin.gltf",
               "broken/bad_index.glb"]
    return {"good": sorted(good), "broken": sorted(broken)}

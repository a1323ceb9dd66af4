"""Small generated asset libraries for the batch tests (procedural characters: no third-party data)."""
from __future__ import annotations

import json
import struct
import time
from pathlib import Path

from skinlod.batch.worker import process_asset
from skinlod.characters import bent_cylinder
from skinlod.io.character_export import write_character_glb


def glb_json(path: Path) -> dict:
    data = path.read_bytes()
    length = struct.unpack("<I", data[12:16])[0]
    return json.loads(data[20:20 + length])


def rewrite_glb(source: Path, target: Path, edit) -> Path:
    """A copy of a .glb whose JSON went through ``edit(doc)`` (the binary chunk kept)."""
    data = source.read_bytes()
    length = struct.unpack("<I", data[12:16])[0]
    doc = json.loads(data[20:20 + length])
    edit(doc)
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    rest = data[20 + length:]
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + rest
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_bytes(b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body)
    return target


def _strip_skin(doc: dict) -> None:
    for node in doc["nodes"]:
        node.pop("skin", None)
    doc.pop("skins", None)
    doc.pop("animations", None)
    for mesh in doc["meshes"]:
        for prim in mesh["primitives"]:
            for key in [k for k in prim["attributes"] if k.startswith(("JOINTS_", "WEIGHTS_"))]:
                del prim["attributes"][key]


def library(root: Path) -> dict[str, list[str]]:
    """Three skinned cylinders (one two folders down), a renamed copy, a rigid-only copy, two broken
    files; returns the relative paths of the good and the broken ones."""
    a = write_character_glb(bent_cylinder(bones=3, rings_per_bone=6), root / "a.glb")
    write_character_glb(bent_cylinder(bones=4, rings_per_bone=5), root / "chars" / "deep" / "b.glb")
    write_character_glb(bent_cylinder(bones=2, rings_per_bone=8), root / "chars" / "c.glb")

    def rename(doc):
        for i, node in enumerate(doc["nodes"]):
            node["name"] = f"renamed_{i}"
    rewrite_glb(a, root / "chars" / "a_renamed.glb", rename)
    rewrite_glb(a, root / "props" / "a_rigid.glb", _strip_skin)
    (root / "broken").mkdir()
    (root / "broken" / "truncated.glb").write_bytes(a.read_bytes()[:200])
    (root / "broken" / "not_json.gltf").write_text("{ nope")
    good = ["a.glb", "chars/a_renamed.glb", "chars/c.glb", "chars/deep/b.glb", "props/a_rigid.glb"]
    return {"good": good, "broken": ["broken/not_json.gltf", "broken/truncated.glb"]}


SLOW_ASSET_SECONDS = 0.1


def slow_process_asset(task: dict) -> dict:
    """process_asset with a pause before and after it: a batch of these is still running for a second
    or more after its first record, so a kill in that time lands mid-run (the records are the same)."""
    time.sleep(SLOW_ASSET_SECONDS)
    record = process_asset(task)
    time.sleep(SLOW_ASSET_SECONDS)
    return record

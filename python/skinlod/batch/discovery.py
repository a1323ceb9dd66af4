"""Which files a batch processes: SRC files, folders (recursive) and globs -> assets with relative paths.

Every asset keeps the path it has under its source root (the folder given, the glob's fixed prefix, or
the file's own folder), so that the output folder mirrors the source tree. Its fingerprint covers the
bytes of the file and of the external resources it names (``.bin`` buffers, images), so that an edit
to any of them makes the asset run again.
"""
from __future__ import annotations

import glob
import hashlib
import json
import struct
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from urllib.parse import unquote

from skinlod.errors import InputError

SUFFIXES = (".glb", ".gltf")
_GLOB_CHARS = set("*?[")
_GLB_MAGIC = b"glTF"
_HASH_CHUNK = 1 << 20


@dataclass(frozen=True)
class SourceAsset:
    """One input file: ``path`` on disk, ``relative`` (POSIX, under its source root) names its outputs."""

    path: Path
    relative: str


def _glob_root(pattern: str) -> Path:
    """The longest leading part of ``pattern`` without wildcards: what relative paths are taken from."""
    parts = Path(pattern).parts
    fixed = []
    for part in parts:
        if _GLOB_CHARS & set(part):
            break
        fixed.append(part)
    return Path(*fixed) if fixed else Path(".")


def _is_model(path: Path) -> bool:
    return path.is_file() and path.suffix.lower() in SUFFIXES


def discover(sources: list[str | Path], exclude: Path | None = None) -> list[SourceAsset]:
    """The .glb / .gltf files named by ``sources`` (files, folders searched recursively, globs with
    ``**``), sorted by relative path, each once. Files under ``exclude`` (the output folder) are left
    out, so a batch never eats its own outputs. A source that names nothing, or two sources giving
    two different files the same relative path, is an InputError."""
    found: dict[str, Path] = {}
    skip = exclude.resolve() if exclude is not None else None

    def add(path: Path, root: Path) -> None:
        resolved = path.resolve()
        if skip is not None and (resolved == skip or skip in resolved.parents):
            return
        try:
            relative = PurePosixPath(path.resolve().relative_to(root.resolve())).as_posix()
        except ValueError:
            relative = path.name
        other = found.get(relative)
        if other is not None and other.resolve() != resolved:
            raise InputError(f"{path} and {other} would both be written as {relative} (give them different roots)")
        found[relative] = path

    for source in sources:
        text = str(source)
        path = Path(text)
        if _GLOB_CHARS & set(text) and not path.exists():
            matches = [Path(m) for m in glob.glob(text, recursive=True)]
            models = [m for m in matches if _is_model(m)]
            for folder in (m for m in matches if m.is_dir()):
                models += [m for m in folder.rglob("*") if _is_model(m)]
            if not models:
                raise InputError(f"{text}: the pattern matches no .glb or .gltf file")
            root = _glob_root(text)
            for model in models:
                add(model, root)
        elif path.is_dir():
            models = [m for m in sorted(path.rglob("*")) if _is_model(m)]
            if not models:
                raise InputError(f"{path}: the folder holds no .glb or .gltf file")
            for model in models:
                add(model, path)
        elif path.is_file():
            if path.suffix.lower() not in SUFFIXES:
                raise InputError(f"{path}: not a .glb or .gltf file")
            add(path, path.parent)
        else:
            raise InputError(f"{path}: no such file or folder")
    return [SourceAsset(found[k], k) for k in sorted(found)]


def _gltf_json(path: Path) -> dict | None:
    """The JSON of a .gltf or .glb, or None when it cannot be read as one (then the run reports why)."""
    try:
        with path.open("rb") as handle:
            head = handle.read(20)
            if head[:4] == _GLB_MAGIC:
                if len(head) < 20:
                    return None
                length, kind = struct.unpack("<II", head[12:20])
                if length > 256 << 20:
                    return None
                return json.loads(handle.read(length))
            if path.stat().st_size > 256 << 20:
                return None
            return json.loads(head + handle.read())
    except (OSError, ValueError, UnicodeDecodeError, struct.error):
        return None


def external_resources(path: Path) -> list[Path]:
    """The existing local files a glTF names by relative URI (buffers, images), inside its own folder."""
    doc = _gltf_json(path)
    if not isinstance(doc, dict):
        return []
    folder = path.parent.resolve()
    out = []
    for key in ("buffers", "images"):
        items = doc.get(key)
        for item in items if isinstance(items, list) else []:
            uri = item.get("uri") if isinstance(item, dict) else None
            if not isinstance(uri, str) or not uri or uri.startswith("data:") or ":" in uri.split("/")[0]:
                continue
            file = (folder / unquote(uri)).resolve()
            if (file == folder or folder in file.parents) and file.is_file():
                out.append(file)
    return sorted(set(out))


def fingerprint(path: Path) -> str:
    """SHA-256 over the file's bytes and those of its external resources (with their names)."""
    digest = hashlib.sha256()
    for file in [path, *external_resources(path)]:
        digest.update(file.name.encode("utf-8") + b"\0")
        with file.open("rb") as handle:
            while chunk := handle.read(_HASH_CHUNK):
                digest.update(chunk)
        digest.update(b"\0")
    return digest.hexdigest()

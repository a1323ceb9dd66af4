"""The binary side of writing glTF: buffer views and accessors, compaction, images, GLB, the file write.

Owns how arrays become bytes in the output's buffer (:class:`BufferBuilder`), how data the replaced
geometry no longer uses is dropped (:func:`compact`, :func:`rebuild_buffer`), how external images are
embedded, and the GLB container (:func:`glb_bytes`; files land on disk through :mod:`skinlod.files`).
"""
from __future__ import annotations

import struct
from pathlib import Path
from typing import Iterator

import numpy as np

from ._container import GLB_CHUNK_BIN, GLB_CHUNK_JSON, GLB_MAGIC
from .accessors import COMPONENT_DTYPES, FLOAT
from .resources import decode_data_uri, read_regular_file

ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
_IMAGE_MIME = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".webp": "image/webp",
               ".ktx2": "image/ktx2", ".avif": "image/avif"}


class BufferBuilder:
    """Appends new accessors (one bufferView each) into a new buffer of index ``buffer_index``."""

    def __init__(self, doc: dict, buffer_index: int):
        self.doc = doc
        self.buffer_index = buffer_index
        self.blob = bytearray()

    def add_view(self, data: bytes, target: int | None = None, stride: int | None = None) -> int:
        self.blob += b"\0" * (-len(self.blob) % 4)
        view: dict = {"buffer": self.buffer_index, "byteOffset": len(self.blob), "byteLength": len(data)}
        if stride is not None:
            view["byteStride"] = stride
        if target is not None:
            view["target"] = target
        self.blob += data
        views = self.doc.setdefault("bufferViews", [])
        views.append(view)
        return len(views) - 1

    def add(self, values: np.ndarray, type_: str, component_type: int = FLOAT, *, normalized: bool = False,
            target: int | None = None, bounds: bool = False) -> int:
        values = np.ascontiguousarray(values)
        values = values.astype(COMPONENT_DTYPES[component_type], copy=False)
        data, stride = values.tobytes(), None
        element = values.itemsize * (values.shape[1] if values.ndim > 1 else 1)
        if target == ARRAY_BUFFER and element % 4:
            # Vertex attribute elements must start on 4-byte boundaries (e.g. int8 VEC3 normals): pad each.
            stride = element + (-element % 4)
            padded = np.zeros((len(values), stride), dtype=np.uint8)
            padded[:, :element] = np.frombuffer(data, dtype=np.uint8).reshape(len(values), element)
            data = padded.tobytes()
        accessor: dict = {"bufferView": self.add_view(data, target, stride), "componentType": component_type,
                          "count": len(values), "type": type_}
        if normalized:
            accessor["normalized"] = True
        if bounds and len(values):
            accessor["min"] = [float(x) for x in values.min(axis=0)]
            accessor["max"] = [float(x) for x in values.max(axis=0)]
        accessors = self.doc.setdefault("accessors", [])
        accessors.append(accessor)
        return len(accessors) - 1


def _accessor_slots(doc: dict) -> Iterator[tuple[dict, str]]:
    """(container, key) of every accessor reference skinlod knows about."""
    for mesh in doc.get("meshes", []):
        for prim in mesh.get("primitives", []):
            attributes = prim.get("attributes") or {}
            for key in attributes:
                yield attributes, key
            if "indices" in prim:
                yield prim, "indices"
            for target in prim.get("targets") or []:
                for key in target:
                    yield target, key
    for skin in doc.get("skins", []):
        if "inverseBindMatrices" in skin:
            yield skin, "inverseBindMatrices"
    for animation in doc.get("animations", []):
        for sampler in animation.get("samplers", []):
            for key in ("input", "output"):
                if key in sampler:
                    yield sampler, key
    for node in doc.get("nodes", []):
        instancing = (node.get("extensions") or {}).get("EXT_mesh_gpu_instancing") or {}
        attributes = instancing.get("attributes") or {}
        for key in attributes:
            yield attributes, key


def _view_slots(doc: dict) -> Iterator[tuple[dict, str]]:
    """(container, key) of every bufferView reference skinlod knows about."""
    for accessor in doc.get("accessors", []):
        if "bufferView" in accessor:
            yield accessor, "bufferView"
        sparse = accessor.get("sparse") or {}
        for part in ("indices", "values"):
            if "bufferView" in (sparse.get(part) or {}):
                yield sparse[part], "bufferView"
    for image in doc.get("images", []):
        if "bufferView" in image:
            yield image, "bufferView"


def compact(doc: dict, original: dict) -> None:
    """Drop accessors / bufferViews that only the replaced geometry used, and remap references.

    Objects the original already left unreferenced are kept: an extension skinlod does not know may
    use them.
    """
    def referenced(slots) -> set[int]:
        return {c[k] for c, k in slots if isinstance(c[k], int)}

    old_accessor_count = len(original.get("accessors", []))
    orphaned = {i for i in referenced(_accessor_slots(original)) - referenced(_accessor_slots(doc))
                if i < old_accessor_count}
    accessors = doc.get("accessors", [])
    remap = {}
    kept = []
    for i, accessor in enumerate(accessors):
        if i not in orphaned:
            remap[i] = len(kept)
            kept.append(accessor)
    doc["accessors"] = kept
    for container, key in _accessor_slots(doc):
        container[key] = remap[container[key]]

    old_view_count = len(original.get("bufferViews", []))
    orphaned_views = {i for i in referenced(_view_slots(original)) - referenced(_view_slots(doc))
                      if i < old_view_count}
    views = doc.get("bufferViews", [])
    view_remap = {}
    kept_views = []
    for i, view in enumerate(views):
        if i not in orphaned_views:
            view_remap[i] = len(kept_views)
            kept_views.append(view)
    doc["bufferViews"] = kept_views
    for container, key in _view_slots(doc):
        container[key] = view_remap[container[key]]
    for key in ("accessors", "bufferViews"):
        if not doc[key]:
            doc.pop(key)


def rebuild_buffer(doc: dict, buffers: list[bytes]) -> bytes:
    """One buffer holding every remaining bufferView; views re-pointed at buffer 0."""
    blob = bytearray()
    for view in doc.get("bufferViews", []):
        offset = int(view.get("byteOffset", 0))
        data = buffers[view["buffer"]][offset:offset + view["byteLength"]]
        # Keep each view's offset modulo 4 so accessors inside it stay aligned as before.
        blob += b"\0" * ((offset - len(blob)) % 4)
        view["buffer"] = 0
        view["byteOffset"] = len(blob)
        blob += data
    blob += b"\0" * (-len(blob) % 4)
    return bytes(blob)


def embed_images(doc: dict, source, builder: BufferBuilder, embed_data_uris: bool) -> list[str]:
    """Move external image files (and, for .glb, data URIs) into bufferViews so the output stands alone."""
    report = []
    for index, image in enumerate(doc.get("images", [])):
        uri = image.get("uri")
        if not isinstance(uri, str):
            continue
        if uri.startswith("data:"):
            if not embed_data_uris:
                continue
            data, mime = decode_data_uri(uri, f"image {index}")
        else:
            file = source.image_files.get(index)  # resolved by the reader's resource policy
            if file is None or not file.is_file():
                report.append(f"image {index}: {uri!r} not found next to the input; kept as an external URI")
                continue
            mime = image.get("mimeType") or _IMAGE_MIME.get(file.suffix.lower())
            data = read_regular_file(file, f"image {index}: {uri!r}")
        mime = image.get("mimeType") or mime
        if not mime:
            report.append(f"image {index}: unknown MIME type; kept as a URI")
            continue
        image.pop("uri")
        image["mimeType"] = mime
        image["bufferView"] = builder.add_view(data)
    return report


def target_accessors(builder: BufferBuilder, deltas: dict[str, np.ndarray], first_corner: np.ndarray,
                      attributes: dict[str, int], orphans: set[str]) -> dict[str, int]:
    """One morph target's accessors: only attributes the primitive has (else a validator error, so the others
    go to ``orphans``), POSITION / NORMAL / TANGENT deltas as VEC3, TEXCOORD_n / COLOR_n at the base's width."""
    out = {}
    for name, d in deltas.items():
        if name != "POSITION" and name not in attributes:
            orphans.add(name)
            continue
        width = 3 if name in ("POSITION", "NORMAL", "TANGENT") else \
            {"VEC2": 2, "VEC3": 3, "VEC4": 4}.get(builder.doc["accessors"][attributes[name]]["type"], 3)
        out[name] = builder.add(np.nan_to_num(d[first_corner][:, :width]).astype(np.float32), {2: "VEC2", 3: "VEC3", 4: "VEC4"}[width],
                                target=ARRAY_BUFFER, bounds=name == "POSITION")
    return out


def written_files(out_path: str | Path) -> list[Path]:
    """The files ``write_gltf`` writes for ``out_path``: the file, and its ``.bin`` for ``.gltf``."""
    out_path = Path(out_path)
    return [out_path, out_path.with_suffix(".bin")] if out_path.suffix.lower() == ".gltf" else [out_path]


def glb_bytes(json_bytes: bytes, blob: bytes) -> bytes:
    json_bytes += b" " * (-len(json_bytes) % 4)
    chunks = struct.pack("<II", len(json_bytes), GLB_CHUNK_JSON) + json_bytes
    if blob:
        chunks += struct.pack("<II", len(blob), GLB_CHUNK_BIN) + blob
    return GLB_MAGIC + struct.pack("<II", 2, 12 + len(chunks)) + chunks

"""Loading a glTF 2.0 file into its JSON document and its binary buffers (``.glb`` or ``.gltf``).

Everything here works on the raw JSON dictionary: the writer edits a copy of it, so that every
property this library does not know about (extensions, extras, unknown keys) passes through.
"""
from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

from skinlod.errors import InputError, UnsafePathError
from skinlod.limits import MAX_JSON_DEPTH

from ._structure import check_structure
from .resources import ResourcePolicy, decode_data_uri, read_regular_file

GLB_MAGIC = b"glTF"
GLB_CHUNK_JSON = 0x4E4F534A
GLB_CHUNK_BIN = 0x004E4942

# Extensions that change how geometry bytes must be decoded: reading through them would be silently wrong.
COMPRESSION_EXTENSIONS = ("KHR_draco_mesh_compression", "EXT_meshopt_compression", "KHR_meshopt_compression")

# Extensions a file may list in extensionsRequired: skinlod decodes them (quantized accessors) or they
# change only what it copies unchanged (materials, textures, lights, instancing). A reader must refuse
# any other required extension (spec 2.0, "Specifying Extensions"); the compression ones get their own
# message (check_no_compression).
SUPPORTED_REQUIRED_EXTENSIONS = frozenset({
    "KHR_mesh_quantization", "KHR_texture_transform", "KHR_texture_basisu", "KHR_lights_punctual",
    "KHR_materials_unlit", "KHR_materials_emissive_strength", "KHR_materials_clearcoat", "KHR_materials_ior",
    "KHR_materials_sheen", "KHR_materials_specular", "KHR_materials_transmission", "KHR_materials_volume",
    "KHR_materials_iridescence", "KHR_materials_anisotropy", "KHR_materials_dispersion",
    "KHR_materials_variants", "KHR_materials_pbrSpecularGlossiness", "EXT_texture_webp", "EXT_texture_avif",
    "EXT_mesh_gpu_instancing", "MSFT_lod", "MSFT_texture_dds",
})

# First bytes of files people rename by mistake, to say what the file actually is.
_KNOWN_MAGICS = (
    (b"\x89PNG", "a PNG image"),
    (b"\xff\xd8\xff", "a JPEG image"),
    (b"PK\x03\x04", "a ZIP archive"),
    (b"Kaydara FBX Binary", "an FBX file"),
    (b"\x1f\x8b", "a gzip file"),
    (b"RIFF", "a RIFF (e.g. WebP) file"),
)


@dataclass
class GltfSource:
    """A parsed glTF file: JSON document, buffer bytes, and where relative URIs resolve."""

    path: Path
    gltf: dict
    buffers: list[bytes]
    base_dir: Path
    is_glb: bool
    resources: list[Path] = field(default_factory=list)  # external files that were read (never written)
    # image index -> the file its URI names, resolved and allowed by the ResourcePolicy (may not exist)
    image_files: dict[int, Path] = field(default_factory=dict)

    def buffer_view_bytes(self, view_index: int, what: str) -> memoryview:
        """Bytes of bufferView ``view_index`` (range-checked); ``what`` names the user for errors."""
        views = self.gltf.get("bufferViews", [])
        if not isinstance(view_index, int) or not 0 <= view_index < len(views):
            raise InputError(f"{self.path.name}: {what} refers to bufferView {view_index}, "
                             f"but the file has {len(views)} bufferViews")
        view = views[view_index]
        buffer_index = view.get("buffer")
        if not isinstance(buffer_index, int) or not 0 <= buffer_index < len(self.buffers):
            raise InputError(f"{self.path.name}: bufferView {view_index} refers to buffer {buffer_index}, "
                             f"but the file has {len(self.buffers)} buffers")
        data = self.buffers[buffer_index]
        offset = int(view.get("byteOffset", 0))
        length = view.get("byteLength")
        if not isinstance(length, int) or length < 0 or offset < 0 or offset + length > len(data):
            raise InputError(f"{self.path.name}: bufferView {view_index} (bytes {offset}..{offset}+{length}) "
                             f"lies outside buffer {buffer_index} ({len(data)} bytes); truncated or corrupt file?")
        return memoryview(data)[offset:offset + length]


def _describe_non_gltf(head: bytes) -> str:
    if not head:
        return "the file is empty"
    for magic, kind in _KNOWN_MAGICS:
        if head.startswith(magic):
            return f"it looks like {kind}"
    return "it starts with bytes " + " ".join(f"{b:02x}" for b in head[:8])


def _reject_constant(name: str):
    raise ValueError(f"{name} is not valid JSON")


def _too_deep(document, limit: int) -> bool:
    """True when arrays / objects nest deeper than ``limit`` (iterative: no recursion to exhaust)."""
    stack = [(document, 1)]
    while stack:
        value, depth = stack.pop()
        if depth > limit:
            return True
        children = value.values() if isinstance(value, dict) else value
        stack.extend((child, depth + 1) for child in children if isinstance(child, (dict, list)))
    return False


def _parse_json(text_bytes: bytes, path: Path) -> dict:
    try:
        text = text_bytes.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: the glTF JSON is not UTF-8 ({exc})") from None
    try:
        document = json.loads(text, parse_constant=_reject_constant)
    except RecursionError:
        document = None
    except ValueError as exc:  # JSONDecodeError is a ValueError
        raise InputError(f"{path}: the glTF JSON cannot be parsed ({exc})") from None
    # Copying and writing the document recurse: refuse depths they could not handle.
    if document is None or _too_deep(document, MAX_JSON_DEPTH):
        raise InputError(f"{path}: the glTF JSON nests deeper than {MAX_JSON_DEPTH} levels; refused")
    if not isinstance(document, dict):
        raise InputError(f"{path}: the glTF JSON is not an object")
    version = str(document.get("asset", {}).get("version", "")) if isinstance(document.get("asset"), dict) else ""
    if not version.startswith("2."):
        raise InputError(f"{path}: not a glTF 2.0 file (asset.version is {version or 'missing'!r})")
    check_structure(document, path.name)
    unknown = [e for e in document.get("extensionsRequired", [])
               if e not in SUPPORTED_REQUIRED_EXTENSIONS and e not in COMPRESSION_EXTENSIONS]
    if unknown:
        names = ", ".join(repr(e[:60]) for e in unknown[:5])
        raise InputError(f"{path}: the file requires extension(s) {names}, which skinlod does not support "
                         "(a reader must refuse such a file)")
    return document


def _split_glb(data: bytes, path: Path) -> tuple[dict, bytes | None]:
    """Header and chunks of a binary glTF, checked for truncation."""
    if len(data) < 20:
        raise InputError(f"{path}: truncated .glb ({len(data)} bytes, smaller than the GLB header)")
    _, version, total_length = struct.unpack_from("<4sII", data, 0)
    if version != 2:
        raise InputError(f"{path}: GLB container version {version} is not supported (glTF 2.0 only)")
    if total_length > len(data):
        raise InputError(f"{path}: truncated .glb: the header says {total_length} bytes, the file has {len(data)}")
    offset = 12
    json_chunk: bytes | None = None
    bin_chunk: bytes | None = None
    while offset + 8 <= total_length:
        chunk_length, chunk_type = struct.unpack_from("<II", data, offset)
        offset += 8
        if offset + chunk_length > total_length:
            raise InputError(f"{path}: truncated .glb: a chunk of {chunk_length} bytes at byte {offset} "
                             f"runs past the end ({total_length} bytes)")
        chunk = data[offset:offset + chunk_length]
        if json_chunk is None:
            if chunk_type != GLB_CHUNK_JSON:
                raise InputError(f"{path}: malformed .glb: the first chunk is not JSON")
            json_chunk = chunk
        elif chunk_type == GLB_CHUNK_BIN and bin_chunk is None:
            bin_chunk = chunk
        offset += chunk_length
    if json_chunk is None:
        raise InputError(f"{path}: malformed .glb: no JSON chunk")
    return _parse_json(json_chunk, path), bin_chunk


def load_source(path: str | Path, allowed_roots: Iterable[str | Path] = ()) -> GltfSource:
    """Read ``path`` (``.glb`` or ``.gltf``) and all its buffers; the file is only read, never written.

    External URIs resolve inside the file's folder or ``allowed_roots`` only (see
    :class:`skinlod.io.resources.ResourcePolicy`)."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if not path.is_file():
        raise InputError(f"{path}: not a file")
    data = read_regular_file(path, str(path))
    is_glb = data[:4] == GLB_MAGIC
    bin_chunk = None
    if is_glb:
        document, bin_chunk = _split_glb(data, path)
    else:
        stripped = data.lstrip(b"\xef\xbb\xbf \t\r\n")
        if not stripped.startswith(b"{"):
            raise InputError(f"{path}: not a glTF file ({_describe_non_gltf(data)})")
        document = _parse_json(data, path)

    base_dir = path.parent
    policy = ResourcePolicy(base_dir, allowed_roots)
    buffers: list[bytes] = []
    resources: list[Path] = []
    for index, buffer in enumerate(document.get("buffers", [])):
        what = f"{path.name}: buffer {index}"
        uri = buffer.get("uri")
        declared = buffer.get("byteLength")
        if not isinstance(declared, int) or declared < 0:
            raise InputError(f"{what}: byteLength missing or invalid ({declared!r})")
        if uri is None:
            if not is_glb or index != 0:
                raise InputError(f"{what} has no uri and is not the GLB binary chunk")
            if bin_chunk is None:
                raise InputError(f"{what}: the .glb has no BIN chunk (truncated file?)")
            content = bin_chunk
        elif uri.startswith("data:"):
            content, _ = decode_data_uri(uri, what)
        else:
            file = policy.resolve(uri, what)
            if not file.exists():  # a FIFO or device exists: policy.read refuses it by name
                raise InputError(f"{what}: external file {uri!r} not found next to {path.name}")
            content = policy.read(file, what, uri)
            resources.append(file)
        if len(content) < declared:
            raise InputError(f"{what} holds {len(content)} bytes, fewer than its byteLength {declared} "
                             "(truncated file?)")
        # Views are checked against the declared length (the BIN chunk may carry padding past it).
        buffers.append(content if len(content) == declared else content[:declared])
    image_files: dict[int, Path] = {}
    for index, image in enumerate(document.get("images", [])):
        uri = image.get("uri")
        if isinstance(uri, str) and not uri.startswith("data:"):
            file = policy.resolve(uri, f"{path.name}: image {index}")
            image_files[index] = file
            if file.is_file():
                resources.append(file)
            elif file.exists():  # the writer would block on a FIFO or read a device forever
                raise UnsafePathError(f"{path.name}: image {index}: external file {uri!r} is not a regular file "
                                      "(a device, FIFO or socket); refused")
    return GltfSource(path=path, gltf=document, buffers=buffers, base_dir=base_dir, is_glb=is_glb,
                      resources=resources, image_files=image_files)


def check_no_compression(source: GltfSource) -> None:
    """Refuse files whose geometry is stored compressed (decoding them raw would be garbage)."""
    name = source.path.name
    for mesh_index, mesh in enumerate(source.gltf.get("meshes", [])):
        for prim_index, prim in enumerate(mesh.get("primitives", [])):
            for ext in (prim.get("extensions") or {}):
                if ext in COMPRESSION_EXTENSIONS:
                    raise InputError(
                        f"{name}: mesh {mesh_index} ({mesh.get('name', 'unnamed')!r}) primitive {prim_index} is "
                        f"compressed with {ext}, which skinlod does not decode; decompress it first "
                        "(e.g. `gltf-transform copy` or Blender re-export without compression)")
    for view_index, view in enumerate(source.gltf.get("bufferViews", [])):
        for ext in (view.get("extensions") or {}):
            if ext in COMPRESSION_EXTENSIONS:
                raise InputError(f"{name}: bufferView {view_index} is compressed with {ext}, which skinlod does "
                                 "not decode; decompress it first (e.g. `gltfpack` without -c)")

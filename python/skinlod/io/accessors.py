"""Decoding glTF accessors into numpy arrays: byte strides, sparse substitution, normalized integers,
every component type (KHR_mesh_quantization allows integer positions, normals, texture coordinates).
"""
from __future__ import annotations

import numpy as np

from skinlod.errors import InputError
from skinlod.limits import MAX_ACCESSOR_COUNT, check_count

from ._container import GltfSource

BYTE, UNSIGNED_BYTE, SHORT, UNSIGNED_SHORT, UNSIGNED_INT, FLOAT = 5120, 5121, 5122, 5123, 5125, 5126

COMPONENT_DTYPES: dict[int, np.dtype] = {
    BYTE: np.dtype("<i1"),
    UNSIGNED_BYTE: np.dtype("<u1"),
    SHORT: np.dtype("<i2"),
    UNSIGNED_SHORT: np.dtype("<u2"),
    UNSIGNED_INT: np.dtype("<u4"),
    FLOAT: np.dtype("<f4"),
}
TYPE_COMPONENTS: dict[str, int] = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_MATRIX_ROWS = {"MAT2": 2, "MAT3": 3, "MAT4": 4}
# Divisors of normalized integers (glTF 2.0 spec, "Animation" / "Accessor" normalization formulas).
_NORMALIZE_DIVISOR = {BYTE: 127.0, UNSIGNED_BYTE: 255.0, SHORT: 32767.0, UNSIGNED_SHORT: 65535.0,
                      UNSIGNED_INT: 4294967295.0}


def _accessor(source: GltfSource, index: int, what: str) -> dict:
    accessors = source.gltf.get("accessors", [])
    if not isinstance(index, int) or not 0 <= index < len(accessors):
        raise InputError(f"{source.path.name}: {what} refers to accessor {index}, "
                         f"but the file has {len(accessors)} accessors")
    return accessors[index]


def _layout(acc: dict, where: str) -> tuple[np.dtype, int, int, list[int]]:
    """(dtype, components, element bytes, byte offset of each component within an element)."""
    ctype, atype = acc.get("componentType"), acc.get("type")
    if ctype not in COMPONENT_DTYPES:
        raise InputError(f"{where}: unknown componentType {ctype!r}")
    if atype not in TYPE_COMPONENTS:
        raise InputError(f"{where}: unknown type {atype!r}")
    dtype = COMPONENT_DTYPES[ctype]
    size = dtype.itemsize
    if atype in _MATRIX_ROWS and size < 4:
        # Matrix columns start on 4-byte boundaries (spec: "Data alignment").
        rows = _MATRIX_ROWS[atype]
        column_bytes = -(-rows * size // 4) * 4
        offsets = [c * column_bytes + r * size for c in range(rows) for r in range(rows)]
        return dtype, rows * rows, rows * column_bytes, offsets
    n = TYPE_COMPONENTS[atype]
    return dtype, n, n * size, [i * size for i in range(n)]


def _gather(source: GltfSource, view_index: int, byte_offset: int, count: int, dtype: np.dtype,
            n: int, element_bytes: int, offsets: list[int], stride: int | None, where: str) -> np.ndarray:
    """``count`` elements from a bufferView, shape (count, n) of ``dtype``."""
    raw = source.buffer_view_bytes(view_index, where)
    stride = stride or element_bytes
    if stride < element_bytes:
        raise InputError(f"{where}: byteStride {stride} is smaller than one element ({element_bytes} bytes)")
    if byte_offset < 0:
        raise InputError(f"{where}: negative byteOffset {byte_offset}")
    if count == 0:
        return np.zeros((0, n), dtype)
    needed = byte_offset + stride * (count - 1) + element_bytes
    if needed > len(raw):
        raise InputError(f"{where}: {count} elements need {needed} bytes of bufferView {view_index}, "
                         f"which has {len(raw)} (accessor out of its buffer range)")
    data = np.frombuffer(raw, dtype=np.uint8)
    rows = np.lib.stride_tricks.as_strided(data[byte_offset:], shape=(count, element_bytes),
                                           strides=(stride, 1), writeable=False)
    packed = offsets == [i * dtype.itemsize for i in range(n)]
    if not packed:  # padded matrix columns: pick the component bytes out of each element
        picks = np.concatenate([np.arange(o, o + dtype.itemsize) for o in offsets])
        rows = rows[:, picks]
    return np.ascontiguousarray(rows).view(dtype).reshape(count, n)


def read_accessor(source: GltfSource, index: int, what: str) -> np.ndarray:
    """Accessor ``index`` as stored: shape (count, components), dtype of its componentType.

    Matrices come out flat in glTF's column-major order, e.g. (count, 16) for MAT4. ``what`` names the
    accessor's user for error messages ("mesh 'Fox' primitive 0 POSITION").
    """
    acc = _accessor(source, index, what)
    where = f"{source.path.name}: {what} (accessor {index})"
    dtype, n, element_bytes, offsets = _layout(acc, where)
    count = acc.get("count")
    if not isinstance(count, int) or count < 0:
        raise InputError(f"{where}: invalid count {count!r}")
    view_index = acc.get("bufferView")
    if view_index is None:
        # Spec: no bufferView means zeros (then sparse overrides). Nothing backs ``count`` then, so refuse
        # absurd claims instead of allocating gigabytes.
        limit = 64 * 2**20 + 64 * sum(len(b) for b in source.buffers)
        if count * n * dtype.itemsize > limit:
            raise InputError(f"{where}: count {count} is implausibly large for an accessor without bufferView")
        values = np.zeros((count, n), dtype)
    else:
        check_count(count, MAX_ACCESSOR_COUNT, f"{where}: element count")
        stride = source.gltf.get("bufferViews", [])[view_index].get("byteStride") \
            if isinstance(view_index, int) and 0 <= view_index < len(source.gltf.get("bufferViews", [])) else None
        values = _gather(source, view_index, int(acc.get("byteOffset", 0)), count, dtype, n,
                         element_bytes, offsets, stride, where).copy()
    sparse = acc.get("sparse")
    if sparse:
        values = _apply_sparse(source, sparse, values, dtype, n, element_bytes, offsets, where)
    return values


def _apply_sparse(source: GltfSource, sparse: dict, values: np.ndarray, dtype: np.dtype, n: int,
                  element_bytes: int, offsets: list[int], where: str) -> np.ndarray:
    count = sparse.get("count")
    indices_info, values_info = sparse.get("indices") or {}, sparse.get("values") or {}
    if not isinstance(count, int) or count < 1:
        raise InputError(f"{where}: sparse.count must be a positive integer, got {count!r}")
    index_type = indices_info.get("componentType")
    if index_type not in (UNSIGNED_BYTE, UNSIGNED_SHORT, UNSIGNED_INT):
        raise InputError(f"{where}: sparse indices componentType {index_type!r} is not an unsigned integer type")
    index_dtype = COMPONENT_DTYPES[index_type]
    idx = _gather(source, indices_info.get("bufferView"), int(indices_info.get("byteOffset", 0)), count,
                  index_dtype, 1, index_dtype.itemsize, [0], None, where + " sparse indices")[:, 0]
    if idx.size and int(idx.max()) >= len(values):
        raise InputError(f"{where}: sparse index {int(idx.max())} is out of range (count {len(values)})")
    substitutes = _gather(source, values_info.get("bufferView"), int(values_info.get("byteOffset", 0)), count,
                          dtype, n, element_bytes, offsets, None, where + " sparse values")
    values = values.copy() if not values.flags.writeable else values
    values[idx.astype(np.int64)] = substitutes
    return values


def to_float(values: np.ndarray, component_type: int, normalized: bool) -> np.ndarray:
    """Stored accessor values as float64: normalized integers mapped to [0,1] / [-1,1] per the spec."""
    out = values.astype(np.float64)
    if normalized and component_type != FLOAT:
        out /= _NORMALIZE_DIVISOR[component_type]
        if component_type in (BYTE, SHORT):
            np.maximum(out, -1.0, out=out)
    return out


def read_float(source: GltfSource, index: int, what: str) -> np.ndarray:
    """Accessor ``index`` decoded to float64 (count, components), normalized integers converted."""
    acc = _accessor(source, index, what)
    return to_float(read_accessor(source, index, what), acc.get("componentType"), bool(acc.get("normalized")))


def accessor_info(source: GltfSource, index: int, what: str) -> dict:
    """The accessor's JSON object (range-checked index)."""
    return _accessor(source, index, what)

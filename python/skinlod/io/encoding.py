"""Typed arrays for glTF accessors: weights quantized to sum exactly, normalized components, skin sets.

Owns how float arrays become the component types the writer stores: ``u8`` / ``u16`` weights whose
rows sum exactly to 255 / 65535 (largest remainder), normalized integer attributes (the inverse of the
reader's decoding), and the JOINTS_i / WEIGHTS_i sets of four a skinned primitive carries.
"""
from __future__ import annotations

import numpy as np

from .accessors import BYTE, COMPONENT_DTYPES, FLOAT, SHORT, UNSIGNED_BYTE, UNSIGNED_INT, UNSIGNED_SHORT


def quantize_weights(weights: np.ndarray, total: int) -> np.ndarray:
    """(n,q) rows summing to 1 -> (n,q) int64 rows summing exactly to ``total`` (largest remainder)."""
    scaled = weights * total
    base = np.floor(scaled).astype(np.int64)
    deficit = total - base.sum(axis=1)
    remainder = scaled - base
    order = np.argsort(-remainder, axis=1, kind="stable")
    rank = np.empty_like(order)
    np.put_along_axis(rank, order, np.arange(weights.shape[1])[None, :].repeat(len(weights), 0), axis=1)
    return base + (rank < deficit[:, None])


def encode_components(values: np.ndarray, component_type: int, normalized: bool) -> np.ndarray:
    """Float values (count,c) -> array of ``component_type`` (the inverse of the reader's decoding)."""
    if component_type == FLOAT:
        return values.astype(np.float32)
    dtype = COMPONENT_DTYPES[component_type]
    info = np.iinfo(dtype)
    scaled = values * (info.max if normalized else 1.0)
    low = -info.max if normalized and info.min < 0 else info.min  # normalized signed: -max..max
    return np.clip(np.rint(scaled), low, info.max).astype(dtype)


def encode_skin_sets(joints: np.ndarray, weights: np.ndarray, weights_type: str,
                    bone_count: int) -> list[tuple[np.ndarray, np.ndarray, int, int]]:
    """(joints, weights, weight componentType, joint componentType) per JOINTS_i/WEIGHTS_i set."""
    if weights_type == "float":
        values, weight_ctype = weights.astype(np.float32), FLOAT
    else:
        total = 255 if weights_type == "u8" else 65535
        quantized = quantize_weights(weights, total)
        values = quantized.astype(np.uint8 if total == 255 else np.uint16)
        weight_ctype = UNSIGNED_BYTE if total == 255 else UNSIGNED_SHORT
    joints = np.where(values > 0, joints, 0)  # unused slots point at joint 0
    used = max(int((values > 0).sum(axis=1).max(initial=1)), 1)
    # Quantization can zero a small weight; compaction already sorted rows by decreasing weight.
    width = -(-used // 4) * 4
    pad = width - joints.shape[1]
    if pad > 0:
        joints = np.pad(joints, ((0, 0), (0, pad)))
        values = np.pad(values, ((0, 0), (0, pad)))
    joints, values = joints[:, :width], values[:, :width]
    joint_dtype, joint_ctype = (np.uint8, UNSIGNED_BYTE) if bone_count <= 256 else (np.uint16, UNSIGNED_SHORT)
    joints = joints.astype(joint_dtype)
    return [(joints[:, i:i + 4], values[:, i:i + 4], weight_ctype, joint_ctype) for i in range(0, width, 4)]


# Vertex attribute formats the spec allows (componentType, normalized) per semantic; KHR_mesh_quantization
# allows more for NORMAL, TANGENT and TEXCOORD_n. Custom attributes (_NAME) take any format.
_NORMALIZED_8_16 = {(BYTE, True), (UNSIGNED_BYTE, True), (SHORT, True), (UNSIGNED_SHORT, True)}
_CORE_FORMATS = {"NORMAL": {(FLOAT, False)}, "TANGENT": {(FLOAT, False)},
                 "TEXCOORD": {(FLOAT, False), (UNSIGNED_BYTE, True), (UNSIGNED_SHORT, True)},
                 "COLOR": {(FLOAT, False), (UNSIGNED_BYTE, True), (UNSIGNED_SHORT, True)}}
_QUANTIZED_FORMATS = {"NORMAL": {(BYTE, True), (SHORT, True)}, "TANGENT": {(BYTE, True), (SHORT, True)},
                      "TEXCOORD": _NORMALIZED_8_16 | {(BYTE, False), (UNSIGNED_BYTE, False), (SHORT, False),
                                                     (UNSIGNED_SHORT, False)}}


def allowed_format(name: str, component_type: int, normalized: bool, quantized: bool) -> bool:
    """Whether attribute ``name`` may be stored as ``component_type`` / ``normalized`` (``quantized``: the
    file uses KHR_mesh_quantization)."""
    semantic = name.split("_")[0] if not name.startswith("_") else "_"
    if semantic not in _CORE_FORMATS:
        return component_type != UNSIGNED_INT or semantic == "_"
    formats = _CORE_FORMATS[semantic] | (_QUANTIZED_FORMATS.get(semantic, set()) if quantized else set())
    return (component_type, bool(normalized)) in formats


def unit_rows(values: np.ndarray, fallback, tolerance: float = 5e-5) -> tuple[np.ndarray, int]:
    """Rows of ``values`` (n,3+) whose first three components are not of unit length: normalised, or
    ``fallback()`` (n,3), called only then, where zero or not finite; a fourth component (a tangent's sign) made +1 or -1.
    Returns (values, rows changed)."""
    out = np.array(values, dtype=np.float64)
    xyz = out[:, :3]
    length = np.linalg.norm(xyz, axis=1)
    bad = ~(np.abs(length - 1.0) <= tolerance)
    if out.shape[1] > 3:
        bad |= ~np.isin(out[:, 3], (1.0, -1.0))
    if not bad.any():
        return values, 0
    usable = bad & np.isfinite(length) & (length > 1e-12)
    out[usable, :3] = xyz[usable] / length[usable, None]
    replace = bad & ~usable
    if replace.any():
        out[replace, :3] = fallback()[replace]
    if out.shape[1] > 3:
        out[bad, 3] = np.where(out[bad, 3] < 0, -1.0, 1.0)
    return out, int(bad.sum())


def conformed_attribute(name: str, column: np.ndarray, stored_format: tuple[int, bool], quantized: bool, fallback,
                        repairs: set[str]) -> tuple[np.ndarray, int, bool]:
    """A copied vertex attribute made valid: (values, componentType, normalized). A format the spec forbids
    for the attribute becomes float; float NORMAL / TANGENT rows become unit vectors (:func:`unit_rows`,
    ``fallback()`` the face normals). What was changed is added to ``repairs``
    (:func:`attribute_repair_lines`)."""
    component_type, normalized = stored_format
    if not allowed_format(name, component_type, normalized, quantized):
        component_type, normalized = FLOAT, False
        repairs.add(f"format:{name}")
    if name in ("NORMAL", "TANGENT") and component_type == FLOAT:
        column, changed = unit_rows(column, fallback)
        if changed:
            repairs.add("unit")
    return column, component_type, normalized


def attribute_repair_lines(repairs: set[str]) -> list[str]:
    """The report lines of :func:`conformed_attribute`'s repairs (the same for every level)."""
    lines = []
    if "unit" in repairs:
        lines.append("repaired copied NORMAL / TANGENT vectors that were not unit length: normalised (zero or "
                     "invalid ones: their face's normal)")
    formats = sorted(r.split(":", 1)[1] for r in repairs if r.startswith("format:"))
    if formats:
        lines.append(f"repaired vertex attributes {', '.join(formats)} in a format the spec does not allow for them: "
                     "written as float")
    return lines

"""Typed arrays for glTF accessors: weights quantized to sum exactly, normalized components, skin sets.

Owns how float arrays become the component types the writer stores: ``u8`` / ``u16`` weights whose
rows sum exactly to 255 / 65535 (largest remainder), normalized integer attributes (the inverse of the
reader's decoding), and the JOINTS_i / WEIGHTS_i sets of four a skinned primitive carries.
"""
from __future__ import annotations

import numpy as np

from .accessors import COMPONENT_DTYPES, FLOAT, UNSIGNED_BYTE, UNSIGNED_SHORT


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

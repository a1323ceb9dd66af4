"""Deliberately broken copies of real glTF files: one function per class of spec error that skinlod must
repair (and report in one line) or refuse, built here from the shared files (no skinlod code).

Each break takes a GLB's JSON document and binary chunk and returns the broken pair, or None when the file
has nothing to break that way (no animation, no image). ``BREAKS`` maps a name to the break, the Khronos
validator error code the broken copy has, and the words of skinlod's one-line report (a repair line on
stdout, or the refusal on stderr). Used by tests/test_io_conformance.py and bench/conformance.py.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Callable

import numpy as np

from fuzz_engine import glb, split_glb

_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


def _floats(doc: dict, blob: bytes, index: int) -> np.ndarray:
    """A tightly packed float accessor of the shared files as (count, components) float32."""
    accessor = doc["accessors"][index]
    view = doc["bufferViews"][accessor["bufferView"]]
    assert accessor["componentType"] == 5126 and not view.get("byteStride"), "shared files are tight float data"
    width = _COMPONENTS[accessor["type"]]
    start = view.get("byteOffset", 0) + accessor.get("byteOffset", 0)
    return np.frombuffer(bytes(blob[start:start + 4 * width * accessor["count"]]), "<f4").reshape(-1, width).copy()


def _append_view(doc: dict, blob: bytearray, data: bytes, stride: int | None = None) -> int:
    blob += b"\0" * (-len(blob) % 4)
    view = {"buffer": 0, "byteOffset": len(blob), "byteLength": len(data)}
    if stride:
        view["byteStride"] = stride
    blob += data
    doc["bufferViews"].append(view)
    doc["buffers"][0]["byteLength"] = len(blob)
    return len(doc["bufferViews"]) - 1


def _rewrite(doc: dict, blob: bytearray, index: int, values: np.ndarray, stride_padding: int | None = None) -> None:
    """Accessor ``index`` re-pointed at a new view holding ``values`` (each element followed by
    ``stride_padding`` bytes and the view given that byteStride, when not None)."""
    values = np.ascontiguousarray(values, dtype="<f4")
    element = values.shape[1] * 4
    if stride_padding is None:
        view = _append_view(doc, blob, values.tobytes())
    else:
        rows = np.zeros((len(values), element + stride_padding), np.uint8)
        rows[:, :element] = values.view(np.uint8).reshape(len(values), element)
        view = _append_view(doc, blob, rows.tobytes(), stride=element + stride_padding)
    accessor = doc["accessors"][index]
    accessor["bufferView"] = view
    accessor.pop("byteOffset", None)


def _sampler_accessors(doc: dict) -> list[int]:
    return sorted({s[k] for a in doc.get("animations", []) for s in a["samplers"] for k in ("input", "output")})


def _strided(padding: int):
    def strided(doc: dict, blob: bytearray):
        """byteStride on the views of the animation samplers and inverse bind matrices (an old Blender
        exporter's files, as in three.js examples)."""
        targets = _sampler_accessors(doc) + [s["inverseBindMatrices"] for s in doc.get("skins", [])
                                             if "inverseBindMatrices" in s]
        if not targets:
            return None
        for index in sorted(set(targets)):
            _rewrite(doc, blob, index, _floats(doc, blob, index), stride_padding=padding)
        return doc, blob
    return strided


def non_affine_inverse_bind(doc: dict, blob: bytearray):
    """Inverse bind matrices whose last row is not (0, 0, 0, 1) (a projective part: not a rigid bind)."""
    skin = doc["skins"][0]
    if "inverseBindMatrices" not in skin:
        return None
    matrices = _floats(doc, blob, skin["inverseBindMatrices"])
    matrices[::2, 3] = 0.25    # column-major: element 3 is row 3, column 0
    matrices[1::3, 15] = 2.0   # and element 15 the corner
    _rewrite(doc, blob, skin["inverseBindMatrices"], matrices)
    return doc, blob


def invalid_skeleton(doc: dict, blob: bytearray):
    """``skin.skeleton`` set to a joint that is not a common root of the skin's joints (its last, a leaf)."""
    skin = doc["skins"][0]
    if len(skin["joints"]) < 2:
        return None
    children = {c for node in doc["nodes"] for c in node.get("children", [])}
    leaves = [j for j in skin["joints"] if not doc["nodes"][j].get("children") and j in children]
    skin["skeleton"] = leaves[-1] if leaves else skin["joints"][-1]
    return doc, blob


def image_with_both_sources(doc: dict, blob: bytearray):
    """An embedded image that also names a file (``uri`` and ``bufferView``: exactly one is allowed)."""
    images = [image for image in doc.get("images", []) if "bufferView" in image]
    if not images:
        return None
    images[0]["uri"] = "texture.png"
    return doc, blob


def times_shifted(offset: float):
    def shifted(doc: dict, blob: bytearray):
        """Every animation key time moved by ``offset`` seconds (computed in float64, stored as float32)."""
        inputs = sorted({s["input"] for a in doc.get("animations", []) for s in a["samplers"]})
        if not inputs:
            return None
        for index in inputs:
            times = _floats(doc, blob, index).astype(np.float64) + offset
            stored = times.astype(np.float32)
            _rewrite(doc, blob, index, stored)
            doc["accessors"][index]["min"] = [float(stored.min())]
            doc["accessors"][index]["max"] = [float(stored.max())]
        return doc, blob
    return shifted


def stale_bounds(doc: dict, blob: bytearray):
    """min / max of animation inputs that do not match their data."""
    inputs = sorted({s["input"] for a in doc.get("animations", []) for s in a["samplers"]})
    if not inputs:
        return None
    for index in inputs:
        doc["accessors"][index]["max"] = [float(doc["accessors"][index]["max"][0]) + 1.0]
    return doc, blob


def non_unit_node_rotations(doc: dict, blob: bytearray):
    """Node rotations that are not unit quaternions (halved: each component stays in the schema's [-1, 1])."""
    rotated = [node for node in doc["nodes"] if "rotation" in node]
    if not rotated:
        return None
    for node in rotated[:3]:
        node["rotation"] = [0.5 * x for x in node["rotation"]]
    return doc, blob


def non_unit_rotation_keys(doc: dict, blob: bytearray):
    """Rotation keys of the animations that are not unit quaternions (halved)."""
    outputs = sorted({a["samplers"][c["sampler"]]["output"] for a in doc.get("animations", [])
                      for c in a["channels"] if c["target"].get("path") == "rotation"})
    if not outputs:
        return None
    for index in outputs[:3]:
        _rewrite(doc, blob, index, 0.5 * _floats(doc, blob, index))
    return doc, blob


def duplicate_channel(doc: dict, blob: bytearray):
    """A second channel for the same node and path (which of the two a player applies is not defined)."""
    if not doc.get("animations"):
        return None
    channels = doc["animations"][0]["channels"]
    channels.append(json.loads(json.dumps(channels[0])))
    return doc, blob


def weights_count_mismatch(doc: dict, blob: bytearray):
    """Mesh default morph ``weights`` with one more entry than the mesh has morph targets."""
    doc["meshes"][0]["weights"] = [0.0] * (len(doc["meshes"][0]["primitives"][0].get("targets") or []) + 1)
    return doc, blob


@dataclass(frozen=True)
class Break:
    apply: Callable[[dict, bytearray], tuple[dict, bytearray] | None]
    code: str       # the validator error of the broken copy
    words: str      # in skinlod's one-line report of it (the repair line or the refusal)


BREAKS: dict[str, Break] = {
    "stride-declared": Break(_strided(0), "ANIMATION_SAMPLER_ACCESSOR_WITH_BYTESTRIDE", "byteStride"),
    "stride-padded": Break(_strided(4), "SKIN_IBM_ACCESSOR_WITH_BYTESTRIDE", "byteStride"),
    "non-affine-ibm": Break(non_affine_inverse_bind, "ACCESSOR_INVALID_IBM", "inverse bind matri"),
    "invalid-skeleton": Break(invalid_skeleton, "SKIN_SKELETON_INVALID", "skeleton"),
    "image-both-sources": Break(image_with_both_sources, "ONE_OF_MISMATCH", "both a uri and a bufferView"),
    "times-minus-1e6": Break(times_shifted(-1e6), "ACCESSOR_ANIMATION_INPUT_NEGATIVE", "key times"),
    "times-minus-1": Break(times_shifted(-1.0), "ACCESSOR_ANIMATION_INPUT_NEGATIVE", "key times"),
    "stale-bounds": Break(stale_bounds, "ACCESSOR_MAX_MISMATCH", "min/max"),
    "non-unit-node-rotations": Break(non_unit_node_rotations, "ROTATION_NON_UNIT", "node rotations"),
    "non-unit-rotation-keys": Break(non_unit_rotation_keys, "ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION",
                                    "rotation keys"),
    "duplicate-channel": Break(duplicate_channel, "ANIMATION_DUPLICATE_TARGETS", "same target"),
    "weights-count": Break(weights_count_mismatch, "MESH_INVALID_WEIGHTS_COUNT", "morph weights"),
}


def broken_copy(data: bytes, name: str) -> bytes | None:
    """The GLB ``data`` with break ``name`` applied, or None when the file has nothing to break that way."""
    document, blob = split_glb(data)
    result = BREAKS[name].apply(document, bytearray(blob))
    if result is None:
        return None
    document, blob = result
    return glb(document, bytes(blob))


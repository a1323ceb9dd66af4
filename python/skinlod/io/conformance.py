"""Spec conformance of what skinlod passes through: repairs made on the output document, and the
problems it cannot repair (warned about, or refused with ``--strict``).

Repaired in the written file (each reported, one line per kind, starting with ``REPAIRED``), so that
skinlod never writes a Khronos glTF Validator error that it could have removed:

* ``ACCESSOR_MIN_MISMATCH`` / ``ACCESSOR_MAX_MISMATCH`` and missing bounds where the spec requires
  them (POSITION, animation inputs): recomputed from the data;
* ``ROTATION_NON_UNIT`` (node rotations) and ``ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION``:
  normalised (a zero quaternion becomes the identity);
* ``ACCESSOR_ANIMATION_INPUT_NEGATIVE``: the animation's key times shifted to start at 0 (all its
  samplers together, so they stay in step);
* ``DUPLICATE_ELEMENTS`` in ``skin.joints``: a repeated joint is replaced by a new child node with no
  transform of its own (the same world matrix, so the skinning is unchanged);
* ``ANIMATION_CHANNEL_TARGET_NODE_WEIGHTS_NO_MORPHS``: the channel (which moves nothing) is dropped.

The writer also drops morph-target attributes that the written primitive lacks
(``MESH_PRIMITIVE_MORPH_TARGET_NO_BASE_ACCESSOR``). Not repaired (:func:`unrepaired_problems`):
``ANIMATION_DUPLICATE_TARGETS`` (which channel a player keeps is not defined) and mesh ``weights``
whose length is not the number of morph targets.
"""
from __future__ import annotations

import numpy as np

from skinlod.errors import InputError

from ._container import GltfSource
from .accessors import FLOAT, read_accessor, read_float

REPAIRED = "repaired"
# Quaternions further than this from unit length are normalised (the validator's tolerance is looser).
UNIT_TOLERANCE = 1e-5


def repair_document(doc: dict, source: GltfSource, add_accessor) -> list[str]:
    """Repair ``doc`` (a copy of ``source.gltf`` about to be written) in place; returns the report lines.
    ``add_accessor(values, type, component_type, bounds=...)`` appends an accessor to the output
    (the writer's buffer builder) and returns its index."""
    return [*_node_rotations(doc), *_duplicate_joints(doc), *_weight_channels_without_targets(doc),
            *_animation_data(doc, source, add_accessor)]


def unrepaired_problems(gltf: dict) -> list[str]:
    """Validator errors of the input that the output keeps: one line per problem, naming where."""
    problems = []
    for a, animation in enumerate(gltf.get("animations", [])):
        seen = set()
        for c, channel in enumerate(animation.get("channels", [])):
            target = channel.get("target") or {}
            key = (target.get("node"), target.get("path"))
            if key[0] is not None and key in seen:
                problems.append(f"animation {a} channel {c}: a second channel for node {key[0]} {key[1]} "
                                "(ANIMATION_DUPLICATE_TARGETS)")
            seen.add(key)
    for m, mesh in enumerate(gltf.get("meshes", [])):
        targets = {len(p.get("targets") or []) for p in mesh.get("primitives", [])}
        if "weights" in mesh and targets and len(mesh["weights"]) != max(targets):
            problems.append(f"mesh {m}: {len(mesh['weights'])} default morph weights for {max(targets)} targets "
                            "(MESH_INVALID_WEIGHTS_COUNT)")
    return problems


def _node_rotations(doc: dict) -> list[str]:
    fixed = 0
    for node in doc.get("nodes", []):
        rotation = node.get("rotation")
        if rotation is None:
            continue
        q = np.asarray(rotation, dtype=np.float64)
        length = float(np.linalg.norm(q))
        if abs(length - 1.0) > UNIT_TOLERANCE:
            node["rotation"] = [0.0, 0.0, 0.0, 1.0] if length < 1e-12 else [float(x) for x in q / length]
            fixed += 1
    return [f"{REPAIRED} {fixed} node rotation(s) that were not unit quaternions (normalised)"] if fixed else []


def _duplicate_joints(doc: dict) -> list[str]:
    added = 0
    nodes = doc.get("nodes", [])
    for skin in doc.get("skins", []):
        seen = set()
        for slot, joint in enumerate(skin.get("joints", [])):
            if joint in seen:
                stand_in = {"name": f"{nodes[joint].get('name') or f'node{joint}'}_joint{slot}"}
                nodes.append(stand_in)
                nodes[joint].setdefault("children", []).append(len(nodes) - 1)
                skin["joints"][slot] = len(nodes) - 1
                added += 1
            seen.add(skin["joints"][slot])
    return [f"{REPAIRED} {added} repeated skin joint(s): each now a child node of its joint with no transform "
            "(same skinning)"] if added else []


def _weight_channels_without_targets(doc: dict) -> list[str]:
    nodes, meshes = doc.get("nodes", []), doc.get("meshes", [])

    def has_targets(node_index) -> bool:
        mesh_index = nodes[node_index].get("mesh") if isinstance(node_index, int) else None
        return mesh_index is not None and any(p.get("targets") for p in meshes[mesh_index].get("primitives", []))

    dropped = 0
    for animation in doc.get("animations", []):
        kept = [c for c in animation.get("channels", [])
                if (c.get("target") or {}).get("path") != "weights" or has_targets(c["target"].get("node"))]
        dropped += len(animation.get("channels", [])) - len(kept)
        animation["channels"] = kept
    return [f"{REPAIRED} dropped {dropped} morph-weight animation channel(s) whose node has no morph targets"] \
        if dropped else []


def _animation_data(doc: dict, source: GltfSource, add_accessor) -> list[str]:
    shifted, normalised = [], 0
    for a, animation in enumerate(doc.get("animations", [])):
        samplers = animation.get("samplers", [])
        rotation_samplers = {c.get("sampler") for c in animation.get("channels", [])
                             if (c.get("target") or {}).get("path") == "rotation"}
        starts = [float(read_float(source, s["input"], f"animation {a} input").min(initial=0.0)) for s in samplers]
        start = min(starts, default=0.0)
        for s, sampler in enumerate(samplers):
            if start < 0:
                times = read_float(source, sampler["input"], f"animation {a} input")[:, 0] - start
                sampler["input"] = add_accessor(times.astype(np.float32)[:, None], "SCALAR", FLOAT, bounds=True)
            if s in rotation_samplers:
                values = read_float(source, sampler["output"], f"animation {a} output")
                cubic = sampler.get("interpolation") == "CUBICSPLINE"
                keys = values[1::3] if cubic else values  # cubic: in-tangent, value, out-tangent per key
                lengths = np.linalg.norm(keys, axis=1)
                bad = np.abs(lengths - 1.0) > UNIT_TOLERANCE
                if values.shape[1] == 4 and bad.any():
                    keys = np.where(lengths[:, None] < 1e-12, [0.0, 0.0, 0.0, 1.0],
                                    keys / np.maximum(lengths, 1e-12)[:, None])
                    if cubic:
                        values = values.copy()
                        values[1::3] = keys
                    else:
                        values = keys
                    sampler["output"] = add_accessor(values.astype(np.float32), "VEC4", FLOAT)
                    normalised += int(bad.sum())
        if start < 0:
            shifted.append(f"{animation.get('name') or a!r} by {-start:g} s")
    notes = []
    if shifted:
        notes.append(f"{REPAIRED} negative animation key times: shifted {', '.join(shifted)} to start at 0")
    if normalised:
        notes.append(f"{REPAIRED} {normalised} animation rotation key(s) that were not unit quaternions (normalised)")
    return notes


def repair_bounds(doc: dict, source: GltfSource) -> list[str]:
    """min / max of the input's accessors that ``doc`` still uses, where present or required (run once the
    replaced meshes point at their new accessors, so that only passed-through data is read)."""
    referenced, required = set(), set()
    for mesh in doc.get("meshes", []):
        for prim in mesh.get("primitives", []):
            attributes = prim.get("attributes") or {}
            referenced.update(attributes.values())
            referenced.update([prim["indices"]] if "indices" in prim else [])
            required.update([attributes["POSITION"]] if "POSITION" in attributes else [])
            for target in prim.get("targets") or []:
                referenced.update(target.values())
                required.update([target["POSITION"]] if "POSITION" in target else [])
    referenced.update(s["inverseBindMatrices"] for s in doc.get("skins", []) if "inverseBindMatrices" in s)
    for animation in doc.get("animations", []):
        required.update(s["input"] for s in animation.get("samplers", []))
        referenced.update(s["output"] for s in animation.get("samplers", []))
    referenced |= required
    original = len(source.gltf.get("accessors", []))
    fixed = 0
    for index in sorted(i for i in referenced if isinstance(i, int) and i < original):
        accessor = doc["accessors"][index]
        if (index not in required and "min" not in accessor and "max" not in accessor) or not accessor.get("count"):
            continue
        try:
            values = read_accessor(source, index, f"accessor {index}")
        except InputError:  # data skinlod never decoded (an extension's): left as it is
            continue
        if values.dtype.kind == "f":
            values = values.astype(np.float32)
        low, high = values.min(axis=0), values.max(axis=0)
        if not (_same(accessor.get("min"), low) and _same(accessor.get("max"), high)):
            accessor["min"], accessor["max"] = [v.item() for v in low], [v.item() for v in high]
            fixed += 1
    return [f"{REPAIRED} min/max of {fixed} accessor(s) (missing or not matching the data)"] if fixed else []


def _same(declared, actual: np.ndarray) -> bool:
    """Declared bounds equal to the data's, compared in the data's own type (as the validator does)."""
    if not isinstance(declared, list) or len(declared) != len(actual):
        return False
    try:
        return bool(np.array_equal(np.asarray(declared, dtype=np.float64).astype(actual.dtype), actual))
    except (TypeError, ValueError, OverflowError):
        return False

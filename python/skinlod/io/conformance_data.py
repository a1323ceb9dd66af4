"""Spec conformance of the binary data skinlod passes through (animation samplers, inverse bind matrices,
accessor layouts, bounds): what is repaired in the output document, and what is refused.

Repairs (each returns one ``repaired <problem>: <what was done>`` line per kind):

* animation key times: negative times shifted, per animation, to start at 0 (in float64, before the
  float32 store); times equal to the one before (a float32 store of times too close together, e.g.
  shifted by -1e6 s) moved one float32 step later, so that they increase strictly;
* rotation keys that are not unit quaternions: normalised (a zero one becomes the identity);
* inverse bind matrices whose last row is not (0, 0, 0, 1): recomputed from the joint's rest world
  transform (the reader poses with the same matrices: :func:`affine_inverse_binds`);
* animation-sampler, inverse-bind-matrix and index accessors on a bufferView with a ``byteStride``
  (allowed for vertex data only): re-encoded tightly in a view of their own;
* ``min`` / ``max`` missing where required or not matching the data: recomputed (:func:`repair_bounds`).

Refused (:func:`refusals`, one line each): sampler accessors of a format the spec does not allow
(times that are not float scalars, outputs that are not float or normalised integers of the path's
width) or of the wrong count, and inverse bind matrices to repair whose joint's rest transform cannot
be inverted.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from skinlod.errors import InputError

from ._container import GltfSource
from .accessors import (BYTE, COMPONENT_DTYPES, FLOAT, SHORT, UNSIGNED_BYTE, UNSIGNED_INT, UNSIGNED_SHORT,
                        read_accessor, read_float)
from .buffers import ARRAY_BUFFER
from .materials import texcoords_read
from .transforms import NodeGraph

REPAIRED = "repaired"
# Quaternions further than this from unit length are normalised (the validator's tolerance is looser).
UNIT_TOLERANCE = 1e-5
_PATH_TYPES = {"translation": ("VEC3", {FLOAT}), "scale": ("VEC3", {FLOAT}),
               "rotation": ("VEC4", {FLOAT, BYTE, UNSIGNED_BYTE, SHORT, UNSIGNED_SHORT}),
               "weights": ("SCALAR", {FLOAT, BYTE, UNSIGNED_BYTE, SHORT, UNSIGNED_SHORT})}

AddAccessor = Callable[..., int]


def repair_line(problem: str, action: str) -> str:
    """The one report line of a repair; ``problem`` must not contain ': ' (--strict quotes it alone)."""
    return f"{REPAIRED} {problem}: {action}"


# ---------------------------------------------------------------------------------------------- animations

def _increasing_float32(times: np.ndarray) -> tuple[np.ndarray, int]:
    """float64 key times -> float32 that increase strictly (ties moved one float32 step later each)."""
    stored = times.astype(np.float32)
    moved = 0
    for i in range(1, len(stored)):
        if stored[i] <= stored[i - 1]:
            stored[i] = np.nextafter(stored[i - 1], np.float32(np.inf))
            moved += 1
    return stored, moved


def repair_animation_data(doc: dict, source: GltfSource, add_accessor: AddAccessor) -> list[str]:
    shifted, tied, normalised = [], 0, 0
    for a, animation in enumerate(doc.get("animations", [])):
        samplers = animation.get("samplers", [])
        rotation_samplers = {c.get("sampler") for c in animation.get("channels", [])
                             if (c.get("target") or {}).get("path") == "rotation"}
        inputs = {s["input"]: read_float(source, s["input"], f"animation {a} input")[:, 0] for s in samplers}
        start = min((float(t.min(initial=0.0)) for t in inputs.values()), default=0.0)
        new_inputs: dict[int, int] = {}
        for original, times in inputs.items():
            rebased = times - start if start < 0 else times  # float64: exact for float32 inputs
            stored, moved = _increasing_float32(rebased)
            if start < 0 or moved:
                new_inputs[original] = add_accessor(stored[:, None], "SCALAR", FLOAT, bounds=True)
                tied += moved
        for s, sampler in enumerate(samplers):
            original_input = sampler["input"]
            if original_input in new_inputs:
                sampler["input"] = new_inputs[original_input]
            if s in rotation_samplers:
                normalised += _normalise_rotation_keys(sampler, source, a, add_accessor)
        if start < 0:
            shifted.append(f"{animation.get('name') or a!r} by {-start:g} s")
    notes = []
    moved = f"{tied} key times not after the one before (ties of the float32 store) each moved one float32 " \
        "step later" if tied else ""
    if shifted:  # one line for the key times, whatever was done to them
        notes.append(repair_line("negative animation key times", f"shifted {', '.join(shifted)} to start at 0 "
                                 f"(in double precision){'; ' + moved if moved else ''}"))
    elif tied:
        notes.append(repair_line(f"{tied} animation key times not after the one before", "each moved one float32 "
                                 "step later (the keys stay in order)"))
    if normalised:
        notes.append(repair_line(f"{normalised} animation rotation keys that were not unit quaternions",
                                 "normalised"))
    return notes


def _normalise_rotation_keys(sampler: dict, source: GltfSource, a: int, add_accessor: AddAccessor) -> int:
    values = read_float(source, sampler["output"], f"animation {a} output")
    if values.shape[1] != 4:
        return 0
    cubic = sampler.get("interpolation") == "CUBICSPLINE"
    keys = values[1::3] if cubic else values  # cubic: in-tangent, value, out-tangent per key
    lengths = np.linalg.norm(keys, axis=1)
    bad = np.abs(lengths - 1.0) > UNIT_TOLERANCE
    if not bad.any():
        return 0
    keys = np.where(lengths[:, None] < 1e-12, [0.0, 0.0, 0.0, 1.0], keys / np.maximum(lengths, 1e-12)[:, None])
    if cubic:
        values = values.copy()
        values[1::3] = keys
    else:
        values = keys
    sampler["output"] = add_accessor(values.astype(np.float32), "VEC4", FLOAT)
    return int(bad.sum())


def _sampler_problems(source: GltfSource) -> list[str]:
    """Sampler accessors whose format or count the spec does not allow (not repairable: the data means
    something else than key times or values)."""
    gltf, problems = source.gltf, []
    accessors = gltf.get("accessors", [])
    for a, animation in enumerate(gltf.get("animations", [])):
        for s, sampler in enumerate(animation.get("samplers", [])):
            times, values = accessors[sampler["input"]], accessors[sampler["output"]]
            where = f"animation {a} sampler {s}"
            if times.get("type") != "SCALAR" or times.get("componentType") != FLOAT or times.get("normalized"):
                problems.append(f"{where}: key times must be float scalars, not {times.get('type')} of component "
                                f"type {times.get('componentType')} (ANIMATION_SAMPLER_INPUT_ACCESSOR_INVALID_FORMAT)")
                continue
            keys = times.get("count", 0) * (3 if sampler.get("interpolation") == "CUBICSPLINE" else 1)
            for c, channel in enumerate(animation.get("channels", [])):
                path = (channel.get("target") or {}).get("path")
                if channel.get("sampler") != s or path not in _PATH_TYPES:
                    continue
                kind, component_types = _PATH_TYPES[path]
                ctype = values.get("componentType")
                normalized_ok = ctype == FLOAT or bool(values.get("normalized"))
                if values.get("type") != kind or ctype not in component_types or not normalized_ok:
                    problems.append(f"{where}: {path} values of type {values.get('type')} and component type "
                                    f"{ctype} are not allowed (ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_FORMAT)")
                elif path != "weights" and values.get("count") != keys:
                    problems.append(f"{where}: {values.get('count')} {path} values for {keys} keys "
                                    "(ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_COUNT)")
                elif path == "weights" and (keys == 0 or values.get("count", 0) % keys):
                    problems.append(f"{where}: {values.get('count')} morph weights are not a multiple of its "
                                    f"{keys} keys (ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_COUNT)")
    return problems


# ---------------------------------------------------------------------------------------------- inverse bind matrices

def _non_affine(matrices: np.ndarray) -> np.ndarray:
    """(B,) bool: glTF column-major (B,16) matrices whose last row is not exactly (0, 0, 0, 1)."""
    return (matrices[:, 3] != 0) | (matrices[:, 7] != 0) | (matrices[:, 11] != 0) | (matrices[:, 15] != 1)


def affine_inverse_binds(source: GltfSource, skin_index: int, matrices: np.ndarray) -> tuple[np.ndarray, int]:
    """A skin's (B,16) column-major inverse bind matrices with every non-affine one recomputed as the
    inverse of its joint's rest world matrix; returns (matrices, how many were recomputed). Raises
    InputError when such a joint's rest transform cannot be inverted."""
    bad = _non_affine(matrices)
    if not bad.any():
        return matrices, 0
    joints = np.asarray(source.gltf["skins"][skin_index]["joints"], dtype=np.int64)[:len(matrices)]
    graph = NodeGraph.from_gltf(source)
    subset = graph.ancestors_closure(joints[bad])
    world = graph.global_matrices(graph.matrix[subset][None], subset)[0]
    position = {int(node): i for i, node in enumerate(subset)}
    out = matrices.copy()
    for slot in np.nonzero(bad)[0]:
        rest = world[position[int(joints[slot])]]
        if abs(np.linalg.det(rest[:3, :3])) < 1e-12 or not np.all(np.isfinite(rest)):
            raise InputError(f"{source.path.name}: skin {skin_index} joint {slot}: its inverse bind matrix is not "
                             "affine (ACCESSOR_INVALID_IBM) and its rest transform cannot be inverted to replace it")
        inverse = np.linalg.inv(rest)
        inverse[3] = [0.0, 0.0, 0.0, 1.0]
        out[slot] = inverse.T.reshape(16)
    return out, int(bad.sum())


def repair_inverse_binds(doc: dict, source: GltfSource, add_accessor: AddAccessor) -> list[str]:
    fixed, skins = 0, []
    original = len(source.gltf.get("accessors", []))
    for s, skin in enumerate(doc.get("skins", [])[:len(source.gltf.get("skins", []))]):
        index = skin.get("inverseBindMatrices")
        if not isinstance(index, int) or index >= original:
            continue
        raw = read_float(source, index, f"skin {s} inverseBindMatrices")[:len(skin["joints"])]
        if raw.shape[1] != 16:
            continue
        matrices, count = affine_inverse_binds(source, s, raw)
        if count:
            # Stored as float32 with the last row exact, so the validator's exact test holds.
            stored = matrices.astype(np.float32)
            stored[:, [3, 7, 11]], stored[:, 15] = 0.0, 1.0
            skin["inverseBindMatrices"] = add_accessor(stored, "MAT4", FLOAT)
            fixed += count
            skins.append(str(s))
    return [repair_line(f"{fixed} inverse bind matrices that were not affine (skin {', '.join(skins)})",
                        "recomputed from their joints' rest transforms")] if fixed else []


# ---------------------------------------------------------------------------------------------- layouts

def _accessor_uses(doc: dict):
    """(container, key, vertex data?) of the references to accessors in ``doc``."""
    for animation in doc.get("animations", []):
        for sampler in animation.get("samplers", []):
            for key in ("input", "output"):
                yield sampler, key, False
    for skin in doc.get("skins", []):
        if "inverseBindMatrices" in skin:
            yield skin, "inverseBindMatrices", False
    for mesh in doc.get("meshes", []):
        for prim in mesh.get("primitives", []):
            if "indices" in prim:
                yield prim, "indices", False
            for container in [prim.get("attributes") or {}, *(prim.get("targets") or [])]:
                for key in container:
                    yield container, key, True
    for node in doc.get("nodes", []):
        attributes = ((node.get("extensions") or {}).get("EXT_mesh_gpu_instancing") or {}).get("attributes") or {}
        for key in attributes:
            yield attributes, key, False


def _misplaced(accessor: dict, views: list, vertex: bool) -> bool:
    """A byteStride where only vertex data may have one, or an offset off the component's alignment (4 bytes
    for vertex data)."""
    if accessor.get("sparse"):
        return True  # written dense: sparse parts on other data's views, or unordered indices, are errors
    view = views[accessor["bufferView"]] if isinstance(accessor.get("bufferView"), int) else None
    if view is None:
        return False
    if view.get("byteStride") and not vertex:
        return True
    size = COMPONENT_DTYPES[accessor["componentType"]].itemsize
    offset = int(accessor.get("byteOffset", 0))
    return offset % size != 0 or (int(view.get("byteOffset", 0)) + offset) % (4 if vertex else size) != 0


def repair_layouts(doc: dict, source: GltfSource, add_accessor: AddAccessor) -> list[str]:
    """Input accessors the output still uses whose layout the spec forbids (a byteStride on animation,
    inverse-bind-matrix or index data; a misaligned offset): re-encoded tightly, each in a view of its own."""
    accessors, views = source.gltf.get("accessors", []), source.gltf.get("bufferViews", [])
    original = len(accessors)
    replaced: dict[int, int] = {}
    strided = misaligned = sparse = 0
    for container, key, vertex in list(_accessor_uses(doc)):
        index = container[key]
        if not isinstance(index, int) or index >= original:
            continue  # written by skinlod (a replaced mesh, a repaired sampler): already tight
        accessor = accessors[index]
        if index not in replaced:
            if not _misplaced(accessor, views, vertex):
                continue
            view = views[accessor["bufferView"]] if isinstance(accessor.get("bufferView"), int) else {}
            if accessor.get("sparse"):
                sparse += 1
            elif view.get("byteStride") and not vertex:
                strided += 1
            else:
                misaligned += 1
            values = read_accessor(source, index, f"accessor {index}")
            bounds = "min" in accessor or "max" in accessor or key in ("input", "POSITION")
            replaced[index] = add_accessor(values, accessor["type"], accessor["componentType"],
                                           normalized=bool(accessor.get("normalized")), bounds=bounds,
                                           target=ARRAY_BUFFER if vertex else None)
        container[key] = replaced[index]
    notes = []
    if strided:
        notes.append(repair_line(f"{strided} accessors of animation samplers, inverse bind matrices or indices on a "
                                 "bufferView with a byteStride (allowed for vertex data only)", "re-encoded tightly"))
    if misaligned:
        notes.append(repair_line(f"{misaligned} accessors at an offset not aligned to their components",
                                 "re-encoded aligned"))
    if sparse:
        notes.append(repair_line(f"{sparse} sparse accessors passed through", "written dense (the same values)"))
    return notes


def repair_normalized_floats(doc: dict) -> list[str]:
    """``normalized`` on float accessors (only 8- and 16-bit integers can be): dropped; a float reads the
    same either way (UNSIGNED_INT, where the flag would change the values, is refused instead)."""
    fixed = 0
    for accessor in doc.get("accessors", []):
        if accessor.get("normalized") and accessor.get("componentType") == FLOAT:
            del accessor["normalized"]
            fixed += 1
    return [repair_line(f"{fixed} float accessors marked normalized (only 8- and 16-bit integers can be)",
                        "the flag dropped (the values read the same)")] if fixed else []


# ---------------------------------------------------------------------------------------------- bounds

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
    return [repair_line(f"min/max of {fixed} accessors missing or not matching the data", "recomputed")] \
        if fixed else []


def _same(declared, actual: np.ndarray) -> bool:
    """Declared bounds equal to the data's, compared in the data's own type (as the validator does)."""
    if not isinstance(declared, list) or len(declared) != len(actual):
        return False
    try:
        return bool(np.array_equal(np.asarray(declared, dtype=np.float64).astype(actual.dtype), actual))
    except (TypeError, ValueError, OverflowError):
        return False


def _texcoord_problems(gltf: dict) -> list[str]:
    problems = []
    for m, mesh in enumerate(gltf.get("meshes", [])):
        for p, prim in enumerate(mesh.get("primitives", [])):
            material = prim.get("material")
            missing = sorted(texcoords_read(gltf, material) - set(prim.get("attributes") or {}))
            if missing:
                problems.append(f"mesh {m} primitive {p}: material {material} samples {', '.join(missing)}, which "
                                "the primitive lacks (MESH_PRIMITIVE_TOO_FEW_TEXCOORDS)")
    return problems


def data_refusals(source: GltfSource) -> list[str]:
    """Problems of the passed-through data that are refused, one line each."""
    problems = _sampler_problems(source) + _texcoord_problems(source.gltf)
    for index, file in sorted(source.image_files.items()):
        if not file.is_file() and "bufferView" not in source.gltf["images"][index]:  # else the data is kept
            uri = source.gltf["images"][index].get("uri", "")
            problems.append(f"image {index}: {uri[:80]!r} is not next to the input (the output would name a "
                            "missing file: IO_ERROR); put it there or embed it")
    for index, accessor in enumerate(source.gltf.get("accessors", [])):
        if accessor.get("normalized") and accessor.get("componentType") == UNSIGNED_INT:
            problems.append(f"accessor {index}: normalized UNSIGNED_INT is not allowed (ACCESSOR_NORMALIZED_INVALID)")
    for s, skin in enumerate(source.gltf.get("skins", [])):
        index = skin.get("inverseBindMatrices")
        if index is None:
            continue
        accessor = source.gltf["accessors"][index]
        if accessor.get("type") != "MAT4" or accessor.get("componentType") != FLOAT:
            problems.append(f"skin {s}: inverse bind matrices must be float MAT4 (SKIN_IBM_INVALID_FORMAT)")
        elif accessor.get("count", 0) < len(skin["joints"]):
            problems.append(f"skin {s}: {accessor.get('count')} inverse bind matrices for {len(skin['joints'])} "
                            "joints (INVALID_IBM_ACCESSOR_COUNT)")
        else:
            try:
                affine_inverse_binds(source, s, read_float(source, index, f"skin {s} inverseBindMatrices")
                                     [:len(skin["joints"])])
            except InputError as exc:
                problems.append(str(exc).split(": ", 1)[-1])
    return problems


__all__ = ["REPAIRED", "affine_inverse_binds", "data_refusals", "repair_animation_data", "repair_bounds",
           "repair_inverse_binds", "repair_layouts", "repair_line", "repair_normalized_floats"]

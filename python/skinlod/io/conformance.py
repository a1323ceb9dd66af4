"""Spec conformance of what skinlod writes: the input's spec errors are repaired in the output document
(each kind reported in one line, ``repaired <problem>: <what was done>``) or the input is refused with
one line naming the problem; ``strict`` refuses whatever would be repaired too (:func:`check_input`).

Repaired here (the JSON document; the binary data in :mod:`skinlod.io.conformance_data`):

* node rotations that are not unit quaternions (``ROTATION_NON_UNIT``): normalised;
* a joint listed twice in ``skin.joints`` (``DUPLICATE_ELEMENTS``): the repeat replaced by a new child node
  of the joint with no transform of its own (the same world matrix, so the skinning is unchanged);
* morph-weight animation channels of a node without morph targets
  (``ANIMATION_CHANNEL_TARGET_NODE_WEIGHTS_NO_MORPHS``): dropped (they move nothing);
* a second channel for the same node and path (``ANIMATION_DUPLICATE_TARGETS``): dropped, the first kept;
* mesh or node default morph ``weights`` of the wrong length (``MESH_INVALID_WEIGHTS_COUNT``,
  ``NODE_WEIGHTS_INVALID``): padded with zeros or cut to the number of targets;
* a ``skin.skeleton`` that is not a common root of the skin's joints (``SKIN_SKELETON_INVALID``): dropped
  (the property is optional and only a hint);
* an extension used but not in ``extensionsUsed`` (``UNDECLARED_EXTENSION``): added to the list; a name
  listed twice there (``DUPLICATE_ELEMENTS``): listed once;
* an image with both ``uri`` and ``bufferView`` (``ONE_OF_MISMATCH``): the embedded data kept, the URI
  dropped; an embedded image without ``mimeType``: the type read from its first bytes.

* morph-target attributes the primitive lacks (``MESH_PRIMITIVE_MORPH_TARGET_NO_BASE_ACCESSOR``): dropped
  (the writer drops them from the rebuilt primitives too).
"""
from __future__ import annotations

import copy

import numpy as np

from skinlod.errors import InputError

from ._container import GltfSource
from .buffers import BufferBuilder
from .conformance_data import (REPAIRED, data_refusals, repair_animation_data, repair_bounds, repair_inverse_binds,
                               repair_layouts, repair_line, repair_normalized_floats)

__all__ = ["REPAIRED", "check_input", "input_repairs", "refusals", "repair_bounds", "repair_document"]
UNIT_TOLERANCE = 1e-5
_IMAGE_MAGIC = ((b"\x89PNG\r\n\x1a\n", "image/png"), (b"\xff\xd8\xff", "image/jpeg"))


def repair_document(doc: dict, source: GltfSource, add_accessor) -> list[str]:
    """Repair ``doc`` (a copy of ``source.gltf`` about to be written) in place; returns the report lines.
    ``add_accessor(values, type, component_type, bounds=...)`` appends an accessor to the output
    (the writer's buffer builder) and returns its index."""
    return [*_empty_lists(doc), *_node_rotations(doc), *_duplicate_joints(doc), *_weight_channels_without_targets(doc),
            *_duplicate_targets(doc), *_morph_weight_counts(doc), *_morph_targets_without_base(doc), *_skeletons(doc),
            *_image_sources(doc, source), *repair_normalized_floats(doc), *_declared_extensions(doc),
            *repair_animation_data(doc, source, add_accessor), *repair_inverse_binds(doc, source, add_accessor),
            *repair_layouts(doc, source, add_accessor)]


def input_repairs(source: GltfSource) -> list[str]:
    """The repair lines writing ``source`` would give (on a copy of its document; nothing is written)."""
    doc = copy.deepcopy(source.gltf)
    builder = BufferBuilder(doc, buffer_index=len(source.buffers))
    return [*repair_document(doc, source, builder.add), *repair_bounds(doc, source)]


def refusals(source: GltfSource) -> list[str]:
    """The input's spec errors that skinlod does not repair: one line each, naming where."""
    return _skins_without_common_root(source.gltf) + data_refusals(source)


def _skins_without_common_root(gltf: dict) -> list[str]:
    parents = _parents(gltf)
    problems = []
    for s, skin in enumerate(gltf.get("skins", [])):
        roots = set()
        for joint in skin.get("joints", []):
            seen = set()
            while joint in parents and joint not in seen:
                seen.add(joint)
                joint = parents[joint]
            roots.add(joint)
        if len(roots) > 1:
            problems.append(f"skin {s}: its joints have no common root (SKIN_NO_COMMON_ROOT: they hang from nodes "
                            f"{', '.join(map(str, sorted(roots)[:4]))})")
    return problems


def check_input(source: GltfSource, strict: bool = False) -> None:
    """Refuse (InputError, one line) an input with a spec error skinlod does not repair, or with ``strict``
    one it would repair (before any work: the writer would repair it, or refuse the same)."""
    name = source.path.name
    refused = refusals(source)
    if refused:
        more = f" (and {len(refused) - 1} more)" if len(refused) > 1 else ""
        raise InputError(f"{name}: {refused[0]}{more}; refused (the output would not be valid glTF)")
    repairs = input_repairs(source) if strict else []
    if repairs:
        problem = repairs[0][len(REPAIRED) + 1:].split(": ", 1)[0]
        more = f" (and {len(repairs) - 1} more kinds)" if len(repairs) > 1 else ""
        raise InputError(f"{name}: breaks the glTF spec: {problem}{more}; refused (--strict; without it skinlod "
                         "repairs this in the output and says so)")


# ---------------------------------------------------------------------------------------------- nodes and skins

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
    return [repair_line(f"{fixed} node rotations that were not unit quaternions", "normalised")] if fixed else []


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
    return [repair_line(f"{added} repeated skin joints", "each now a child node of its joint with no transform "
                        "(same skinning)")] if added else []


def _empty_lists(doc: dict) -> list[str]:
    """Lists the schema wants non-empty (EMPTY_ENTITY): an empty one dropped where it is optional, an
    animation without channels or samplers dropped whole (it moves nothing)."""
    fixed = 0
    for key in [k for k, v in doc.items() if isinstance(v, list) and not v]:  # top-level arrays
        del doc[key]
        fixed += 1
    optional = {"nodes": ("children", "weights"), "scenes": ("nodes",), "meshes": ("weights",)}
    for collection, keys in optional.items():
        for item in doc.get(collection, []):
            for key in keys:
                if item.get(key) == []:
                    del item[key]
                    fixed += 1
    for mesh in doc.get("meshes", []):
        for prim in mesh.get("primitives", []):
            if prim.get("targets") == []:
                del prim["targets"]
                fixed += 1
    if "animations" in doc:
        kept = [a for a in doc["animations"] if a.get("channels") and a.get("samplers")]
        fixed += len(doc["animations"]) - len(kept)
        doc["animations"] = kept
        if not kept:
            del doc["animations"]
    return [repair_line(f"{fixed} empty lists (or animations without channels)", "dropped")] if fixed else []


def _parents(doc: dict) -> dict[int, int]:
    return {child: parent for parent, node in enumerate(doc.get("nodes", [])) for child in node.get("children", [])}


def _skeletons(doc: dict) -> list[str]:
    parents = _parents(doc)
    dropped = []
    for s, skin in enumerate(doc.get("skins", [])):
        root = skin.get("skeleton")
        if root is None:
            continue
        for joint in skin.get("joints", []):
            seen = set()
            while joint != root and joint in parents and joint not in seen:
                seen.add(joint)
                joint = parents[joint]
            if joint != root:
                del skin["skeleton"]
                dropped.append(f"{s} (node {root})")
                break
    return [repair_line(f"the skeleton of skin {', '.join(dropped)} not a common root of its joints",
                        "dropped (an optional hint; the joints define the skeleton)")] if dropped else []


# ---------------------------------------------------------------------------------------------- animations and morphs

def _targets_of(doc: dict, mesh_index) -> int | None:
    meshes = doc.get("meshes", [])
    if not isinstance(mesh_index, int) or not 0 <= mesh_index < len(meshes):
        return None
    return max((len(p.get("targets") or []) for p in meshes[mesh_index].get("primitives", [])), default=0)


def _weight_channels_without_targets(doc: dict) -> list[str]:
    nodes = doc.get("nodes", [])

    def has_targets(node_index) -> bool:
        return isinstance(node_index, int) and bool(_targets_of(doc, nodes[node_index].get("mesh")))

    dropped = 0
    for animation in doc.get("animations", []):
        kept = [c for c in animation.get("channels", [])
                if (c.get("target") or {}).get("path") != "weights" or has_targets(c["target"].get("node"))]
        dropped += len(animation.get("channels", [])) - len(kept)
        animation["channels"] = kept
    return [repair_line(f"{dropped} morph-weight animation channels whose node has no morph targets",
                        "dropped")] if dropped else []


def _duplicate_targets(doc: dict) -> list[str]:
    dropped = 0
    for animation in doc.get("animations", []):
        seen, kept = set(), []
        for channel in animation.get("channels", []):
            target = channel.get("target") or {}
            key = (target.get("node"), target.get("path"))
            if key[0] is not None and key in seen:
                dropped += 1
                continue
            seen.add(key)
            kept.append(channel)
        animation["channels"] = kept
    return [repair_line(f"{dropped} animation channels with the same target as an earlier channel",
                        "dropped, the first one kept")] if dropped else []


def _fit(weights: list, count: int) -> list:
    return [*weights[:count], *[0.0] * (count - len(weights))]


def _morph_weight_counts(doc: dict) -> list[str]:
    fixed = 0
    for m, mesh in enumerate(doc.get("meshes", [])):
        count = _targets_of(doc, m)
        if "weights" in mesh and len(mesh["weights"]) != count:
            mesh["weights"] = _fit(mesh["weights"], count)
            fixed += 1
            if not count:
                del mesh["weights"]
    for node in doc.get("nodes", []):
        count = _targets_of(doc, node.get("mesh"))
        if "weights" in node and len(node["weights"]) != (count or 0):
            node["weights"] = _fit(node["weights"], count or 0)
            fixed += 1
            if not count:
                del node["weights"]
    return [repair_line(f"{fixed} default morph weights lists not one per morph target",
                        "padded with zeros or cut")] if fixed else []


def _morph_targets_without_base(doc: dict) -> list[str]:
    dropped = set()
    for mesh in doc.get("meshes", []):
        for prim in mesh.get("primitives", []):
            attributes = prim.get("attributes") or {}
            for target in prim.get("targets") or []:
                for name in [n for n in target if n not in attributes]:
                    del target[name]
                    dropped.add(name)
    return [repair_line(f"morph target deltas of {', '.join(sorted(dropped))} on primitives without that attribute",
                        "dropped")] if dropped else []


def _extension_names(value, found: set) -> None:
    stack = [value]
    while stack:  # iterative: the reader bounds the depth, but no recursion is needed
        item = stack.pop()
        if isinstance(item, dict):
            if isinstance(item.get("extensions"), dict):
                found.update(item["extensions"])
            stack.extend(v for k, v in item.items() if k != "extras")
        elif isinstance(item, list):
            stack.extend(item)


def _declared_extensions(doc: dict) -> list[str]:
    used: set = set()
    _extension_names({k: v for k, v in doc.items() if k not in ("extensionsUsed", "extensionsRequired")}, used)
    notes = []
    for key in ("extensionsUsed", "extensionsRequired"):
        if key in doc and len(set(doc[key])) != len(doc[key]):
            doc[key] = list(dict.fromkeys(doc[key]))
            notes.append(repair_line(f"names listed twice in {key}", "listed once"))
    listed = doc.get("extensionsUsed", [])
    missing = sorted((used | set(doc.get("extensionsRequired", []))) - set(listed))  # required ones are used too
    if missing:
        doc["extensionsUsed"] = [*listed, *missing]
        notes.append(repair_line(f"extensions used but not declared ({', '.join(m[:40] for m in missing[:5])})",
                                 "added to extensionsUsed"))
    return notes


# ---------------------------------------------------------------------------------------------- images

def _image_sources(doc: dict, source: GltfSource) -> list[str]:
    both, typed = [], 0
    for index, image in enumerate(doc.get("images", [])):
        if "bufferView" not in image:
            continue
        if "uri" in image:
            del image["uri"]
            both.append(str(index))
        if "mimeType" not in image:
            head = bytes(source.buffer_view_bytes(image["bufferView"], f"image {index}")[:8])
            mime = next((m for magic, m in _IMAGE_MAGIC if head.startswith(magic)), None)
            if mime is None:
                raise InputError(f"{source.path.name}: image {index} is embedded without a mimeType and is neither "
                                 "PNG nor JPEG")
            image["mimeType"] = mime
            typed += 1
    notes = [repair_line(f"image {', '.join(both)} had both a uri and a bufferView (exactly one is allowed)",
                         "kept the embedded data")] if both else []
    if typed:
        notes.append(repair_line(f"{typed} embedded images without a mimeType", "typed from their first bytes"))
    return notes

"""Structural check of a glTF JSON document: the types, required properties and index ranges of
everything skinlod reads or rewrites, so later code can trust the shapes (errors name a JSON pointer)."""
from __future__ import annotations

from typing import Any, Callable

from skinlod.errors import InputError

Check = Callable[[Any, str, dict], None]


class _Bad(Exception):
    def __init__(self, pointer: str, expected: str, value: Any):
        shown = repr(value)
        super().__init__(f"{pointer} must be {expected}, got {shown[:60]}")


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def uint(value, pointer, doc):
    if not _int(value) or value < 0:
        raise _Bad(pointer, "a non-negative integer", value)


def positive_int(value, pointer, doc):
    if not _int(value) or value < 1:
        raise _Bad(pointer, "a positive integer", value)


def number(value, pointer, doc):
    if not _number(value):
        raise _Bad(pointer, "a number", value)


def string(value, pointer, doc):
    if not isinstance(value, str):
        raise _Bad(pointer, "a string", value)


def boolean(value, pointer, doc):
    if not isinstance(value, bool):
        raise _Bad(pointer, "true or false", value)


def anything(value, pointer, doc):
    pass


def one_of(*options) -> Check:
    def check(value, pointer, doc):
        if value not in options or isinstance(value, bool):
            raise _Bad(pointer, "one of " + ", ".join(map(str, options)), value)
    return check


def index(collection: str) -> Check:
    """An index into the top-level array ``collection``."""
    def check(value, pointer, doc):
        items = doc.get(collection)
        size = len(items) if isinstance(items, list) else 0
        if not _int(value) or not 0 <= value < size:
            raise _Bad(pointer, f"an index into {collection} (0..{size - 1})", value)
    return check


def numbers(length: int | None = None) -> Check:
    def check(value, pointer, doc):
        if not isinstance(value, list) or (length is not None and len(value) != length) \
                or not all(_number(x) for x in value):
            raise _Bad(pointer, f"a list of {length or 'some'} numbers", value)
    return check


def list_of(item: Check, non_empty: bool = False) -> Check:
    def check(value, pointer, doc):
        if not isinstance(value, list) or (non_empty and not value):
            raise _Bad(pointer, "a non-empty list" if non_empty else "a list", value)
        for i, x in enumerate(value):
            item(x, f"{pointer}/{i}", doc)
    return check


def map_of(item: Check) -> Check:
    def check(value, pointer, doc):
        if not isinstance(value, dict):
            raise _Bad(pointer, "an object", value)
        for k, x in value.items():
            item(x, f"{pointer}/{k}", doc)
    return check


def obj(required: dict[str, Check] | None = None, optional: dict[str, Check] | None = None) -> Check:
    required, optional = required or {}, optional or {}

    def check(value, pointer, doc):
        if not isinstance(value, dict):
            raise _Bad(pointer, "an object", value)
        for key, item in required.items():
            if key not in value:
                raise _Bad(f"{pointer}/{key}", "present (required)", None)
            item(value[key], f"{pointer}/{key}", doc)
        for key, item in optional.items():
            if key in value:
                item(value[key], f"{pointer}/{key}", doc)
        for key in ("extensions", "extras"):
            if key == "extensions" and key in value and not isinstance(value[key], dict):
                raise _Bad(f"{pointer}/{key}", "an object", value[key])
    return check


def number_in(low: float | None = None, high: float | None = None, above: float | None = None) -> Check:
    """A number in [low, high] (either bound optional), or strictly above ``above``."""
    def check(value, pointer, doc):
        if not _number(value) or (low is not None and value < low) or (high is not None and value > high) \
                or (above is not None and value <= above):
            bounds = f"above {above:g}" if above is not None else \
                f"in [{low if low is not None else '-inf'}, {high if high is not None else 'inf'}]"
            raise _Bad(pointer, f"a number {bounds}", value)
    return check


def numbers_in(length: int, low: float, high: float) -> Check:
    def check(value, pointer, doc):
        if not isinstance(value, list) or len(value) != length or not all(_number(x) and low <= x <= high
                                                                          for x in value):
            raise _Bad(pointer, f"a list of {length} numbers in [{low:g}, {high:g}]", value)
    return check


COMPONENT_TYPES = one_of(5120, 5121, 5122, 5123, 5125, 5126)
# The parts of the core schema skinlod copies without reading them (materials, textures, samplers,
# cameras, the asset record): checked too, so that a file is refused in one line rather than written
# with the same error.
_TEXTURE_INFO = obj({"index": index("textures")}, {"texCoord": uint, "scale": number,
                                                   "strength": number_in(0.0, 1.0)})
_MATERIAL = obj({}, {
    "name": string, "normalTexture": _TEXTURE_INFO, "occlusionTexture": _TEXTURE_INFO,
    "emissiveTexture": _TEXTURE_INFO, "emissiveFactor": numbers_in(3, 0.0, 1.0),
    "alphaMode": one_of("OPAQUE", "MASK", "BLEND"), "alphaCutoff": number_in(0.0), "doubleSided": boolean,
    "pbrMetallicRoughness": obj({}, {"baseColorFactor": numbers_in(4, 0.0, 1.0), "baseColorTexture": _TEXTURE_INFO,
                                     "metallicFactor": number_in(0.0, 1.0), "roughnessFactor": number_in(0.0, 1.0),
                                     "metallicRoughnessTexture": _TEXTURE_INFO})})
_WRAP = one_of(33071, 33648, 10497)
_SAMPLER_OBJECT = obj({}, {"magFilter": one_of(9728, 9729), "minFilter": one_of(9728, 9729, 9984, 9985, 9986, 9987),
                           "wrapS": _WRAP, "wrapT": _WRAP, "name": string})
_CAMERA = obj({"type": one_of("perspective", "orthographic")}, {
    "name": string,
    "perspective": obj({"yfov": number_in(above=0.0), "znear": number_in(above=0.0)},
                       {"aspectRatio": number_in(above=0.0), "zfar": number_in(above=0.0)}),
    "orthographic": obj({"xmag": number, "ymag": number, "zfar": number_in(above=0.0), "znear": number_in(0.0)})})
_ASSET = obj({"version": string}, {"minVersion": string, "generator": string, "copyright": string})
_SPARSE = obj({"count": uint,
               "indices": obj({"bufferView": index("bufferViews"), "componentType": one_of(5121, 5123, 5125)},
                              {"byteOffset": uint}),
               "values": obj({"bufferView": index("bufferViews")}, {"byteOffset": uint})})
_PRIMITIVE = obj({"attributes": map_of(index("accessors"))},
                 {"indices": index("accessors"), "mode": one_of(0, 1, 2, 3, 4, 5, 6), "material": index("materials"),
                  "targets": list_of(map_of(index("accessors")))})
TOP_LEVEL: dict[str, Check] = {
    "accessors": list_of(obj({"componentType": COMPONENT_TYPES, "count": uint,
                              "type": one_of("SCALAR", "VEC2", "VEC3", "VEC4", "MAT2", "MAT3", "MAT4")},
                             {"bufferView": index("bufferViews"), "byteOffset": uint, "normalized": boolean,
                              "max": numbers(), "min": numbers(), "sparse": _SPARSE, "name": string})),
    "bufferViews": list_of(obj({"buffer": index("buffers"), "byteLength": positive_int},
                               {"byteOffset": uint, "byteStride": one_of(*range(4, 253, 4)),
                                "target": one_of(34962, 34963), "name": string})),
    "buffers": list_of(obj({"byteLength": uint}, {"uri": string, "name": string})),
    "meshes": list_of(obj({"primitives": list_of(_PRIMITIVE, non_empty=True)},
                          {"weights": numbers(), "name": string})),
    "nodes": list_of(obj({}, {"children": list_of(index("nodes")), "mesh": index("meshes"), "skin": index("skins"),
                              "camera": index("cameras"), "matrix": numbers(16), "translation": numbers(3),
                              "rotation": numbers(4), "scale": numbers(3), "weights": numbers(), "name": string})),
    "skins": list_of(obj({"joints": list_of(index("nodes"), non_empty=True)},
                         {"inverseBindMatrices": index("accessors"), "skeleton": index("nodes"), "name": string})),
    "animations": list_of(obj(
        {"channels": list_of(obj({"sampler": uint, "target": obj({"path": string}, {"node": index("nodes")})})),
         "samplers": list_of(obj({"input": index("accessors"), "output": index("accessors")},
                                 {"interpolation": string}))},
        {"name": string})),
    "scenes": list_of(obj({}, {"nodes": list_of(index("nodes")), "name": string})),
    "scene": index("scenes"),
    "images": list_of(obj({}, {"uri": string, "bufferView": index("bufferViews"), "mimeType": string,
                               "name": string})),
    "textures": list_of(obj({}, {"source": index("images"), "sampler": index("samplers"), "name": string})),
    "materials": list_of(_MATERIAL),
    "samplers": list_of(_SAMPLER_OBJECT),
    "cameras": list_of(_CAMERA),
    "asset": _ASSET,
    "extensionsUsed": list_of(string),
    "extensionsRequired": list_of(string),
    "extensions": map_of(anything),
}


def check_structure(gltf: dict, file_name: str) -> None:
    """Raise InputError naming the JSON pointer of the first malformed property."""
    try:
        for key, check in TOP_LEVEL.items():
            if key in gltf:
                check(gltf[key], f"/{key}", gltf)
        for a, animation in enumerate(gltf.get("animations", [])):
            for c, channel in enumerate(animation["channels"]):
                if not channel["sampler"] < len(animation["samplers"]):
                    raise _Bad(f"/animations/{a}/channels/{c}/sampler", "an index into the animation's samplers",
                               channel["sampler"])
    except _Bad as exc:
        raise InputError(f"{file_name}: malformed glTF: {exc}") from None

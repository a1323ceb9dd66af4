"""Which vertex attribute sets a file's materials read: the TEXCOORD_n of every texture they sample.

    from skinlod.io.materials import texcoords_read
    texcoords_read(asset.gltf, material_index)      # {"TEXCOORD_0"}; set() for an untextured material

A texture reference (``textureInfo``: any ``...Texture`` object with an ``index``, in the core material
and in extensions such as KHR_materials_clearcoat) reads ``TEXCOORD_<texCoord>`` (default 0), or the
``texCoord`` of its KHR_texture_transform where that sets one. Nothing else in glTF 2.0 reads a UV set,
so a TEXCOORD_n no material of a primitive reads only carries data the renderer ignores (gltfpack drops
such sets). A primitive without a material uses the default material, which has no texture.
"""
from __future__ import annotations

from typing import Any

__all__ = ["texcoords_read", "primitive_texcoords_read"]


def _texture_infos(node: Any):
    """Every textureInfo object below ``node`` (a dict with an integer ``index`` under a "...Texture" key)."""
    if isinstance(node, dict):
        for key, value in node.items():
            if key.endswith("Texture") and isinstance(value, dict) and isinstance(value.get("index"), int):
                yield value
            elif isinstance(value, (dict, list)):
                yield from _texture_infos(value)
    elif isinstance(node, list):
        for item in node:
            yield from _texture_infos(item)


def texcoords_read(gltf: dict, material: int | None) -> set[str]:
    """The TEXCOORD_n names the textures of material ``material`` (an index into ``gltf["materials"]``,
    or None for the default material) sample."""
    materials = gltf.get("materials") or []
    if not isinstance(material, int) or not 0 <= material < len(materials):
        return set()
    out = set()
    for info in _texture_infos(materials[material]):
        coord = info.get("texCoord", 0)
        transform = (info.get("extensions") or {}).get("KHR_texture_transform") or {}
        coord = transform.get("texCoord", coord)
        if isinstance(coord, int) and coord >= 0:
            out.add(f"TEXCOORD_{coord}")
    return out


def primitive_texcoords_read(gltf: dict, mesh_index: int) -> dict[int, set[str]]:
    """Primitive index -> the TEXCOORD_n names its material reads, for glTF mesh ``mesh_index``."""
    primitives = gltf["meshes"][mesh_index].get("primitives") or []
    return {p: texcoords_read(gltf, prim.get("material")) for p, prim in enumerate(primitives)}

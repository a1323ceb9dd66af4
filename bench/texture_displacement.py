"""How far a level's texture lands from where the original had it, in texels.

    python bench/texture_displacement.py ORIGINAL.glb LEVEL.glb [LEVEL2.glb ...]

Sample the original's textured surface (area-uniform, seeded), map every sample to the closest point of
the level's surface, both in the rest pose (skinned meshes deformed by their own skins into the file's
rest pose, so files that store the mesh in another space, as gltfpack does, compare alike), and measure
the distance between the UV the original has at the sample and the UV the level has at that closest
point, in texels of the texture the original face's material reads (baseColorTexture, else any texture
of the material; 1024 x 1024 when it has none). Reported: the share of the surface displaced by more
than 4 texels, the median, the mean and the 95th percentile. Only TEXCOORD_0 and skinned meshes are measured (the
files of the texture benchmark are skinned characters); faces without UVs are left out.

:func:`texture_displacement` is what bench/defaults.py calls.
"""
from __future__ import annotations

import json
import struct
import sys
from pathlib import Path

import numpy as np

DEFAULT_TEXTURE_SIZE = 1024
THRESHOLD_TEXELS = 4.0
SAMPLES = 100_000


def image_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) of a PNG or JPEG image from its header, or None."""
    if data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) >= 24:
        return struct.unpack(">II", data[16:24])
    if data[:2] == b"\xff\xd8":
        i = 2
        while i + 9 < len(data):
            if data[i] != 0xFF:
                i += 1
                continue
            marker = data[i + 1]
            if marker in (0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF):
                height, width = struct.unpack(">HH", data[i + 5:i + 9])
                return width, height
            if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:
                i += 2
                continue
            i += 2 + struct.unpack(">H", data[i + 2:i + 4])[0]
    return None


def _image_bytes(asset, image: dict) -> bytes | None:
    from skinlod.io._container import decode_data_uri

    if "bufferView" in image:
        return bytes(asset.source.buffer_view_bytes(image["bufferView"], "image"))
    uri = image.get("uri")
    if uri and uri.startswith("data:"):
        return decode_data_uri(uri, "image")[0]
    if uri:
        path = asset.path.parent / uri
        return path.read_bytes() if path.exists() else None
    return None


def material_texture_sizes(asset) -> dict[int, tuple[int, int]]:
    """material index -> (width, height) of the texture it reads (base colour first)."""
    doc = asset.gltf
    sizes = {}
    for k, material in enumerate(doc.get("materials") or []):
        refs = [(material.get("pbrMetallicRoughness") or {}).get("baseColorTexture"),
                material.get("emissiveTexture"), material.get("normalTexture")]
        for ref in refs:
            if not ref:
                continue
            texture = (doc.get("textures") or [])[ref["index"]]
            source = texture.get("source")
            if source is None:
                continue
            data = _image_bytes(asset, doc["images"][source])
            size = image_size(data) if data else None
            if size:
                sizes[k] = size
                break
    return sizes


def textured_surface(asset):
    """Rest-pose triangles of every skinned mesh with TEXCOORD_0: (corners (m, 3, 3), uvs (m, 3, 2),
    texture size per face (m, 2))."""
    from skinlod.evaluate import skin
    from skinlod.io import posing

    sizes = material_texture_sizes(asset)
    doc = asset.gltf
    corners, uvs, texels = [], [], []
    for mesh in asset.meshes:
        uv = mesh.wedge_attributes.get("TEXCOORD_0")
        if uv is None:
            continue
        posed = skin(mesh.vertices, mesh.joints, mesh.weights, posing.bone_matrices(asset, mesh.skin_index)[None])[0]
        face_uv = uv[mesh.face_wedges][:, :, :2]
        ok = np.isfinite(face_uv).all(axis=(1, 2))
        prims = doc["meshes"][mesh.mesh_index]["primitives"]
        size = np.array([sizes.get(prims[p].get("material"), (DEFAULT_TEXTURE_SIZE,) * 2)
                         for p in range(len(prims))], dtype=np.float64)
        corners.append(posed[mesh.faces][ok])
        uvs.append(face_uv[ok])
        texels.append(size[mesh.face_primitive[ok]])
    if not corners:
        raise SystemExit(f"{asset.path.name}: no skinned mesh with TEXCOORD_0")
    return np.concatenate(corners), np.concatenate(uvs), np.concatenate(texels)


def texture_displacement(original_path: Path, level_path: Path, samples: int = SAMPLES, seed: int = 0) -> dict:
    """Share of the original surface whose texture lands more than 4 texels away on the level, and the
    median / 95th percentile of that displacement (texels)."""
    from skinlod import _core
    from skinlod.io import read_gltf

    tri, uv, texel = textured_surface(read_gltf(original_path))
    level_tri, level_uv, _ = textured_surface(read_gltf(level_path))
    rng = np.random.default_rng(seed)
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    face = rng.choice(len(tri), size=samples, p=area / area.sum())
    r1, r2 = np.sqrt(rng.random(samples)), rng.random(samples)
    bary = np.stack([1 - r1, r1 * (1 - r2), r1 * r2], axis=1)
    points = np.einsum("sk,skd->sd", bary, tri[face])
    reference = np.einsum("sk,skd->sd", bary, uv[face])
    soup = level_tri.reshape(-1, 3)
    _, hit, hit_bary = _core.closest_points(soup, np.arange(len(soup), dtype=np.int64).reshape(-1, 3), points)
    landed = np.einsum("sk,skd->sd", hit_bary, level_uv[hit])
    texels = np.linalg.norm((landed - reference) * texel[face], axis=1)
    return {"share_above_4": float(np.mean(texels > THRESHOLD_TEXELS)), "median": float(np.median(texels)),
            "mean": float(np.mean(texels)),
            "p95": float(np.percentile(texels, 95)), "texture": [int(x) for x in texel[face[0]]],
            "level_triangles": int(len(level_tri))}


def main() -> int:
    if len(sys.argv) < 3:
        print(__doc__)
        return 2
    original = Path(sys.argv[1])
    for level in sys.argv[2:]:
        print(level, json.dumps(texture_displacement(original, Path(level))))
    return 0


if __name__ == "__main__":
    sys.exit(main())

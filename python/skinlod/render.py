"""A small numpy rasteriser for checks: a posed, textured mesh of a glTF asset to an image.

    from skinlod.render import fit_camera, render_mesh, compare_renders
    camera = fit_camera(points, size=256)              # orthographic, looking at the points' bounding box
    frame = render_mesh(asset, mesh, posing.bone_matrices(asset, mesh.skin_index, 0, 0.5), camera)
    frame.image, frame.mask                             # (H, W, 3) floats in [0, 1], (H, W) covered pixels
    compare_renders(frame, other_frame)                 # mean |difference| in 8-bit levels, silhouette IoU

Unlit: each pixel is the base colour of the nearest surface (z-buffer), i.e. the material's
``baseColorFactor`` times its ``baseColorTexture`` sampled bilinearly at the barycentric
interpolation of the triangle's corner UVs (``texCoord`` set and sampler wrap modes honoured;
texture transforms are not). So two renders differ where the geometry or the texture mapping differs,
not because of normals or lighting. Images are decoded with matplotlib (PNG and JPEG; matplotlib is
an optional dependency, ``pip install skinlod[plot]``), or, for PNG without it, by the zlib decoder
here. Not a renderer for looks: no lighting, no alpha, no mipmaps.
"""
from __future__ import annotations

import base64
import io
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skinlod.errors import InputError
from skinlod.evaluate import skin
from skinlod.io import Asset, MeshGeometry, SkinnedMesh, posing
from skinlod.io.resources import read_regular_file

__all__ = ["Camera", "Frame", "Material", "fit_camera", "rasterize", "render_mesh", "materials_of",
           "compare_renders", "decode_image", "write_png"]

REPEAT, CLAMP_TO_EDGE, MIRRORED_REPEAT = 10497, 33071, 33648


@dataclass
class Camera:
    """Orthographic: screen x = (p - centre) . right * scale + width / 2, y likewise along -up."""

    centre: np.ndarray   # (3,)
    right: np.ndarray    # (3,) unit
    up: np.ndarray       # (3,) unit
    forward: np.ndarray  # (3,) unit, away from the viewer (larger depth is farther)
    scale: float         # pixels per unit
    width: int
    height: int


@dataclass
class Material:
    factor: np.ndarray             # (4,) RGBA base colour factor
    texture: np.ndarray | None     # (H, W, 4) floats in [0, 1]
    texcoord: int = 0              # TEXCOORD_n set of the base colour texture
    wrap: tuple[int, int] = (REPEAT, REPEAT)


@dataclass
class Frame:
    image: np.ndarray   # (H, W, 3) float in [0, 1]; background 0
    mask: np.ndarray    # (H, W) bool: a triangle covers the pixel
    depth: np.ndarray   # (H, W) float, inf where not covered


def fit_camera(points: np.ndarray, size: int = 256, view: str | np.ndarray = "auto", margin: float = 0.05) -> Camera:
    """An orthographic camera framing ``points`` (n, 3), image ``size`` pixels on its longer side.

    ``view``: "auto" looks along the horizontal axis (x or z, glTF is Y-up) in which the points are
    thinnest (a standing character from the front, a quadruped from the side), with +Y up; or a
    direction vector (looking along it).
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre = 0.5 * (lo + hi)
    if isinstance(view, str):
        if view != "auto":
            raise InputError(f"view must be 'auto' or a direction vector, not {view!r}")
        extent = hi - lo
        axis = 0 if extent[0] <= extent[2] else 2
        forward = np.zeros(3)
        forward[axis] = -1.0
    else:
        forward = np.asarray(view, dtype=np.float64)
        forward = forward / np.linalg.norm(forward)
    up = np.array([0.0, 1.0, 0.0])
    if abs(forward @ up) > 0.99:
        up = np.array([0.0, 0.0, -1.0])
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    span_x = float(np.ptp((points - centre) @ right))
    span_y = float(np.ptp((points - centre) @ up))
    longest = max(span_x, span_y, 1e-12)
    scale = (1.0 - 2 * margin) * size / longest
    width = max(8, int(round(span_x * scale + 2 * margin * size)))
    height = max(8, int(round(span_y * scale + 2 * margin * size)))
    return Camera(centre=centre, right=right, up=up, forward=forward, scale=scale, width=width, height=height)


# ------------------------------------------------------------------------------------------- images

def decode_image(data: bytes, mime: str | None = None) -> np.ndarray:
    """(H, W, 4) float RGBA in [0, 1] from PNG or JPEG bytes."""
    data = bytes(data)
    is_png = data[:8] == b"\x89PNG\r\n\x1a\n"
    try:
        import matplotlib.image as mpimg

        image = np.asarray(mpimg.imread(io.BytesIO(data), format="png" if is_png else "jpg"))
    except ImportError:
        if not is_png:
            raise InputError("decoding a JPEG texture needs matplotlib (pip install skinlod[plot])") from None
        image = _decode_png(data)
    image = image.astype(np.float64)
    if image.max() > 1.0:
        image /= 255.0
    if image.ndim == 2:
        image = image[:, :, None]
    if image.shape[2] == 1:
        image = np.repeat(image, 3, axis=2)
    if image.shape[2] == 2:  # grey + alpha
        image = np.concatenate([np.repeat(image[:, :, :1], 3, axis=2), image[:, :, 1:]], axis=2)
    if image.shape[2] == 3:
        image = np.concatenate([image, np.ones(image.shape[:2] + (1,))], axis=2)
    return image


def _decode_png(data: bytes) -> np.ndarray:
    """Non-interlaced 8-bit PNG (grey, RGB, palette, grey+alpha, RGBA) -> (H, W, C) uint8."""
    pos, idat, palette = 8, [], None
    width = height = depth = colour = interlace = None
    while pos < len(data):
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + length]
        pos += 12 + length
        if kind == b"IHDR":
            width, height, depth, colour, _, _, interlace = struct.unpack(">IIBBBBB", body)
        elif kind == b"PLTE":
            palette = np.frombuffer(body, dtype=np.uint8).reshape(-1, 3)
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
    if depth != 8 or interlace:
        raise InputError("the built-in PNG decoder reads 8-bit non-interlaced images only; install matplotlib")
    channels = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}[colour]
    stride = width * channels
    raw = np.frombuffer(zlib.decompress(b"".join(idat)), dtype=np.uint8).reshape(height, stride + 1)
    out = np.zeros((height, stride), dtype=np.int32)
    previous = np.zeros(stride, dtype=np.int32)
    for r in range(height):
        kind, line = raw[r, 0], raw[r, 1:].astype(np.int32)
        if kind == 0:
            row = line
        elif kind == 2:
            row = (line + previous) & 255
        else:
            row = np.zeros(stride, dtype=np.int32)
            for i in range(stride):
                left = row[i - channels] if i >= channels else 0
                upper_left = previous[i - channels] if i >= channels else 0
                if kind == 1:
                    predictor = left
                elif kind == 3:
                    predictor = (left + previous[i]) >> 1
                else:  # Paeth
                    p = left + previous[i] - upper_left
                    pa, pb, pc = abs(p - left), abs(p - previous[i]), abs(p - upper_left)
                    predictor = left if pa <= pb and pa <= pc else (previous[i] if pb <= pc else upper_left)
                row[i] = (line[i] + predictor) & 255
        out[r] = row
        previous = row
    image = out.astype(np.uint8).reshape(height, width, channels)
    if colour == 3:
        image = palette[image[:, :, 0]]
    return image


def write_png(path: str | Path, image: np.ndarray) -> None:
    """(H, W, 3) floats in [0, 1] to an 8-bit RGB PNG (zlib only)."""
    pixels = (np.clip(np.asarray(image)[:, :, :3], 0.0, 1.0) * 255 + 0.5).astype(np.uint8)
    h, w = pixels.shape[:2]
    raw = b"".join(b"\x00" + pixels[r].tobytes() for r in range(h))

    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)

    Path(path).write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
                           + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))


def _image_bytes(asset: Asset, image_index: int) -> tuple[bytes, str | None]:
    image = asset.gltf["images"][image_index]
    mime = image.get("mimeType")
    if "bufferView" in image:
        return bytes(asset.source.buffer_view_bytes(image["bufferView"], f"image {image_index}")), mime
    uri = image.get("uri", "")
    if uri.startswith("data:"):
        return base64.b64decode(uri.split(",", 1)[1]), mime
    file = asset.source.image_files.get(image_index)  # resolved (and allowed) by the reader's resource policy
    if file is None:
        raise InputError(f"image {image_index}: {uri!r} was not resolved when the file was read")
    return read_regular_file(file, f"image {image_index}: {uri!r}"), mime


def materials_of(asset: Asset, mesh: SkinnedMesh) -> dict[int, Material]:
    """The base colour of every primitive of ``mesh`` (by primitive index)."""
    gltf = asset.gltf
    primitives = gltf["meshes"][mesh.mesh_index]["primitives"]
    cache: dict[int, np.ndarray] = {}
    out: dict[int, Material] = {}
    for prim_index, primitive in enumerate(primitives):
        material_index = primitive.get("material")
        pbr = (gltf.get("materials", [])[material_index] if material_index is not None else {}).get(
            "pbrMetallicRoughness", {})
        factor = np.asarray(pbr.get("baseColorFactor", [1.0, 1.0, 1.0, 1.0]), dtype=np.float64)
        info = pbr.get("baseColorTexture")
        texture, wrap, texcoord = None, (REPEAT, REPEAT), 0
        if info is not None:
            texcoord = int(info.get("texCoord", 0))
            tex = gltf["textures"][info["index"]]
            source = tex.get("source")
            if source is not None:
                if source not in cache:
                    cache[source] = decode_image(*_image_bytes(asset, source))
                texture = cache[source]
            sampler = gltf.get("samplers", [])[tex["sampler"]] if "sampler" in tex else {}
            wrap = (sampler.get("wrapS", REPEAT), sampler.get("wrapT", REPEAT))
        out[prim_index] = Material(factor=factor, texture=texture, texcoord=texcoord, wrap=wrap)
    return out


def _wrap(t: np.ndarray, mode: int) -> np.ndarray:
    if mode == CLAMP_TO_EDGE:
        return np.clip(t, 0.0, 1.0)
    if mode == MIRRORED_REPEAT:
        t = np.mod(t, 2.0)
        return np.where(t > 1.0, 2.0 - t, t)
    return np.mod(t, 1.0)


def _sample(material: Material, uv: np.ndarray) -> np.ndarray:
    """(k, 3) base colour at UVs (k, 2): bilinear, glTF UV origin top-left."""
    if material.texture is None or len(uv) == 0:
        return np.broadcast_to(material.factor[:3], (len(uv), 3)).copy()
    tex = material.texture
    h, w = tex.shape[:2]
    u, v = _wrap(uv[:, 0], material.wrap[0]), _wrap(uv[:, 1], material.wrap[1])
    x, y = u * w - 0.5, v * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    x0, y0 = x0.astype(np.int64), y0.astype(np.int64)

    def at(xi, yi):
        if material.wrap[0] == REPEAT:
            xi = np.mod(xi, w)
        if material.wrap[1] == REPEAT:
            yi = np.mod(yi, h)
        return tex[np.clip(yi, 0, h - 1), np.clip(xi, 0, w - 1), :3]

    colour = ((1 - fx) * (1 - fy) * at(x0, y0) + fx * (1 - fy) * at(x0 + 1, y0)
              + (1 - fx) * fy * at(x0, y0 + 1) + fx * fy * at(x0 + 1, y0 + 1))
    return colour * material.factor[:3]


# ------------------------------------------------------------------------------------------- raster

def rasterize(positions: np.ndarray, faces: np.ndarray, corner_uv: np.ndarray, face_material: np.ndarray,
              materials: dict[int, Material], camera: Camera, chunk: int = 2_000_000) -> Frame:
    """Z-buffered, unlit, textured triangles. ``corner_uv`` (m, 3, 2) per face corner; ``face_material``
    (m,) keys into ``materials``. No back-face culling (the nearest surface wins)."""
    positions = np.asarray(positions, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    rel = positions - camera.centre
    sx = rel @ camera.right * camera.scale + camera.width / 2.0
    sy = camera.height / 2.0 - rel @ camera.up * camera.scale
    sz = rel @ camera.forward
    tx, ty, tz = sx[faces], sy[faces], sz[faces]  # (m, 3)
    x_lo = np.clip(np.ceil(tx.min(axis=1) - 0.5), 0, camera.width).astype(np.int64)
    x_hi = np.clip(np.floor(tx.max(axis=1) - 0.5), -1, camera.width - 1).astype(np.int64)
    y_lo = np.clip(np.ceil(ty.min(axis=1) - 0.5), 0, camera.height).astype(np.int64)
    y_hi = np.clip(np.floor(ty.max(axis=1) - 0.5), -1, camera.height - 1).astype(np.int64)
    nx, ny = np.maximum(x_hi - x_lo + 1, 0), np.maximum(y_hi - y_lo + 1, 0)
    area2 = (tx[:, 1] - tx[:, 0]) * (ty[:, 2] - ty[:, 0]) - (tx[:, 2] - tx[:, 0]) * (ty[:, 1] - ty[:, 0])
    visible = np.nonzero((nx > 0) & (ny > 0) & (np.abs(area2) > 1e-12))[0]

    n_pixels = camera.width * camera.height
    best_depth = np.full(n_pixels, np.inf)
    best_colour = np.zeros((n_pixels, 3))
    counts = nx[visible] * ny[visible]
    bounds = np.r_[0, np.cumsum(counts)]
    start = 0
    while start < len(visible):
        end = int(np.searchsorted(bounds, bounds[start] + chunk, side="right")) - 1
        end = max(end, start + 1)
        tri = visible[start:end]
        cnt = counts[start:end]
        owner = np.repeat(np.arange(len(tri)), cnt)
        local = np.arange(int(cnt.sum())) - np.repeat(np.r_[0, np.cumsum(cnt)[:-1]], cnt)
        t = tri[owner]
        px = x_lo[t] + local % nx[t]
        py = y_lo[t] + local // nx[t]
        cx, cy = px + 0.5, py + 0.5
        x0, y0 = tx[t, 0], ty[t, 0]
        w1 = ((cx - x0) * (ty[t, 2] - y0) - (tx[t, 2] - x0) * (cy - y0)) / area2[t]
        w2 = ((tx[t, 1] - x0) * (cy - y0) - (cx - x0) * (ty[t, 1] - y0)) / area2[t]
        w0 = 1.0 - w1 - w2
        eps = -1e-9
        inside = (w0 >= eps) & (w1 >= eps) & (w2 >= eps)
        t, px, py, w0, w1, w2 = t[inside], px[inside], py[inside], w0[inside], w1[inside], w2[inside]
        depth = w0 * tz[t, 0] + w1 * tz[t, 1] + w2 * tz[t, 2]
        pixel = py * camera.width + px
        order = np.lexsort((depth, pixel))
        first = np.r_[True, pixel[order][1:] != pixel[order][:-1]]
        win = order[first]
        closer = depth[win] < best_depth[pixel[win]]
        win = win[closer]
        if len(win):
            bary = np.stack([w0[win], w1[win], w2[win]], axis=1)
            uv = np.einsum("kc,kcd->kd", bary, corner_uv[t[win]])
            colour = np.zeros((len(win), 3))
            mats = face_material[t[win]]
            for key in np.unique(mats):
                sel = mats == key
                colour[sel] = _sample(materials[int(key)], uv[sel])
            best_depth[pixel[win]] = depth[win]
            best_colour[pixel[win]] = colour
        start = end
    mask = np.isfinite(best_depth)
    return Frame(image=best_colour.reshape(camera.height, camera.width, 3), mask=mask.reshape(camera.height, camera.width),
                 depth=best_depth.reshape(camera.height, camera.width))


def posed_positions(mesh: SkinnedMesh, geometry: MeshGeometry, bone_matrices: np.ndarray | None) -> np.ndarray:
    """Rest positions skinned by ``bone_matrices`` (B, 4, 4) (linear blend skinning), or as they are."""
    if bone_matrices is None or not mesh.is_skinned:
        return np.asarray(geometry.vertices, dtype=np.float64)

    return skin(geometry.vertices, geometry.joints, geometry.weights, np.asarray(bone_matrices)[None])[0]


def render_mesh(asset: Asset, mesh: SkinnedMesh, bone_matrices: np.ndarray | None, camera: Camera,
                geometry: MeshGeometry | None = None) -> Frame:
    """Render one skinned mesh of ``asset`` (or a level ``geometry`` of it) posed by ``bone_matrices``
    (B, 4, 4; None: the rest positions as stored) with its materials' base colours."""
    geometry = mesh.geometry() if geometry is None else geometry
    materials = materials_of(asset, mesh)
    faces = np.asarray(geometry.faces)
    prims = np.asarray(geometry.face_primitive)
    corner_uv = np.zeros((len(faces), 3, 2))
    for prim in np.unique(prims):
        sel = prims == prim
        name = f"TEXCOORD_{materials[int(prim)].texcoord}"
        table = mesh.wedge_attributes.get(name)
        if table is not None:
            corner_uv[sel] = np.nan_to_num(table[np.asarray(geometry.face_wedges)[sel]][:, :, :2])
    return rasterize(posed_positions(mesh, geometry, bone_matrices), faces, corner_uv, prims, materials, camera)


def compare_renders(a: Frame, b: Frame) -> dict[str, float]:
    """``mean_abs_diff``: mean |a - b| over colour channels and the pixels both cover, in 8-bit levels
    (0-255); ``silhouette_iou``: covered pixels in both / in either; ``p95_abs_diff`` likewise."""
    both = a.mask & b.mask
    either = a.mask | b.mask
    diff = np.abs(a.image - b.image)[both].mean(axis=1) * 255.0 if both.any() else np.zeros(1)
    return {"mean_abs_diff": float(diff.mean()), "p95_abs_diff": float(np.percentile(diff, 95)),
            "silhouette_iou": float(both.sum() / max(either.sum(), 1))}


@dataclass
class ReferenceViews:
    """The original mesh rendered at fixed times of one clip (None: the rest pose), with the camera
    that frames all of them: what a level is compared with (:meth:`compare`)."""
    times: list[float | None]
    camera: Camera
    frames: list[Frame]
    clip: int = 0

    def compare(self, asset: Asset, mesh: SkinnedMesh, geometry: MeshGeometry | None = None) -> list[dict[str, float]]:
        """:func:`compare_renders` of ``mesh`` of ``asset`` (e.g. a written level read back) at every time."""
        return [compare_renders(ref, render_mesh(asset, mesh, pose_at(asset, mesh, t, self.clip), self.camera,
                                                 geometry))
                for ref, t in zip(self.frames, self.times)]


def pose_at(asset: Asset, mesh: SkinnedMesh, time: float | None, clip: int = 0) -> np.ndarray:
    """(B, 4, 4) bone matrices of ``mesh``'s skin at ``time`` of ``clip`` (None: the rest pose)."""
    if time is None:
        return posing.bone_matrices(asset, mesh.skin_index)
    return posing.bone_matrices(asset, mesh.skin_index, clip, time)


def reference_views(asset: Asset, mesh: SkinnedMesh, fractions: tuple[float, ...] = (0.3, 0.7), size: int = 320,
                    clip: int = 0) -> ReferenceViews:
    """The rest pose and the frames at ``fractions`` of ``clip`` (rest only without animations)."""
    times: list[float | None] = [None]
    if asset.animations:
        c = asset.animations[clip]
        times += [c.start + f * c.duration for f in fractions]
    camera = fit_camera(np.concatenate([posed_positions(mesh, mesh.geometry(), pose_at(asset, mesh, t, clip))
                                        for t in times]), size=size)
    frames = [render_mesh(asset, mesh, pose_at(asset, mesh, t, clip), camera) for t in times]
    return ReferenceViews(times=times, camera=camera, frames=frames, clip=clip)


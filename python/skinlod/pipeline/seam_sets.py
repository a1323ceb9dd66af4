"""Which attribute sets of a mesh make seams: the UV sets something reads, and which seams are priced.

    ignored = unread_texcoords(asset.gltf, mesh, keep=["TEXCOORD_1"])   # name -> (w,) bool, wedges to ignore
    seam_set_notes(meshes, ignored_by_mesh, priced)                    # the report lines

A TEXCOORD_n set that no texture of a primitive's material reads (skinlod.io.materials) only carries
data the renderer ignores, so on that primitive it is not a seam and not in the collapse cost (what
gltfpack does with such sets). ``keep`` forces sets back in (a texture the engine assigns later).
COLOR_n, custom attributes, morph targets and material borders always count.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from skinlod.io import SkinnedMesh
from skinlod.io.materials import primitive_texcoords_read

__all__ = ["unread_texcoords", "seam_set_notes"]


def unread_texcoords(gltf: dict, mesh: SkinnedMesh, keep: Sequence[str] = ()) -> dict[str, np.ndarray]:
    """TEXCOORD_n name -> (w,) bool: the mesh's wedges whose primitive's material reads no texture
    through that set (only names with at least one such wedge; none for names in ``keep``)."""
    read = primitive_texcoords_read(gltf, mesh.mesh_index)
    out = {}
    for name in sorted(mesh.wedge_attributes):
        if not name.startswith("TEXCOORD_") or name in keep:
            continue
        unread = [p for p, names in read.items() if name not in names]
        mask = np.isin(mesh.wedge_primitive, unread)
        if mask.any():
            out[name] = mask
    return out


def seam_set_notes(meshes: Sequence[SkinnedMesh], ignored: dict[int, dict[str, np.ndarray]],
                   priced: Sequence[str], hard: bool, creases: str | None = None) -> list[str]:
    """One report line: the attribute sets treated as seams (priced or walls) and those ignored as unused;
    ``creases`` ("priced" or "wall"): how the input's hard normal edges were treated, None: no mesh has any."""
    seams, unused = set(), set()
    for mesh in meshes:
        masks = ignored.get(mesh.mesh_index, {})
        for name in mesh.wedge_attributes:
            if name in ("NORMAL", "TANGENT"):
                continue
            mask = masks.get(name)
            if mask is None or not mask.all():
                seams.add(name)
            if mask is not None and mask.any():
                unused.add(name)
    if any(m.morph_targets for m in meshes):
        seams.add("morph targets")
    if not seams and not unused and creases is None:
        return []
    how = [f"{n} ({'wall' if hard or n not in priced else 'priced'})" for n in sorted(seams)]
    if creases is not None:
        how.append(f"creases ({creases})")
    line = "seams: " + (", ".join(how) if how else "none") + ", material borders (wall)"
    if unused:
        line += f"; ignored as unused (no texture reads them): {', '.join(sorted(unused))}"
    return [line]

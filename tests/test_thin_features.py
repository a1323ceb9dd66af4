"""Thin tips stay (issue 28): a low-poly creature whose legs end in long thin claws.

The sliver guard used to refuse every collapse that left a worse sliver than the faces it replaced.
Around a thin tip every collapse that narrows the ring does, so the only legal collapses left were the
ones that cut the tip off: at 25 % the static method put a claw tip 11.8 % of the diagonal away from its
level in the rest pose, where OpenMesh's stock QEM decimater keeps every vertex within 1.5 %. Slivers are
now refused only where a collapse is all but free (the ties of flat regions).
"""
from __future__ import annotations

import numpy as np
import pytest

from skinlod import _core
from skinlod.characters import creature
from skinlod.io import read_gltf
from skinlod.io.character_export import write_character_glb
from skinlod.pipeline import simplify_asset


@pytest.fixture(scope="module")
def clawed(tmp_path_factory):
    path = write_character_glb(creature(0.2, claws=True), tmp_path_factory.mktemp("claws") / "claws.glb")
    return read_gltf(path)


def farthest_vertex(mesh, vertices, faces) -> float:
    """Largest rest-pose distance of an input vertex from the surface (vertices, faces), in % of the diagonal."""
    sq, _, _ = _core.closest_points(vertices, faces, mesh.vertices)
    return 100.0 * float(np.sqrt(sq.max())) / float(np.linalg.norm(np.ptp(mesh.vertices, axis=0)))


@pytest.mark.parametrize("method", ["skinlod", "static"])
def test_claw_tips_stay_as_close_as_stock_qem_keeps_them(clawed, method):
    mesh = clawed.meshes[0]
    run = simplify_asset(clawed, [0.5, 0.25], method=method)
    for level in run.meshes[0].geometries:
        stock = _core.stock_decimate(mesh.vertices, mesh.faces, len(level.faces))
        ours = farthest_vertex(mesh, level.vertices, level.faces)
        theirs = farthest_vertex(mesh, stock["vertices"], stock["faces"])
        # Measured: skinlod 0.50 / 1.18 %, static 0.63 / 1.66 %, stock 0.90 / 1.49 % (before: static 11.8 % at 25 %).
        assert ours <= max(1.5 * theirs, 1.0), f"{method} at {len(level.faces)} triangles: {ours:.2f} % vs {theirs:.2f} %"

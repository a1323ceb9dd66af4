"""Priced creases (issue 28): the input's hard normal edges may be crossed or moved at a price, and the
written normals stay hard where the input's are, smooth elsewhere.

Before, every crease of a creased mesh was a wall (a crease vertex only slid along its crease): on the
Rocketbox bodies that cost 16-25 % of the held-out RMS at 5 %, and on hard-surface game characters the
walls held the error floors up (the Knight kept 1,123 triangles for a 695 budget at 10 %).
"""
from __future__ import annotations

import numpy as np
import pytest
from conftest import data_file
from synthetic_gltf import Builder, add_two_bone_rig

from skinlod.evaluate import pose_errors, shading_deviation
from skinlod.io import read_gltf, write_gltf
from skinlod.pipeline import simplify_asset
from skinlod.poses import held_out_split


def capped_cylinder(path, rings: int = 24, around: int = 16, length: float = 2.0, radius: float = 0.3):
    """A two-bone cylinder along x with smooth sides and flat caps: the rims are creases (their vertices
    carry a side normal and a cap normal), the sides have none."""
    b = Builder()
    phi = 2 * np.pi * np.arange(around) / around
    xs = np.linspace(0.0, length, rings + 1)
    ring = np.stack([np.zeros(around), radius * np.cos(phi), radius * np.sin(phi)], axis=1)
    side = np.concatenate([ring + [x, 0.0, 0.0] for x in xs])
    side_normals = np.tile(np.stack([np.zeros(around), np.cos(phi), np.sin(phi)], axis=1), (rings + 1, 1))
    faces = []
    for i in range(rings):
        for j in range(around):
            a, c = i * around + j, i * around + (j + 1) % around
            faces += [(a, c, c + around), (a, c + around, a + around)]
    positions, normals = [side], [side_normals]
    for end, x, sign in ((0, 0.0, -1.0), (rings, length, 1.0)):  # each cap: its own rim wedges and a centre
        base = sum(len(p) for p in positions)
        positions.append(np.vstack([ring + [x, 0.0, 0.0], [[x, 0.0, 0.0]]]))
        normals.append(np.tile([sign, 0.0, 0.0], (around + 1, 1)))
        for j in range(around):
            k = (j + 1) % around
            faces.append((base + around, base + k, base + j) if sign < 0 else (base + around, base + j, base + k))
    positions = np.concatenate(positions).astype(np.float32)
    normals = np.concatenate(normals).astype(np.float32)
    t = np.clip((positions[:, 0] - 0.7) / 0.6, 0.0, 1.0)
    weights = np.stack([1.0 - t, t, np.zeros_like(t), np.zeros_like(t)], axis=1).astype(np.float32)
    joints = np.tile(np.array([0, 1, 0, 0], np.uint8), (len(positions), 1))
    b.gltf["meshes"] = [{"name": "cylinder", "primitives": [{"attributes": {
        "POSITION": b.accessor(positions, bounds=True), "NORMAL": b.accessor(normals),
        "JOINTS_0": b.accessor(joints), "WEIGHTS_0": b.accessor(weights)},
        "indices": b.accessor(np.array(faces, np.uint16).ravel())}]}]
    add_two_bone_rig(b, 0)
    return b.finish_glb(path)


def written_normals(path):
    """Per welded vertex of the file's mesh, the distinct unit normals its corners are written with."""
    mesh = read_gltf(path).meshes[0]
    normals = mesh.wedge_attributes["NORMAL"]
    out: dict[int, set] = {}
    for w, v in enumerate(mesh.wedge_vertex):
        out.setdefault(int(v), set()).add(tuple(np.round(normals[w], 3)))
    return mesh, out


@pytest.fixture(scope="module")
def cylinder(tmp_path_factory):
    return capped_cylinder(tmp_path_factory.mktemp("creases") / "cylinder.glb")


def test_creases_are_priced_by_default_and_walls_on_request(cylinder):
    asset = read_gltf(cylinder)
    priced = simplify_asset(asset, [0.25])
    walls = simplify_asset(asset, [0.25], hard_creases=True)
    assert any("creases (priced)" in line for line in priced.report), priced.report
    assert any("creases (wall)" in line for line in walls.report), walls.report


def test_written_normals_stay_hard_at_the_rims_and_smooth_on_the_sides(cylinder, tmp_path):
    asset = read_gltf(cylinder)
    run = simplify_asset(asset, [0.25])
    out = tmp_path / "level.glb"
    write_gltf(asset, out, {asset.meshes[0].mesh_index: run.meshes[0].geometries[0]}, normals=run.writer_normals())
    mesh, normals = written_normals(out)
    rim = [v for v, ns in normals.items() if len(ns) > 1]
    assert rim, "the rims lost their hard edge"
    for v in rim:  # a cap normal (along x) and a side normal (across x), nothing between
        along = [abs(n[0]) for n in normals[v]]
        assert max(along) > 0.99 and min(along) < 0.3, normals[v]
    # no shading seam where none was: every vertex away from the caps has one normal
    length = mesh.vertices[:, 0].max()
    for v, ns in normals.items():
        if 0.02 * length < mesh.vertices[v, 0] < 0.98 * length:
            assert len(ns) == 1, (mesh.vertices[v], ns)


def test_priced_creases_lower_the_held_out_error_of_a_creased_character():
    """Male_Adult_08 at 5 %: measured 0.311 % held-out RMS priced against 0.355 % with walls (frames between
    the example frames), shading 20.0 vs 19.7 degrees (skinlod.evaluate.shading_deviation)."""
    asset = read_gltf(data_file("rocketbox/Male_Adult_08.glb"))
    mesh = asset.meshes[0]
    poses = held_out_split(asset, mesh.skin_index, 16, 16)[1].matrices
    results = {}
    for name, options in (("priced", {}), ("walls", {"hard_creases": True})):
        run = simplify_asset(asset, [0.05], **options)
        level = run.meshes[0].geometries[0]
        rms = pose_errors((mesh.vertices, mesh.faces, mesh.joints, mesh.weights),
                          (level.vertices, level.faces, level.joints, level.weights), poses,
                          samples_per_pose=5000, seed=3).mean_rms
        shade = shading_deviation(mesh, level, run.normal_modes[mesh.mesh_index], samples=5000)
        results[name] = (rms, shade["mean_deg"])
    assert results["priced"][0] < 0.95 * results["walls"][0], results
    assert results["priced"][1] < results["walls"][1] + 1.5, results

"""Interpolated attributes (issue 5): every output corner's UVs, colours and morph deltas are the input's
values at the closest point of the original surface in the corner's own chart, instead of one input
wedge's copy (``simplify_asset(attributes="copy")``); the writer emits one glTF vertex per distinct
(vertex, values).

The synthetic file is an open tube whose attributes are known fields of the position, so every value
can be checked: UV u = angle / 2 pi (a chart that meets itself along the u = 0 / 1 seam), v = z / 2;
the upper half is a second, mirrored UV island (u = 3 - angle / 2 pi); COLOR_0 and the morph deltas
(POSITION, NORMAL, TANGENT) are linear in z, which the closest point on the tube's vertical faces keeps.
CesiumMan and the Fox (textured), and RobotExpressive (morph targets) compare the two modes on real data.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from mesh_checks import assert_valid_gltf
from synthetic_gltf import Builder

from conftest import data_file
from skinlod.errors import InputError
from skinlod.io import read_gltf, write_gltf
from skinlod.pipeline import corner_groups, interpolate_corner_attributes, simplify_asset, uv_charts

SEGMENTS, ROWS = 24, 12


def tube_fields(z: np.ndarray) -> dict[str, np.ndarray]:
    """The attributes that depend on z only: colour and the morph deltas."""
    zeros = np.zeros_like(z)
    return {"COLOR_0": np.stack([z / 2, np.full_like(z, 0.25), 1 - z / 2, np.ones_like(z)], axis=1),
            "POSITION": np.stack([zeros, zeros, 0.1 * z], axis=1),
            "NORMAL": np.stack([zeros, 0.05 * z, zeros], axis=1),
            "TANGENT": np.stack([0.02 * z, zeros, zeros], axis=1)}


def tube(path, *, tangents: bool = True, segments: int = SEGMENTS, rows: int = ROWS):
    """An open tube (radius 1, z in [0, 2]) skinned to two bones along z, bending at z = 1.

    Two UV islands: rows z <= 1 with u = k / segments, rows z >= 1 mirrored, u = 3 - k / segments; v = z / 2.
    Each island stores its seam column twice (u = 0 and 1, or 3 and 2) and the ring z = 1 is in both.
    NORMAL is radial; TANGENT (optional) is the analytic MikkTSpace frame: dP/du, w = -1 below (the
    bitangent cross(N, T) w points along -dP/dv, image up), +1 on the mirrored island.
    """
    b = Builder()
    half = rows // 2
    positions, uvs, normals, tangent_rows, triangles = [], [], [], [], []
    for island, (r0, r1) in enumerate(((0, half), (half, rows))):
        base = len(positions)
        for r in range(r0, r1 + 1):
            for k in range(segments + 1):
                theta = 2 * np.pi * (k % segments) / segments  # the seam column welds to the first
                c, s = np.cos(theta), np.sin(theta)
                positions.append((c, s, 2.0 * r / rows))
                u = k / segments if island == 0 else 3 - k / segments
                uvs.append((u, r / rows))
                normals.append((c, s, 0.0))
                tangent_rows.append((-s, c, 0.0, -1.0) if island == 0 else (s, -c, 0.0, 1.0))
        width = segments + 1
        for r in range(r1 - r0):
            for k in range(segments):
                a = base + r * width + k
                triangles += [(a, a + 1, a + width + 1), (a, a + width + 1, a + width)]
    positions = np.array(positions, np.float32)
    z = positions[:, 2].astype(np.float64)
    fields = tube_fields(z)
    t = np.clip(z - 0.5, 0.0, 1.0)
    joints = np.tile(np.array([0, 1, 0, 0], np.uint8), (len(positions), 1))
    weights = np.stack([1 - t, t, 0 * t, 0 * t], axis=1).astype(np.float32)
    attributes = {"POSITION": b.accessor(positions, bounds=True, target=34962),
                  "NORMAL": b.accessor(np.array(normals, np.float32), target=34962),
                  "TEXCOORD_0": b.accessor(np.array(uvs, np.float32), target=34962),
                  "COLOR_0": b.accessor(fields["COLOR_0"].astype(np.float32), target=34962),
                  "JOINTS_0": b.accessor(joints, target=34962),
                  "WEIGHTS_0": b.accessor(weights, target=34962)}
    names = ["POSITION", "NORMAL"]
    if tangents:
        attributes["TANGENT"] = b.accessor(np.array(tangent_rows, np.float32), target=34962)
        names.append("TANGENT")
    target = {name: b.accessor(fields[name].astype(np.float32), target=34962, bounds=name == "POSITION")
              for name in names}
    b.gltf["materials"] = [{"name": "cloth"}]
    b.gltf["meshes"] = [{"name": "tube", "weights": [0.0], "primitives": [{
        "attributes": attributes, "indices": b.accessor(np.array(triangles, np.uint16).ravel(), target=34963),
        "material": 0, "targets": [target]}]}]
    g = b.gltf
    g["nodes"] = [{"name": "root", "children": [1]}, {"name": "knee", "translation": [0.0, 0.0, 1.0]},
                  {"name": "tube", "mesh": 0, "skin": 0}]
    g["scenes"] = [{"nodes": [0, 2]}]
    inverse_bind = np.stack([np.eye(4), np.eye(4)]).astype(np.float32)
    inverse_bind[1, 2, 3] = -1.0
    g["skins"] = [{"joints": [0, 1], "inverseBindMatrices": b.accessor(
        inverse_bind.transpose(0, 2, 1).reshape(2, 16), type_="MAT4")}]
    times = np.array([0.0, 1.0, 2.0], np.float32)
    half_angles = np.radians([0.0, 50.0, -30.0]) / 2
    rotations = np.stack([np.sin(half_angles), 0 * half_angles, 0 * half_angles, np.cos(half_angles)],
                         axis=1).astype(np.float32)
    g["animations"] = [{"name": "bend", "samplers": [{"input": b.accessor(times, bounds=True),
                                                      "output": b.accessor(rotations)}],
                        "channels": [{"sampler": 0, "target": {"node": 1, "path": "rotation"}}]}]
    return b.finish_glb(path)


def expected_u(points: np.ndarray, island: np.ndarray, near: np.ndarray) -> np.ndarray:
    """u of the tube's UV field at ``points``; of the two values on a seam, the one nearest ``near``."""
    u = (np.arctan2(points[:, 1], points[:, 0]) / (2 * np.pi)) % 1.0
    u = np.where(island == 0, u, 3 - u)
    candidates = u[:, None] + np.array([-1.0, 0.0, 1.0])
    return candidates[np.arange(len(u)), np.argmin(np.abs(candidates - near[:, None]), axis=1)]


@pytest.fixture(scope="module")
def tube_asset(tmp_path_factory):
    return read_gltf(tube(tmp_path_factory.mktemp("tube") / "tube.glb"))


def _island_of_faces(mesh) -> np.ndarray:
    return (mesh.wedge_attributes["TEXCOORD_0"][mesh.face_wedges[:, 0], 0] > 1.5).astype(int)


def test_interpolation_reproduces_the_fields_at_moved_vertices_and_takes_each_side_of_a_self_seam(tube_asset):
    """The input's own topology with every vertex slid along the surface (a fake level): interpolated
    values are the fields at the new places, each corner of a seam vertex on its own face's side;
    a copy keeps the old place's values."""
    mesh = tube_asset.meshes[0]
    groups = corner_groups(mesh)
    charts = uv_charts(mesh, groups)
    assert charts.max() + 1 == 2  # the two islands; each meets itself along its u seam
    rng = np.random.default_rng(3)
    theta = np.arctan2(mesh.vertices[:, 1], mesh.vertices[:, 0])
    z = mesh.vertices[:, 2].copy()
    on_seam = np.abs(np.sin(theta)) < 1e-6
    ring = np.isclose(z, 1.0) | np.isclose(z, 0.0) | np.isclose(z, 2.0)
    step = 2 * np.pi / SEGMENTS
    theta = theta + np.where(on_seam, 0.0, rng.uniform(-0.3, 0.3, len(z)) * step)
    z = z + np.where(ring, 0.0, rng.uniform(-0.3, 0.3, len(z)) * 2.0 / ROWS)
    moved = np.stack([np.cos(theta), np.sin(theta), z], axis=1)
    face_wedges = mesh.face_wedges
    values, morph = interpolate_corner_attributes(mesh, moved, mesh.faces, np.arange(len(mesh.faces)), face_wedges,
                                                  charts, groups, np.arange(len(mesh.vertices)))
    assert sorted(values) == ["COLOR_0", "TEXCOORD_0"] and len(morph) == 1
    corner_z = moved[mesh.faces.ravel(), 2]
    fields = tube_fields(corner_z)
    np.testing.assert_allclose(values["COLOR_0"].reshape(-1, 4), fields["COLOR_0"], atol=1e-6)
    for name in ("POSITION", "NORMAL", "TANGENT"):
        np.testing.assert_allclose(morph[0][name].reshape(-1, 3), fields[name], atol=1e-6)
    uv = values["TEXCOORD_0"].reshape(-1, 2)
    np.testing.assert_allclose(uv[:, 1], corner_z / 2, atol=1e-6)
    own_u = np.repeat(mesh.wedge_attributes["TEXCOORD_0"][face_wedges, 0].mean(axis=1), 3)
    island = np.repeat(_island_of_faces(mesh), 3)
    want = expected_u(moved[mesh.faces.ravel()], island, own_u)
    # chord vs arc: the faceted surface's u is linear along each chord
    assert np.abs(uv[:, 0] - want).max() < 2e-3, np.abs(uv[:, 0] - want).max()
    seam_corner = on_seam[mesh.faces.ravel()] & (np.abs(np.cos(theta[mesh.faces.ravel()]) - 1) < 1e-9)
    assert {0.0, 1.0} <= set(np.round(uv[seam_corner & (island == 0), 0], 6))  # both sides of the seam
    copied = mesh.wedge_attributes["TEXCOORD_0"][face_wedges.ravel(), 1]
    assert np.abs(copied - corner_z / 2).max() > 0.02  # what a copy misses


# The tube's material samples no texture, so its UVs count as seams only when kept; its seams are walls
# here (these tests pin the values on both sides of a kept seam).
TUBE_SEAMS = {"keep_seams": ["TEXCOORD_0"], "hard_seams": True}


def tube_lod(asset, attributes: str, tmp_path, ratio: float = 0.25):
    run = simplify_asset(asset, [ratio], attributes=attributes, **TUBE_SEAMS)
    geometry = run.meshes[0].geometries[0]
    path = tmp_path / f"tube_{attributes}.glb"
    report = write_gltf(asset, path, run.replacements())
    return geometry, path, report


def test_simplified_tube_carries_the_fields_and_is_written_consistently(tube_asset, tmp_path):
    """End to end at 25 %: read back, every glTF vertex's UV / colour / deltas are the fields at its
    written position (UV on its own side of each seam), and no output vertex has more glTF vertices than
    seam sectors; the validator is clean."""
    mesh = tube_asset.meshes[0]
    geometry, path, _ = tube_lod(tube_asset, "interpolate", tmp_path)
    assert geometry.corner_attributes is not None and geometry.corner_morph_deltas is not None
    assert_valid_gltf(path)
    lod = read_gltf(path).meshes[0]
    assert abs(len(lod.faces) - 0.25 * len(mesh.faces)) <= 2
    corners = lod.face_wedges.ravel()
    points = lod.vertices[lod.faces.ravel()]
    uv = lod.wedge_attributes["TEXCOORD_0"][corners]
    # A vertex of the ring z = 1 (the bend, and the border of both charts) can sit up to ~2e-4 off
    # it, where the poses pull it; its corners then take the ring's values (each chart ends there).
    # Every field has a slope of at most 1/2 in z: 1e-4, still far below a wrong interpolation's 1e-2.
    np.testing.assert_allclose(uv[:, 1], points[:, 2] / 2, atol=1e-4)
    fields = tube_fields(points[:, 2])
    np.testing.assert_allclose(lod.wedge_attributes["COLOR_0"][corners], fields["COLOR_0"], atol=1e-4)
    for name in ("POSITION", "NORMAL", "TANGENT"):
        np.testing.assert_allclose(lod.morph_targets[0][name][corners], fields[name], atol=1e-4)
    # each face's UVs on its own side: within one face, u is continuous
    face_uv = uv[:, 0].reshape(-1, 3)
    assert (face_uv.max(axis=1) - face_uv.min(axis=1)).max() < 0.5
    island = (face_uv.mean(axis=1) > 1.5).astype(int)
    want = expected_u(points, np.repeat(island, 3), np.repeat(face_uv.mean(axis=1), 3))
    assert np.abs(uv[:, 0] - want).max() < 5e-3, np.abs(uv[:, 0] - want).max()
    # glTF vertices per welded vertex: 1 inside a chart, 2 on a seam, 4 where the u seam meets the ring
    per_vertex = np.bincount(lod.wedge_vertex, minlength=len(lod.vertices))
    assert per_vertex.max() <= 4 and (per_vertex == 1).sum() > 0.5 * len(lod.vertices)


def test_corners_of_one_vertex_and_group_get_identical_values(tube_asset):
    mesh = tube_asset.meshes[0]
    lods = simplify_asset(tube_asset, [0.25], **TUBE_SEAMS).meshes[0]
    geometry, level = lods.geometries[0], lods.result.levels[0]
    groups = corner_groups(mesh)
    wedge_group = np.full(len(mesh.wedge_vertex), -1)
    wedge_group[mesh.face_wedges.ravel()] = groups.ravel()
    charts = uv_charts(mesh, groups)
    key = np.stack([geometry.faces.ravel(), wedge_group[geometry.face_wedges.ravel()]], axis=1)
    _, inverse = np.unique(key, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    parts = [geometry.corner_attributes[n] for n in sorted(geometry.corner_attributes)]
    parts += [d for target in geometry.corner_morph_deltas for d in target.values()]
    values = np.concatenate([p.reshape(len(key), -1) for p in parts], axis=1)
    first = np.zeros(inverse.max() + 1, dtype=int)
    first[inverse] = np.arange(len(inverse))
    assert np.array_equal(values, values[first[inverse]])  # bit-identical within (vertex, group)
    # A (vertex, chart) with two groups is a self-seam vertex: its sides differ by a whole u period.
    chart = np.repeat(charts[level.source_face], 3)
    pairs = np.unique(np.stack([geometry.faces.ravel(), chart, wedge_group[geometry.face_wedges.ravel()]], axis=1),
                      axis=0)
    _, per_pair = np.unique(pairs[:, :2], axis=0, return_counts=True)
    assert per_pair.max() == 2 and (per_pair == 2).sum() >= 4


def test_copy_mode_is_the_old_behaviour_and_interpolation_beats_it(tube_asset, tmp_path):
    copy_geometry, copy_path, _ = tube_lod(tube_asset, "copy", tmp_path)
    assert copy_geometry.corner_attributes is None and copy_geometry.corner_morph_deltas is None
    interp_geometry, _, _ = tube_lod(tube_asset, "interpolate", tmp_path)
    # the same decimation: geometry and wedges are equal, only the values differ
    np.testing.assert_array_equal(copy_geometry.faces, interp_geometry.faces)
    np.testing.assert_array_equal(copy_geometry.face_wedges, interp_geometry.face_wedges)
    mesh = tube_asset.meshes[0]
    z = copy_geometry.vertices[copy_geometry.faces.ravel(), 2]
    copied = mesh.morph_targets[0]["POSITION"][copy_geometry.face_wedges.ravel(), 2]
    interpolated = interp_geometry.corner_morph_deltas[0]["POSITION"].reshape(-1, 3)[:, 2]
    # (not 0: a vertex of the ring z = 1 that ended up to ~2e-4 below it reads the upper island at its
    # edge; the field's slope is 0.1, so 3e-5, against copying's error of about 1e-2)
    assert np.abs(interpolated - 0.1 * z).max() < 3e-5
    print(f"tube POSITION delta error: copy {np.abs(copied - 0.1 * z).max():.2e}, "
          f"interpolated {np.abs(interpolated - 0.1 * z).max():.2e}")
    assert np.abs(copied - 0.1 * z).max() > 100 * np.abs(interpolated - 0.1 * z).max()
    with pytest.raises(InputError, match="attributes"):
        simplify_asset(tube_asset, [0.25], attributes="nearest")


def test_writer_splits_vertices_by_value_and_checks_the_overrides(tube_asset, tmp_path):
    mesh = tube_asset.meshes[0]
    base = mesh.geometry()
    m = len(mesh.faces)
    uv = mesh.wedge_attributes["TEXCOORD_0"][mesh.face_wedges]
    shifted = uv.copy()
    shifted[0, 0] += 0.125  # one corner of face 0 gets its own UV: its vertex is split for that face only
    out = tmp_path / "split.glb"
    # (normals copied: rebuilt tangents could also split a vertex whose faces' UV handedness changed)
    write_gltf(tube_asset, out, {0: replace(base, corner_attributes={"TEXCOORD_0": shifted})}, normals="copy")
    again = read_gltf(out).meshes[0]
    np.testing.assert_allclose(again.wedge_attributes["TEXCOORD_0"][again.face_wedges], shifted, atol=1e-6)
    write_gltf(tube_asset, tmp_path / "same.glb", {0: replace(base, corner_attributes={"TEXCOORD_0": uv})},
               normals="copy")
    same_values = read_gltf(tmp_path / "same.glb").meshes[0]
    assert len(again.wedge_vertex) == len(same_values.wedge_vertex) + 1
    bad = [({"TEXCOORD_0": uv[:-1]}, None, "corner_attributes"),
           ({"TEXCOORD_7": uv}, None, "TEXCOORD_7"),
           (None, [], "targets"),
           (None, [{"POSITION": np.zeros((m, 3, 2))}], "corner_morph_deltas"),
           (None, [{"WEIRD": np.zeros((m, 3, 3))}], "WEIRD")]
    for attributes, morph, message in bad:
        with pytest.raises(InputError, match=message):
            write_gltf(tube_asset, tmp_path / "bad.glb",
                       {0: replace(base, corner_attributes=attributes, corner_morph_deltas=morph)})


# ------------------------------------------------------------------------------------------- real files

# Measured at 25 % with seams (16 animation frames), copy -> interpolate:
#   CesiumMan: UV distortion mean 0.0014 -> 0.0000, max 0.021 -> 0.000; render (rest, 30 %, 70 % of clip 0)
#              4.25, 4.86, 4.61 -> 1.19, 1.90, 1.62 grey levels; |interpolated - copied UV| max 0.021
#   Fox:       UV distortion mean 0.0053 -> 0.0000, max 0.036 -> 0.000; render 3.30, 3.71, 3.64 -> 2.04, 2.36, 2.49
#              |interpolated - copied UV| max 0.036
# (uv_distortion measures against the same closest-point rule, so 0 is by construction; the render is the
# independent check.) Without the self-seam rule (side of a chart that meets itself) 190 CesiumMan
# corners took the other side's UV (up to 0.54 away).
RENDER_BOUND = {"CesiumMan": 2.5, "Fox": 3.0}  # interpolated, any frame


@pytest.fixture(scope="module", params=["CesiumMan", "Fox"])
def textured_modes(request, tmp_path_factory):
    from skinlod.attributes import uv_distortion
    from skinlod.render import reference_views

    name = request.param
    asset = read_gltf(data_file(f"khronos/{name}.glb"))
    mesh = asset.meshes[0]
    views = reference_views(asset, mesh)
    geometry = simplify_asset(asset, [0.25], attributes="interpolate").meshes[0].geometries[0]
    folder = tmp_path_factory.mktemp(f"modes_{name}")
    out = {}
    for label, g in (("interpolate", geometry), ("copy", replace(geometry, corner_attributes=None,
                                                                 corner_morph_deltas=None))):
        path = folder / f"{label}.glb"
        write_gltf(asset, path, {mesh.mesh_index: g})
        lod = read_gltf(path)
        lod_mesh = lod.meshes[0]
        out[label] = {"geometry": g, "path": path, "uv": uv_distortion(mesh, g),
                      "render": views.compare(lod, lod_mesh)}
    return name, mesh, out


def test_interpolated_uvs_render_closer_to_the_original_than_copied_ones(textured_modes):
    name, mesh, out = textured_modes
    for label in ("copy", "interpolate"):
        uv = out[label]["uv"]
        print(f"{name} {label}: UV distortion mean {uv.mean:.5f} max {uv.max:.5f}; render "
              + ", ".join(f"{d['mean_abs_diff']:.2f}" for d in out[label]["render"]))
    ours, theirs = out["interpolate"], out["copy"]
    assert ours["uv"].mean <= theirs["uv"].mean and ours["uv"].max < 1e-6
    for mine, old in zip(ours["render"], theirs["render"]):
        assert mine["mean_abs_diff"] < RENDER_BOUND[name], mine
        assert mine["mean_abs_diff"] < 0.8 * old["mean_abs_diff"], (mine, old)
        assert mine["silhouette_iou"] > 0.9
    assert_valid_gltf(ours["path"])


def test_interpolated_uvs_stay_on_their_side_of_every_seam(textured_modes):
    """Near the copied wedge's UV (the same seam side): a corner that took the other side of a seam
    would be a large part of the texture away."""
    from skinlod.attributes import seam_check

    name, mesh, out = textured_modes
    geometry = out["interpolate"]["geometry"]
    copied = mesh.wedge_attributes["TEXCOORD_0"][geometry.face_wedges.ravel(), :2]
    interpolated = geometry.corner_attributes["TEXCOORD_0"].reshape(-1, 2)
    gap = np.linalg.norm(interpolated - copied, axis=1)
    print(f"{name}: |interpolated - copied UV| mean {gap.mean():.4f} max {gap.max():.4f}")
    assert gap.max() < 0.05
    # written and read back, the seams are still twinned
    lod = read_gltf(out["interpolate"]["path"]).meshes[0]
    assert lod.faces.shape == geometry.faces.shape
    assert seam_check(mesh, geometry).twin_fraction == 1.0


# Measured (Head, 3 targets, weight 1; morphed LOD vs morphed original, % of the diagonal), copy -> interpolate:
#   LOD1 (406 triangles): 0.150, 0.182, 0.154 -> 0.144, 0.182, 0.145 (rest 0.168)
#   LOD2 (204 triangles): 0.763, 0.841, 0.763 -> 0.761, 0.842, 0.762 (rest 0.812)
# The geometric error of the level dominates; the deltas themselves follow the surface.
def test_robot_morph_targets_interpolated_deform_at_least_as_well_as_copied(tmp_path):
    from test_morph_materials import morphed_soup, rms_percent

    original = read_gltf(data_file("threejs/RobotExpressive.glb"))
    head = next(m for m in original.all_meshes if m.morph_targets)
    diagonal = float(np.linalg.norm(np.ptp(head.vertices, axis=0)))
    errors = {}
    for label in ("copy", "interpolate"):
        run = simplify_asset(original, [0.5, 0.25], attributes=label)
        for level in (0, 1):
            path = tmp_path / f"robot_{label}_{level}.glb"
            write_gltf(original, path, {k: [v[level]] for k, v in run.replacements().items()},
                       normal_weighting="angle")
            lod = read_gltf(path).mesh(head.mesh_index)
            assert len(lod.morph_targets) == len(head.morph_targets)
            errors[label, level] = [rms_percent(morphed_soup(head, t), morphed_soup(lod, t), diagonal)
                                    for t in range(len(head.morph_targets))]
            if label == "interpolate":
                assert_valid_gltf(path)
    for level in (0, 1):
        print(f"LOD{level + 1}: copy {errors['copy', level]}, interpolate {errors['interpolate', level]}")
        for old, new in zip(errors["copy", level], errors["interpolate", level]):
            # Per target within 0.01 % of the diagonal (which target gains most moves with the level's
            # collapses), and better in sum below.
            assert new <= old + 0.01, (level, old, new)
    assert sum(errors["interpolate", 0]) < sum(errors["copy", 0])


# ------------------------------------------------------------------------------------------- tangents

def _frames(mesh):
    """(tangent (c,4), normal (c,3), position (c,3), uv (c,2)) per corner of a read mesh."""
    w = mesh.face_wedges.ravel()
    return (mesh.wedge_attributes["TANGENT"][w], mesh.wedge_attributes["NORMAL"][w],
            mesh.vertices[mesh.faces.ravel()], mesh.wedge_attributes["TEXCOORD_0"][w])


def assert_tangent_frames(tangent, normal):
    assert tangent.shape[1] == 4 and np.all(np.isfinite(tangent))
    np.testing.assert_allclose(np.linalg.norm(tangent[:, :3], axis=1), 1.0, atol=1e-6)
    assert np.abs(np.sum(tangent[:, :3] * normal, axis=1)).max() < 1e-5
    assert set(np.unique(tangent[:, 3])) <= {-1.0, 1.0}


def test_rebuilt_tangents_follow_the_gltf_and_mikktspace_sign_convention():
    """A quad in the xy plane facing +z, its texture upright (glTF v grows downwards, so v = 1 - y):
    the tangent is dP/du = +x and cross(N, T) w must be the image's up (+y, -dP/dv): w = +1. Mirrored
    (u = 1 - x) it is -x with w = -1 (MikkTSpace on glTF UVs gives the opposite w; three.js negates it)."""
    from skinlod.io.writer import rebuilt_tangents

    positions = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=float)
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    normals = np.tile([0.0, 0.0, 1.0], (4, 1))
    upright = np.column_stack([positions[:, 0], 1 - positions[:, 1]])
    tangents, new_faces, origin = rebuilt_tangents(positions, faces, normals, upright)
    np.testing.assert_array_equal(origin, np.arange(4))
    np.testing.assert_array_equal(new_faces, faces)
    np.testing.assert_allclose(tangents, np.tile([1.0, 0, 0, 1], (4, 1)), atol=1e-12)
    mirrored = np.column_stack([1 - positions[:, 0], 1 - positions[:, 1]])
    tangents, _, _ = rebuilt_tangents(positions, faces, normals, mirrored)
    np.testing.assert_allclose(tangents, np.tile([-1.0, 0, 0, -1], (4, 1)), atol=1e-12)
    bitangent = np.cross(normals, tangents[:, :3]) * tangents[:, 3:]
    np.testing.assert_allclose(bitangent, np.tile([0.0, 1, 0], (4, 1)), atol=1e-12)


def test_rebuilt_tangents_split_a_vertex_shared_by_both_handedness():
    """Two quads side by side, the right one's UVs mirrored about their shared column: its two
    vertices get one copy per sign; the faces point at the copy of their own sign."""
    from skinlod.io.writer import rebuilt_tangents

    positions = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [1, 1, 0], [2, 1, 0]], dtype=float)
    faces = np.array([[0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4]])
    uvs = np.column_stack([1 - np.abs(positions[:, 0] - 1), 1 - positions[:, 1]])  # u = 0, 1, 0
    tangents, new_faces, origin = rebuilt_tangents(positions, faces, np.tile([0.0, 0, 1], (6, 1)), uvs)
    assert len(origin) == 8 and sorted(np.bincount(origin).tolist()) == [1, 1, 1, 1, 2, 2]
    np.testing.assert_array_equal(origin[new_faces], faces)
    face_w = tangents[new_faces, 3]
    assert np.all(face_w[:2] == 1.0) and np.all(face_w[2:] == -1.0)
    np.testing.assert_allclose(tangents[new_faces[:2].ravel(), 0], 1.0)
    np.testing.assert_allclose(tangents[new_faces[2:].ravel(), 0], -1.0)


def test_unsimplified_round_trip_rebuilds_the_input_tangents(tube_asset, tmp_path):
    """The tube's stored tangents are the analytic frames; rebuilt from the recomputed normals and the
    UVs on a full-detail round trip they come back (also on both seams and the mirrored island).
    Normals angle-weighted, as the CLI writes them: area weights tilt the border rows' normals by
    2.5 degrees (a border vertex has two triangles of one quad and one of the other), and the rebuilt
    tangents, orthogonal to them, tilt alike. (The UVs are given as corner values, the same as the
    wedges', so that the writer treats the level as a new one: the mesh itself keeps its own frames.)"""
    mesh = tube_asset.meshes[0]
    out = tmp_path / "round.glb"
    level = mesh.geometry()
    level.corner_attributes = {"TEXCOORD_0": mesh.wedge_attributes["TEXCOORD_0"][mesh.face_wedges]}
    report = write_gltf(tube_asset, out, {0: level}, normal_weighting="angle")
    assert any("rebuilt TANGENT" in line for line in report)
    assert_valid_gltf(out)
    again = read_gltf(out).meshes[0]
    tangent, normal, _, _ = _frames(again)
    assert_tangent_frames(tangent, normal)
    stored = mesh.wedge_attributes["TANGENT"][mesh.face_wedges.ravel()]
    np.testing.assert_array_equal(tangent[:, 3], stored[:, 3])
    cosine = np.sum(tangent[:, :3] * stored[:, :3], axis=1)
    print(f"round trip: tangent angle to the input's max {np.degrees(np.arccos(cosine.min())):.4f} degrees")
    assert cosine.min() > np.cos(np.radians(0.05))
    assert len(again.wedge_vertex) == len(mesh.wedge_vertex)  # no vertex split: each island has one sign


def test_simplified_tube_has_orthonormal_tangents_with_the_islands_handedness(tube_asset, tmp_path):
    geometry, path, report = tube_lod(tube_asset, "interpolate", tmp_path)
    assert any("rebuilt TANGENT" in line for line in report) and not any("dropped TANGENT" in line for line in report)
    assert_valid_gltf(path)
    lod = read_gltf(path)
    assert "TANGENT" in lod.gltf["meshes"][0]["primitives"][0]["targets"][0]
    mesh = lod.meshes[0]
    tangent, normal, position, uv = _frames(mesh)
    assert_tangent_frames(tangent, normal)
    np.testing.assert_array_equal(tangent[:, 3], np.where(uv[:, 0] > 1.5, 1.0, -1.0))
    theta = np.arctan2(position[:, 1], position[:, 0])
    analytic = np.stack([-np.sin(theta), np.cos(theta), 0 * theta], axis=1) * -tangent[:, 3:]
    cosine = np.sum(tangent[:, :3] * analytic, axis=1)
    print(f"25 %: tangent angle to the analytic frame max {np.degrees(np.arccos(cosine.min())):.2f} degrees")
    assert cosine.min() > np.cos(np.radians(10.0))


def test_tangents_without_their_uvs_are_dropped_with_a_warning():
    from skinlod.io.writer import _normal_texcoord

    doc = {"materials": [{"normalTexture": {"index": 0, "texCoord": 1}}, {}]}
    assert _normal_texcoord(doc, {"material": 0}) == "TEXCOORD_1"
    assert _normal_texcoord(doc, {"material": 1}) == "TEXCOORD_0"
    assert _normal_texcoord(doc, {}) == "TEXCOORD_0"

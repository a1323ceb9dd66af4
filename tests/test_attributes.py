"""Attribute- and seam-aware simplification (issue 5): seams stay seams, corners carry wedges of their
own sector, UVs do not swim; against the attribute-blind run (corner_groups=None).

Synthetic cases pin the rules; CesiumMan and the Fox (textured, third-party data) show them on real
UV layouts. UV distortion (skinlod.attributes.uv_distortion) is in UV units (the texture is 1 x 1):
per output corner, the distance from its UV to the input's UV at the nearest input surface point of
its chart.
"""
from __future__ import annotations

import numpy as np
import pytest

import skinlod
from skinlod.errors import InputError
from conftest import data_file


def seamed_grid(n: int = 16):
    """A flat n x n grid on [0,1]^2 (z = 0), one bone, with a UV seam down x = 0.5: the faces left of
    it label their corners 0, the faces right of it 1 (so the vertices on x = 0.5 have two wedges)."""
    xs = np.linspace(0.0, 1.0, n + 1)
    vertices = np.array([(x, y, 0.0) for y in xs for x in xs])
    faces, labels = [], []
    for r in range(n):
        for c in range(n):
            a = r * (n + 1) + c
            side = 0 if c < n // 2 else 1
            for tri in ((a, a + 1, a + n + 2), (a, a + n + 2, a + n + 1)):
                faces.append(tri)
                labels.append((side, side, side))
    faces, labels = np.array(faces), np.array(labels)
    n_v = len(vertices)
    joints, weights = np.zeros((n_v, 1), dtype=np.int64), np.ones((n_v, 1))
    poses = np.eye(4)[None, None].repeat(2, axis=0)
    poses[1, 0, :3, 3] = (0.0, 0.0, 0.1)  # a second pose (a translation) so that the run has poses
    return vertices, faces, joints, weights, poses, labels


def output_corner_sides(level, labels):
    """(m', 3) the input label (side) each output corner carries."""
    return labels.ravel()[level.corner_source]


def test_grid_seam_stays_on_its_line_and_its_ends_stay_put():
    v, f, j, w, poses, labels = seamed_grid(16)
    result = skinlod.simplify(v, f, j, w, poses, ratio=0.25, corner_groups=labels, relax_seams=False)
    level = result.final
    assert level.corner_source is not None and level.corner_source.shape == level.faces.shape
    sides = output_corner_sides(level, labels)
    # a vertex with corners of both sides is on the seam: it stays on x = 0.5
    per_vertex = np.zeros((len(level.vertices), 2), dtype=bool)
    np.logical_or.at(per_vertex, (level.faces.ravel(), sides.ravel()), True)
    on_seam = per_vertex.all(axis=1)
    assert on_seam.sum() >= 3
    assert np.allclose(level.vertices[on_seam, 0], 0.5, atol=1e-9)
    # the seam's ends (where it meets the open border: seam corners) did not move
    for end in ((0.5, 0.0, 0.0), (0.5, 1.0, 0.0)):
        assert np.min(np.linalg.norm(level.vertices - end, axis=1)) == 0.0
    # every corner carries a wedge of its own face's side, and of a vertex merged into it
    face_side = labels[level.source_face][:, 0]
    assert (sides == face_side[:, None]).all()
    merged_into = level.vertex_map[f.ravel()[level.corner_source]]
    assert (merged_into == level.faces).all()


def test_grid_square_border_is_kept():
    v, f, j, w, poses, labels = seamed_grid(16)
    level = skinlod.simplify(v, f, j, w, poses, ratio=0.1, corner_groups=labels).final
    x, y = level.vertices[:, 0], level.vertices[:, 1]
    # the four corners of the square are still there
    for corner in ((0, 0), (1, 0), (0, 1), (1, 1)):
        assert np.min(np.hypot(x - corner[0], y - corner[1])) < 1e-9
    # border vertices stay on the border
    edges = np.sort(np.concatenate([level.faces[:, [0, 1]], level.faces[:, [1, 2]], level.faces[:, [2, 0]]]), axis=1)
    unique, count = np.unique(edges, axis=0, return_counts=True)
    border = np.unique(unique[count == 1])
    off = np.minimum.reduce([np.abs(x[border]), np.abs(x[border] - 1), np.abs(y[border]), np.abs(y[border] - 1)])
    assert off.max() < 1e-9


def test_corner_groups_validation_and_blind_default():
    v, f, j, w, poses, labels = seamed_grid(4)
    with pytest.raises(InputError, match="corner_groups"):
        skinlod.simplify(v, f, j, w, poses, ratio=0.5, corner_groups=labels[:-1])
    with pytest.raises(InputError, match="corner_groups"):
        skinlod.simplify(v, f, j, w, poses, ratio=0.5, corner_groups=labels.astype(float) + 0.5)
    blind = skinlod.simplify(v, f, j, w, poses, ratio=0.5)
    assert blind.final.corner_source is None
    assert blind.stats["seam_edges"] == 0


# ------------------------------------------------------------------------------------------- real files

def _run(name: str, seams: bool, ratio: float = 0.25):
    from skinlod.io import read_gltf
    from skinlod.pipeline import simplify_asset

    asset = read_gltf(data_file(f"khronos/{name}.glb"))
    # The wedge each corner copies (the seam rules' work); interpolated values, which uv_distortion then
    # measures as 0 by construction, are compared in test_attribute_interpolation.py.
    run = simplify_asset(asset, [ratio], seams=seams, attributes="copy")
    lods = run.meshes[0]
    return asset, lods.mesh, lods.geometries[0], lods.result.levels[0]


# Measured (16 animation frames, 25 %): seams on / attribute-blind
#   CesiumMan: seam edges 162 / 84, twinned 100 % / 90 %; UV error mean 0.0014 / 0.0014, max 0.021 / 0.42
#   Fox:       seam edges  70 / 72, twinned 100 % / 22 %; UV error mean 0.0053 / 0.0072, max 0.036 / 0.055
UV_BOUNDS = {"CesiumMan": (0.0025, 0.04), "Fox": (0.008, 0.05)}  # (mean, max) in UV units, seams on


@pytest.fixture(scope="module", params=["CesiumMan", "Fox"])
def textured(request):
    name = request.param
    return name, _run(name, True), _run(name, False)


def test_seams_are_twinned_and_corners_in_their_own_chart(textured):
    from skinlod.attributes import seam_check

    name, (_, mesh, geometry, level), (_, _, blind_geometry, blind_level) = textured
    ours = seam_check(mesh, geometry, level.source_face)
    blind = seam_check(mesh, blind_geometry, blind_level.source_face)
    print(f"{name}: seam edges {ours.seam_edges} twinned {ours.twin_fraction:.3f}; "
          f"blind {blind.seam_edges} twinned {blind.twin_fraction:.3f}")
    assert ours.seam_edges > 0
    assert ours.twinned == ours.seam_edges, ours
    assert ours.foreign_corners == 0, ours
    assert blind.twin_fraction < 0.95, blind


def test_uv_distortion_is_bounded_and_below_the_blind_run(textured):
    from skinlod.attributes import uv_distortion

    name, (_, mesh, geometry, _), (_, _, blind_geometry, _) = textured
    ours, blind = uv_distortion(mesh, geometry), uv_distortion(mesh, blind_geometry)
    print(f"{name}: UV error mean {ours.mean:.4f} p95 {ours.p95:.4f} max {ours.max:.4f}; "
          f"blind mean {blind.mean:.4f} p95 {blind.p95:.4f} max {blind.max:.4f}")
    mean_bound, max_bound = UV_BOUNDS[name]
    assert ours.mean < mean_bound and ours.max < max_bound, ours
    assert ours.max < blind.max


def test_duplicated_glTF_vertices_are_one_wedge():
    """The Fox stores every corner as its own vertex: the corner groups see through the duplicates."""
    from skinlod.io import read_gltf
    from skinlod.pipeline import corner_groups, uv_charts

    mesh = read_gltf(data_file("khronos/Fox.glb")).meshes[0]
    groups = corner_groups(mesh)
    assert len(np.unique(mesh.face_wedges)) == 3 * len(mesh.faces)
    assert len(np.unique(groups)) < len(np.unique(mesh.face_wedges)) / 3
    charts = uv_charts(mesh, groups)
    assert charts.max() + 1 < 50  # a handful of UV islands, not one chart per face


def test_rules_relax_to_reach_a_target_and_say_so():
    """The Fox (576 triangles, 29 seam corners) cannot reach 10 % with its seam corners held: the
    rules are relaxed (corners released, then the seams) to reach it, and the report says where."""
    from skinlod.io import read_gltf
    from skinlod.pipeline import corner_groups
    from skinlod.poses import animation_frames

    asset = read_gltf(data_file("khronos/Fox.glb"))
    mesh = asset.meshes[0]
    poses = animation_frames(asset, mesh.skin_index, 16).matrices
    args = (mesh.vertices, mesh.faces, mesh.joints, mesh.weights, poses)
    groups = corner_groups(mesh)
    strict = skinlod.simplify(*args, ratio=0.1, corner_groups=groups, relax_seams=False)
    relaxed = skinlod.simplify(*args, ratio=0.1, corner_groups=groups)
    target = round(0.1 * len(mesh.faces))
    assert len(strict.faces) > 1.2 * target
    assert abs(len(relaxed.faces) - target) <= 1
    assert relaxed.stats["corners_released_at"] >= len(strict.faces)
    assert any("seam corners released" in line for line in relaxed.report)
    assert not any("released" in line or "dropped" in line for line in strict.report)
    # at 25 % nothing needs relaxing
    quarter = skinlod.simplify(*args, ratio=0.25, corner_groups=groups)
    assert quarter.stats["corners_released_at"] == 0 and quarter.stats["seams_released_at"] == 0

"""Attribute error in the collapse cost (issue 5): attribute quadrics per wedge in the rest pose
(Garland & Heckbert 1998, Hoppe 1999's memory-efficient form), summed per matching wedge group on
collapse; the cost is E(v*, alpha*) plus every merged wedge's attribute-quadric minimum at v*, and the
minimiser (each wedge's solved values) is returned per output corner.

Synthetic cases pin the algebra (one collapse against an independent numpy reference; a linear field
costs nothing and is solved exactly; wedges merge per group across a UV seam; zero weights change
nothing, bit for bit); a plane with a cubic UV field shows the cost at work; CesiumMan and the Fox
show the pipeline's "solved" attribute mode against the interpolated one.
"""
from __future__ import annotations

import numpy as np
import pytest

import skinlod
from skinlod.api import attribute_scales
from skinlod.errors import InputError


def plane_grid(n: int, tilt: bool = False):
    """An n x n grid of [0,1]^2 (z = 0, or a tilted plane), one bone, two poses (a translation)."""
    xs = np.linspace(0.0, 1.0, n + 1)
    v = np.array([(x, y, 0.0) for y in xs for x in xs])
    if tilt:
        v[:, 2] = 0.3 * v[:, 0] - 0.2 * v[:, 1]
    f = []
    for r in range(n):
        for c in range(n):
            a = r * (n + 1) + c
            f += [(a, a + 1, a + n + 2), (a, a + n + 2, a + n + 1)]
    f = np.array(f)
    j, w = np.zeros((len(v), 1), dtype=np.int64), np.ones((len(v), 1))
    poses = np.eye(4)[None, None].repeat(2, axis=0)
    poses[1, 0, :3, 3] = (0.0, 0.0, 0.1)
    return v, f, j, w, poses


def level_arrays(level) -> dict[str, bytes]:
    out = {}
    for name in ("vertices", "faces", "joints", "weights", "source_vertex", "source_face", "vertex_map",
                 "corner_source"):
        value = getattr(level, name)
        out[name] = None if value is None else (value.shape, value.tobytes())
    out["max_collapse_error"] = level.max_collapse_error
    return out


# ------------------------------------------------------------------------------------- the algebra

def face_models(points: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per face (k, 3 corners, 3) with corner values (k, 3, c): the gradient (k, c, 3) in the face's
    plane and offset (k, c) of the linear function through the three values (least norm, numpy)."""
    grads, offsets = [], []
    for p, s in zip(points, values):
        e = np.stack([p[1] - p[0], p[2] - p[0]])  # (2, 3)
        g = np.linalg.lstsq(e, (s[1:] - s[0]), rcond=None)[0].T  # (c, 3): min-norm = in the plane
        grads.append(g)
        offsets.append(s[0] - g @ p[0])
    return np.array(grads), np.array(offsets)


def test_one_collapse_costs_the_merged_wedge_quadric_minimum_at_the_kept_vertex():
    """A planar hexagon fan (the centre vertex and a locked ring): the only legal collapses put the
    centre onto a ring vertex b, where the geometric error is 0; so the cost is the attribute error
    of the merged wedge there: sum over the faces of both wedges of P x area x (model_f(b) - s*)^2,
    with s* the area-weighted mean of the models, after the channels are scaled as attribute_scales says."""
    angles = np.linspace(0, 2 * np.pi, 7)[:-1]
    v = np.concatenate([[[0.1, -0.05, 0.0]], np.stack([np.cos(angles), 0.8 * np.sin(angles), 0 * angles], 1)])
    f = np.array([(0, 1 + k, 1 + (k + 1) % 6) for k in range(6)])
    rng = np.random.default_rng(7)
    per_vertex = rng.uniform(0, 1, (7, 2))
    uv = per_vertex[f]
    j, w = np.zeros((7, 1), dtype=np.int64), np.ones((7, 1))
    poses = np.eye(4)[None, None].repeat(3, axis=0)
    poses[1:, 0, :3, 3] = [(0, 0, 0.2), (0.1, 0, 0)]
    locked = np.r_[False, np.ones(6, dtype=bool)]
    weights = np.array([0.7, 2.0])
    result = skinlod.simplify(v, f, j, w, poses, target_faces=4, corner_groups=np.zeros_like(f), corner_attributes=uv,
                              attribute_weights=weights, locked=locked, guard_slivers=False, check_flips=False)
    assert len(result.faces) == 4 and result.stats["attribute_channels"] == 2

    scales = attribute_scales(v, f, uv, weights)
    diagonal = np.linalg.norm(v.max(0) - v.min(0))
    np.testing.assert_allclose(scales, weights * diagonal)  # one unit for all channels: u and v alike
    g, d = face_models(v[f], uv * scales)
    area = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    face_weight = len(poses) * area
    costs, solved = [], []
    for b in range(1, 7):
        faces = list(range(6)) + [k for k in range(6) if b in f[k]]  # the centre's wedge + b's wedge
        model = np.einsum("kcx,x->kc", g[faces], v[b]) + d[faces]      # (faces, c) models at b
        wk = face_weight[faces][:, None]
        best = (wk * model).sum(0) / wk.sum()
        costs.append(float((wk * (model - best) ** 2).sum()))
        solved.append(best / scales)
    b = int(np.argmin(costs))
    np.testing.assert_allclose(result.final.max_collapse_error, costs[b], rtol=1e-9)
    # the kept vertex, and every corner there has the merged wedge's solved values
    level = result.final
    at_b = np.argmin(np.linalg.norm(level.vertices - v[1 + b], axis=1))
    np.testing.assert_allclose(level.corner_attributes[level.faces == at_b], np.repeat([solved[b]], 4, 0), rtol=1e-9)
    # the other corners are untouched wedges: their own values
    others = level.faces != at_b
    np.testing.assert_allclose(level.corner_attributes[others], per_vertex[level.source_vertex[level.faces[others]]],
                               atol=1e-12)


def test_a_linear_field_costs_nothing_and_is_solved_exactly():
    """On a (tilted) plane, UVs affine in the position: every face carries the same linear model, so
    no collapse has attribute error, and the solved values are the field at the output vertices."""
    v, f, j, w, poses = plane_grid(12, tilt=True)
    field = lambda p: np.stack([0.2 + 0.5 * p[..., 0] - 0.1 * p[..., 1], 0.3 * p[..., 1] + 0.05 * p[..., 2]], -1)
    uv = field(v)[f]
    result = skinlod.simplify(v, f, j, w, poses, levels=[0.5, 0.1], corner_groups=np.zeros_like(f), corner_attributes=uv,
                              attribute_weights=5.0)
    for level in result.levels:
        np.testing.assert_allclose(level.corner_attributes, field(level.vertices)[level.faces], atol=1e-9)
        assert level.max_collapse_error < 1e-12


def test_wedges_merge_per_group_across_a_uv_seam():
    """Two charts on a plane, each with a linear UV field, 3 apart at the seam x = 0.5: with the seam's
    corner groups every merged wedge stays on its own side (no attribute error, each side's field
    solved exactly); labelled as ONE group, the vertices on the seam mix both sides: they cost, and
    stay until nothing else is left (at 5 %)."""
    v, f, j, w, poses = plane_grid(16)
    right = (v[f].mean(axis=1)[:, 0] > 0.5)
    groups = np.repeat(right[:, None], 3, axis=1).astype(np.int64)
    field = lambda p, side: np.stack([p[..., 0] + 3.0 * side, 0.5 * p[..., 1]], -1)
    uv = field(v[f], right[:, None])
    seamed = skinlod.simplify(v, f, j, w, poses, ratio=0.05, corner_groups=groups, corner_attributes=uv,
                              attribute_weights=1.0, relax_seams=False)
    level = seamed.final
    assert level.max_collapse_error < 1e-12
    side = right[level.source_face][:, None]
    np.testing.assert_allclose(level.corner_attributes, field(level.vertices[level.faces], side), atol=1e-9)
    mixed = skinlod.simplify(v, f, j, w, poses, levels=[0.1, 0.05], corner_groups=np.zeros_like(f),
                             corner_attributes=uv, attribute_weights=1.0, relax_seams=False)
    assert mixed.levels[0].max_collapse_error < 1e-12  # free collapses only (round-off), the seam line's 17 vertices untouched so far
    assert (np.abs(mixed.levels[0].vertices[:, 0] - 0.5) < 1e-12).sum() == 17
    assert mixed.final.max_collapse_error > 1e-3


def test_priced_seams_are_crossed_only_where_the_attributes_allow():
    """Priced seams (``wall_groups``): the same two charts. A seam whose UVs jump by 3 is kept while
    anything cheaper is left (at 10 % no collapse has cost anything and the seam line is still there),
    like the hard rule; a seam whose UVs are continuous (labels only) and whose line is not held
    (seam_weight 0) costs nothing to move, so fewer vertices stay on it than under the hard rule (which
    keeps every seam vertex on the line). Walls equal to
    the corner groups (nothing priced) are the hard rule bit for bit."""
    v, f, j, w, poses = plane_grid(16)
    right = (v[f].mean(axis=1)[:, 0] > 0.5)
    groups = np.repeat(right[:, None], 3, axis=1).astype(np.int64)
    no_walls = np.zeros_like(f)
    jump = np.stack([v[f][..., 0] + 3.0 * right[:, None], 0.5 * v[f][..., 1]], -1)
    priced = skinlod.simplify(v, f, j, w, poses, levels=[0.1], corner_groups=groups, corner_attributes=jump,
                              attribute_weights=1.0, relax_seams=False, wall_groups=no_walls)
    assert priced.final.max_collapse_error < 1e-12
    assert (np.abs(priced.final.vertices[:, 0] - 0.5) < 1e-12).sum() >= 2
    continuous = np.stack([v[f][..., 0], 0.5 * v[f][..., 1]], -1)
    on_line = lambda level: int((np.abs(level.vertices[:, 0] - 0.5) < 1e-9).sum())  # noqa: E731
    options = dict(ratio=0.1, corner_groups=groups, corner_attributes=continuous, attribute_weights=1.0,
                   relax_seams=False, seam_weight=0.0)
    hard = skinlod.simplify(v, f, j, w, poses, **options)
    free = skinlod.simplify(v, f, j, w, poses, wall_groups=no_walls, **options)
    assert abs(free.final.n_faces - hard.final.n_faces) <= 2
    assert on_line(free.final) < on_line(hard.final)
    walls = skinlod.simplify(v, f, j, w, poses, ratio=0.05, corner_groups=groups, corner_attributes=jump,
                             attribute_weights=1.0, relax_seams=False, wall_groups=groups)
    strict = skinlod.simplify(v, f, j, w, poses, ratio=0.05, corner_groups=groups, corner_attributes=jump,
                              attribute_weights=1.0, relax_seams=False)
    assert level_arrays(walls.final) == level_arrays(strict.final)
    with pytest.raises(InputError, match="wall_groups need corner_groups"):
        skinlod.simplify(v, f, j, w, poses, ratio=0.5, wall_groups=groups)


def test_no_or_zero_weight_attributes_give_bit_identical_levels():
    """None, all-zero weights, or only constant channels: the run is the attribute-blind one, bit for bit."""
    v, f, j, w, poses = plane_grid(14)
    v[:, 2] = 0.2 * np.sin(3 * v[:, 0]) * np.cos(2 * v[:, 1])  # curved: the geometric costs differ
    groups = (v[f].mean(axis=1)[:, :1] > 0.5).repeat(3, axis=1).astype(np.int64)
    rng = np.random.default_rng(1)
    uv = rng.uniform(0, 1, (len(f), 3, 2))
    reference = skinlod.simplify(v, f, j, w, poses, levels=[0.5, 0.2, 0.1], corner_groups=groups)
    for options in ({"corner_attributes": uv, "attribute_weights": 0.0},
                    {"corner_attributes": uv, "attribute_weights": [0.0, 0.0]},
                    {"corner_attributes": np.full((len(f), 3, 2), 0.25), "attribute_weights": 1.0}):
        other = skinlod.simplify(v, f, j, w, poses, levels=[0.5, 0.2, 0.1], corner_groups=groups, **options)
        assert other.stats["attribute_channels"] == 0
        for a, b in zip(reference.levels, other.levels):
            assert level_arrays(a) == level_arrays(b)
            assert b.corner_attributes is None
    # a weighted run does differ
    weighted = skinlod.simplify(v, f, j, w, poses, levels=[0.5, 0.2, 0.1], corner_groups=groups, corner_attributes=uv)
    assert weighted.stats["attribute_channels"] == 2
    assert level_arrays(weighted.final) != level_arrays(reference.final)


def test_the_cost_follows_a_cubic_uv_field_on_a_plane():
    """Flat: the geometric cost is 0 everywhere, so without attributes the collapse order ignores the
    texture. u = x^3, v = y^3: with the attribute cost, the UVs linearly interpolated inside the
    output triangles (exact values at the corners) are much closer to the field."""
    v, f, j, w, poses = plane_grid(24)
    field = lambda p: np.stack([p[..., 0] ** 3, p[..., 1] ** 3], -1)
    uv = field(v)[f]
    samples = np.random.default_rng(0).dirichlet(np.ones(3), 64)

    def interior_error(level):
        points = np.einsum("sk,fkd->fsd", samples, level.vertices[level.faces])
        values = np.einsum("sk,fkd->fsd", samples, field(level.vertices)[level.faces])
        return float(np.linalg.norm(values - field(points), axis=-1).mean())

    groups = np.zeros_like(f)
    blind = skinlod.simplify(v, f, j, w, poses, ratio=0.1, corner_groups=groups)
    aware = skinlod.simplify(v, f, j, w, poses, ratio=0.1, corner_groups=groups, corner_attributes=uv,
                             attribute_weights=1.0)
    assert abs(len(aware.faces) - len(blind.faces)) <= 2
    assert blind.final.max_collapse_error == 0.0 and aware.final.max_collapse_error > 0.0
    e_blind, e_aware = interior_error(blind.final), interior_error(aware.final)
    print(f"interior UV error: attribute-blind {e_blind:.5f}, with attribute cost {e_aware:.5f}")
    assert e_aware < 0.8 * e_blind
    # the position step may use the attributes (default) or not; both cost them
    still = skinlod.simplify(v, f, j, w, poses, ratio=0.1, corner_groups=groups, corner_attributes=uv,
                             attribute_weights=1.0, attributes_move_position=False)
    assert interior_error(still.final) < 0.8 * e_blind


def test_importance_scales_the_attribute_cost_too():
    v, f, j, w, poses = plane_grid(8)
    uv = np.stack([v[:, 0] ** 3, v[:, 1] ** 2], -1)[f]
    free = skinlod.simplify(v, f, j, w, poses, ratio=0.3, corner_groups=np.zeros_like(f), corner_attributes=uv,
                            vertex_importance=np.zeros(len(v)))
    assert free.final.max_collapse_error == 0.0


def test_attribute_inputs_are_checked():
    v, f, j, w, poses = plane_grid(4)
    groups = np.zeros_like(f)
    uv = np.zeros((len(f), 3, 2)) + np.arange(2)
    with pytest.raises(InputError, match="corner_groups"):
        skinlod.simplify(v, f, j, w, poses, ratio=0.5, corner_attributes=uv)
    with pytest.raises(InputError, match="corner_attributes"):
        skinlod.simplify(v, f, j, w, poses, ratio=0.5, corner_groups=groups, corner_attributes=uv[:-1])
    with pytest.raises(InputError, match="infinite"):
        bad = uv.copy()
        bad[0, 0, 0] = np.inf
        skinlod.simplify(v, f, j, w, poses, ratio=0.5, corner_groups=groups, corner_attributes=bad)
    for weights in (-1.0, [1.0], [1.0, np.nan], "x"):
        with pytest.raises(InputError, match="attribute_weights"):
            skinlod.simplify(v, f, j, w, poses, ratio=0.5, corner_groups=groups, corner_attributes=uv,
                             attribute_weights=weights)
    # (m, 3) is one channel; NaN is "no value" (that face adds nothing for that channel)
    one = skinlod.simplify(v, f, j, w, poses, ratio=0.5, corner_groups=groups, corner_attributes=v[f][:, :, 0] ** 2)
    assert one.final.corner_attributes.shape == one.final.faces.shape + (1,)
    holes = v[f][:, :, :2] ** 2
    holes[:4, :, 1] = np.nan
    partial = skinlod.simplify(v, f, j, w, poses, ratio=0.5, corner_groups=groups, corner_attributes=holes)
    assert partial.stats["attribute_channels"] == 2 and np.isfinite(partial.final.corner_attributes[:, :, 0]).all()


# ------------------------------------------------------------------------------------------ pipeline

def test_attribute_cost_inputs_take_texcoord_and_colour(tmp_path):
    from test_attribute_interpolation import tube

    from skinlod.io import read_gltf
    from skinlod.pipeline import ATTRIBUTE_COST_WEIGHTS, attribute_cost_inputs

    mesh = read_gltf(tube(tmp_path / "tube.glb")).meshes[0]
    values, weights, layout = attribute_cost_inputs(mesh, {"MORPH": 0})
    assert layout == [("TEXCOORD_0", 2), ("COLOR_0", 4)]
    assert values.shape == (len(mesh.faces), 3, 6)
    np.testing.assert_array_equal(values[:, :, :2], mesh.wedge_attributes["TEXCOORD_0"][mesh.face_wedges])
    np.testing.assert_array_equal(weights, [ATTRIBUTE_COST_WEIGHTS["TEXCOORD_0"]] * 2 + [ATTRIBUTE_COST_WEIGHTS["COLOR_0"]] * 4)
    _, weights, layout = attribute_cost_inputs(mesh, {"COLOR_0": 2.0, "MORPH": 0})
    assert layout[1] == ("COLOR_0", 4) and weights[-1] == 2.0
    _, _, layout = attribute_cost_inputs(mesh, {"COLOR_0": 0, "MORPH": 0})
    assert layout == [("TEXCOORD_0", 2)]
    assert attribute_cost_inputs(mesh, 0.0) is None
    with pytest.raises(InputError, match="TANGENT"):
        attribute_cost_inputs(mesh, {"TANGENT": 1.0})
    with pytest.raises(InputError, match="TEXCOORD_0"):
        attribute_cost_inputs(mesh, {"TEXCOORD_0": -1.0})


def test_solved_mode_on_the_tube_gives_the_linear_fields_and_consistent_seams(tmp_path):
    """The tube's COLOR_0 and v = z / 2 are linear in z on its vertical faces, so every face carries
    the same linear model and the solved values are the fields at the written vertices; constant
    channels (colour G and A) keep their interpolated values; corners of one vertex and group agree."""
    from mesh_checks import assert_valid_gltf
    from test_attribute_interpolation import tube, tube_fields

    from skinlod.io import read_gltf, write_gltf
    from skinlod.pipeline import corner_groups, simplify_asset

    asset = read_gltf(tube(tmp_path / "tube.glb"))
    mesh = asset.meshes[0]
    # the tube's material reads no texture: its UVs count only when kept; hard seams keep every wedge solved
    run = simplify_asset(asset, [0.25], attributes="solved", keep_seams=["TEXCOORD_0"], hard_seams=True)
    lods = run.meshes[0]
    level, geometry = lods.result.levels[0], lods.geometries[0]
    assert lods.result.stats["attribute_channels"] == 4  # u, v, colour R and B
    z = geometry.vertices[geometry.faces.ravel(), 2]
    np.testing.assert_allclose(geometry.corner_attributes["COLOR_0"].reshape(-1, 4), tube_fields(z)["COLOR_0"], atol=1e-6)
    np.testing.assert_allclose(geometry.corner_attributes["TEXCOORD_0"].reshape(-1, 2)[:, 1], z / 2, atol=1e-6)
    assert np.isfinite(level.corner_attributes[:, :, [0, 1, 2, 4]]).all()
    assert np.isnan(level.corner_attributes[:, :, [3, 5]]).all()
    groups = corner_groups(mesh)
    wedge_group = np.full(len(mesh.wedge_vertex), -1)
    wedge_group[mesh.face_wedges.ravel()] = groups.ravel()
    key = np.stack([geometry.faces.ravel(), wedge_group[geometry.face_wedges.ravel()]], axis=1)
    _, inverse = np.unique(key, axis=0, return_inverse=True)
    uv = geometry.corner_attributes["TEXCOORD_0"].reshape(-1, 2)
    first = np.zeros(inverse.max() + 1, dtype=int)
    first[inverse.ravel()] = np.arange(len(key))
    assert np.array_equal(uv, uv[first[inverse.ravel()]])
    path = tmp_path / "tube_solved.glb"
    write_gltf(asset, path, run.replacements())
    assert_valid_gltf(path)


def test_pipeline_attribute_weight_zero_is_the_geometric_run_bit_for_bit():
    from conftest import data_file

    from skinlod.io import read_gltf
    from skinlod.pipeline import simplify_asset

    asset = read_gltf(data_file("khronos/Fox.glb"))
    # Without the refit: its UV fit (the default attributes' last step) is no attribute weight.
    default = simplify_asset(asset, [0.25, 0.1], attributes="interpolate", refit=False)
    assert default.meshes[0].result.stats["attribute_channels"] == 0  # off with interpolated values
    for options in ({"attribute_weights": 0.0}, {"attributes": "solved", "attribute_weights": 0.0}):
        other = simplify_asset(asset, [0.25, 0.1], refit=False, **options)
        for a, b in zip(default.meshes[0].result.levels, other.meshes[0].result.levels):
            assert level_arrays(a) == level_arrays(b)
        for a, b in zip(default.meshes[0].geometries, other.meshes[0].geometries):
            for name in a.corner_attributes:
                assert a.corner_attributes[name].tobytes() == b.corner_attributes[name].tobytes()
    solved = simplify_asset(asset, [0.25], attributes="solved")
    assert solved.meshes[0].result.stats["attribute_channels"] == 2
    with pytest.raises(InputError, match="seams"):
        simplify_asset(asset, [0.25], attributes="solved", seams=False)


# Measured (rest pose, 30 % and 70 % of clip 0; mean |diff| in 8-bit levels, 320 px), interpolated with
# the geometric cost (the default) -> solved with weight 0.1:
#   CesiumMan 25 %: 1.24, 2.07, 1.72 -> 0.80, 1.62, 1.37;  10 %: 4.64, 7.51, 7.82 -> 3.12, 5.99, 6.53
#   Fox       25 %: 2.04, 2.48, 2.57 -> 2.23, 2.52, 2.79;  10 %: 4.93, 7.73, 5.75 -> 4.73, 5.41, 4.49
#   (on main with issue 28's sliver guard, which gives way outside ties)
# UV distortion of the solved values (uv_distortion: at the corners, where interpolation is exact by
# construction): CesiumMan 25 % mean 0.0003 max 0.006, 10 % 0.0012 / 0.011; Fox 25 % 0.0021 / 0.010,
# 10 % 0.0048 / 0.026.
# Bounds: 1.5x each measured solved value (25 %, 10 %; rest, 30 %, 70 %), and the solved mean under 0.95x
# the interpolated one (a baseline run in the same test).
SOLVED_RENDER_MEASURED = {"CesiumMan": ((0.80, 1.62, 1.37), (3.12, 5.99, 6.53)),
                          "Fox": ((2.23, 2.52, 2.79), (4.73, 5.41, 4.49))}
SOLVED_UV_BOUND = {"CesiumMan": (0.002, 0.02), "Fox": (0.008, 0.05)}  # (mean, max) at 25 % and 10 %


@pytest.fixture(scope="module", params=["CesiumMan", "Fox"])
def solved_renders(request, tmp_path_factory):
    from conftest import data_file

    from skinlod.io import read_gltf, write_gltf
    from skinlod.pipeline import simplify_asset
    from skinlod.render import reference_views

    name = request.param
    asset = read_gltf(data_file(f"khronos/{name}.glb"))
    mesh = asset.meshes[0]
    views = reference_views(asset, mesh)
    folder = tmp_path_factory.mktemp(f"solved_{name}")
    out = {}
    for mode in ("interpolate", "solved"):
        # solved against interpolated values, with the seams as walls (priced seams let collapses cross
        # them on purpose, so seams no longer twin; bench/defaults.py measures their texture instead)
        run = simplify_asset(asset, [0.25, 0.1], attributes=mode, hard_seams=True)
        out[mode] = {"run": run, "renders": []}
        for i, ratio in enumerate((0.25, 0.1)):
            path = folder / f"{mode}_{ratio}.glb"
            write_gltf(asset, path, {mesh.mesh_index: run.meshes[0].geometries[i]})
            lod = read_gltf(path)
            lod_mesh = lod.meshes[0]
            out[mode]["renders"].append(views.compare(lod, lod_mesh))
            if ratio == 0.25:
                out[mode]["path"] = path
    return name, mesh, out


def test_solved_attributes_render_closer_than_interpolated_ones(solved_renders):
    name, _, out = solved_renders
    for mode in ("interpolate", "solved"):
        print(f"{name} {mode}: " + "; ".join(", ".join(f"{d['mean_abs_diff']:.2f}" for d in frames)
                                             for frames in out[mode]["renders"]))
    # The silhouette at 10 % (58 triangles on the Fox) moves with any change of the collapse order:
    # measured 0.73-0.76 on the Fox's frames since the sliver guard gives way to the error outside ties.
    for measured, iou, frames in zip(SOLVED_RENDER_MEASURED[name], (0.75, 0.7), out["solved"]["renders"], strict=True):
        for diff, value in zip(frames, measured, strict=True):
            assert diff["mean_abs_diff"] <= 1.5 * value and diff["silhouette_iou"] > iou, (diff, value)
    mean = {mode: np.mean([d["mean_abs_diff"] for frames in out[mode]["renders"] for d in frames]) for mode in out}
    assert mean["solved"] < 0.95 * mean["interpolate"], mean


def test_solved_attributes_keep_the_seams_and_stay_near_the_surface_values(solved_renders):
    from mesh_checks import assert_valid_gltf

    from skinlod.attributes import seam_check, uv_distortion

    name, mesh, out = solved_renders
    run = out["solved"]["run"]
    mean_bound, max_bound = SOLVED_UV_BOUND[name]
    for level, geometry in zip(run.meshes[0].result.levels, run.meshes[0].geometries):
        uv = uv_distortion(mesh, geometry)
        print(f"{name} {len(geometry.faces)} triangles: solved UV distortion mean {uv.mean:.5f} max {uv.max:.5f}")
        assert uv.mean < mean_bound and uv.max < max_bound, uv
    level, geometry = run.meshes[0].result.levels[0], run.meshes[0].geometries[0]
    seams = seam_check(mesh, geometry, level.source_face)
    assert seams.twinned == seams.seam_edges and seams.foreign_corners == 0, seams
    assert_valid_gltf(out["solved"]["path"])


@pytest.mark.parametrize("options", [{"method": "static"}, {"method": "decoro"}, {"host": "openmesh"},
                                     {"keep_borders": False}], ids=["static", "decoro", "openmesh-host", "free-borders"])
def test_every_method_and_host_takes_the_attribute_cost(options):
    v, f, j, w, poses = plane_grid(16)
    uv = np.stack([v[:, 0] ** 3, v[:, 1] ** 3], -1)[f]
    groups = np.zeros_like(f)
    blind = skinlod.simplify(v, f, j, w, poses, ratio=0.1, corner_groups=groups, **options)
    aware = skinlod.simplify(v, f, j, w, poses, ratio=0.1, corner_groups=groups, corner_attributes=uv,
                             attribute_weights=1.0, **options)
    assert blind.final.max_collapse_error < 1e-12 < 1e-9 < aware.final.max_collapse_error  # flat: round-off alone
    assert np.isfinite(aware.final.corner_attributes).all()


def test_morph_targets_enter_the_cost_as_length_channels_worth_w_example_poses(tmp_path):
    """MORPH: the tube's one target (dz = 0.1 z) gives 3 channels whose scale in the core is
    sqrt(w / poses) whatever the size of the deltas, so a target at weight w counts like w poses."""
    from test_attribute_interpolation import tube

    from skinlod.api import attribute_scales
    from skinlod.io import read_gltf
    from skinlod.pipeline import attribute_cost_inputs

    mesh = read_gltf(tube(tmp_path / "tube.glb")).meshes[0]
    for w, poses in ((1.0, 16), (4.0, 1), (0.25, 4)):
        values, weights, layout = attribute_cost_inputs(mesh, {"TEXCOORD_0": 0, "COLOR_0": 0, "MORPH": w}, poses)
        assert layout == [("MORPH", 3)]
        np.testing.assert_allclose(values, mesh.morph_targets[0]["POSITION"][mesh.face_wedges])
        scales = attribute_scales(mesh.vertices, mesh.faces, values, weights)
        # dx and dy are zero on the tube (constant channels are left out); dz takes exactly sqrt(w / poses)
        np.testing.assert_allclose(scales, [0.0, 0.0, np.sqrt(w / poses)], rtol=1e-12)
    assert attribute_cost_inputs(mesh, {"TEXCOORD_0": 0, "COLOR_0": 0, "MORPH": 0}) is None
    # a plain number weighs the UVs and colours only: morph targets are weighed by name
    assert [name for name, _ in attribute_cost_inputs(mesh, 1.0)[2]] == ["TEXCOORD_0", "COLOR_0"]


def test_morph_cost_changes_the_robot_head_only_when_asked():
    """RobotExpressive's head has 3 morph targets: the default leaves them out of the cost (bench/
    attributes.py: no gain measured); MORPH=1 puts 9 channels in and changes the collapses."""
    from conftest import data_file

    from skinlod.io import read_gltf
    from skinlod.pipeline import simplify_asset

    asset = read_gltf(data_file("threejs/RobotExpressive.glb"))
    default = simplify_asset(asset, [0.5], attributes="interpolate")
    morph = simplify_asset(asset, [0.5], attributes="interpolate", attribute_weights={"MORPH": 1.0})
    head = [i for i, m in enumerate(default.meshes) if m.mesh.morph_targets]
    assert head
    for i in head:
        assert default.meshes[i].result.stats["attribute_channels"] == 0
        assert morph.meshes[i].result.stats["attribute_channels"] == 9
        a, b = default.meshes[i].result.levels[0], morph.meshes[i].result.levels[0]
        assert a.vertices.shape != b.vertices.shape or not np.array_equal(a.vertices, b.vertices)
    # Meshes without targets keep their costs: given the same triangle target they give the same level.
    # (The file's budget is split by the meshes' collapse costs, so the head's new costs may move a
    # few triangles of the shared budget between meshes: those are compared by their targets only.)
    same_target = 0
    for i, (a, b) in enumerate(zip(default.meshes, morph.meshes)):
        if i not in head:
            assert a.result.stats["attribute_channels"] == b.result.stats["attribute_channels"]
            if a.targets == b.targets:
                same_target += 1
                assert np.array_equal(a.result.levels[0].vertices, b.result.levels[0].vertices), a.mesh.name
            else:
                assert abs(a.targets[0] - b.targets[0]) <= 0.02 * a.targets[0], (a.mesh.name, a.targets, b.targets)
    assert same_target >= (len(default.meshes) - len(head)) // 2


def test_attribute_units_are_isotropic_and_offsets_and_noise_do_not_matter():
    """The review's cases: (1) a chart with v spanning a tenth of u's range gets the same scale for u
    and v; (2) float32 noise on an otherwise constant channel costs ~nothing (it did decide collapses
    when each channel was scaled to its own range); (3) UVs offset by 1e4 cost the same (the channels
    are centred before the core's quadrics) and solve to the same values."""
    from skinlod.api import attribute_scales

    v, f, j, w, poses = plane_grid(12)
    field = v[:, 0] ** 3 + v[:, 1] ** 3
    uv = np.stack([field, 0.1 * field], -1)[f]
    scales = attribute_scales(v, f, uv, 1.0)
    assert scales[0] == scales[1] > 0
    groups = np.zeros_like(f)
    run = dict(ratio=0.05, corner_groups=groups, attribute_weights=1.0)
    base = skinlod.simplify(v, f, j, w, poses, corner_attributes=uv[:, :, :1], **run)
    assert base.final.max_collapse_error > 1e-8
    noise = 1.0 - np.float32(6e-8) * (np.arange(f.size).reshape(f.shape)[..., None] % 2)
    with_noise = skinlod.simplify(v, f, j, w, poses, corner_attributes=np.concatenate([uv[:, :, :1], noise], axis=2), **run)
    assert with_noise.final.max_collapse_error == pytest.approx(base.final.max_collapse_error, rel=1e-6, abs=0)
    plain = skinlod.simplify(v, f, j, w, poses, corner_attributes=uv, **run)
    shifted = skinlod.simplify(v, f, j, w, poses, corner_attributes=uv + 1e4, **run)
    assert shifted.final.max_collapse_error == pytest.approx(plain.final.max_collapse_error, rel=1e-6, abs=0)
    if np.array_equal(shifted.final.faces, plain.final.faces):
        np.testing.assert_allclose(shifted.final.corner_attributes - 1e4, plain.final.corner_attributes, atol=1e-7)


def test_an_infinite_uv_is_refused_in_one_line_naming_the_attribute():
    from dataclasses import replace

    from conftest import data_file

    from skinlod.io import read_gltf
    from skinlod.pipeline import simplify_asset

    asset = read_gltf(data_file("khronos/Fox.glb"))
    mesh = asset.meshes[0]
    uv = mesh.wedge_attributes["TEXCOORD_0"].copy()
    uv[3, 0] = np.inf
    asset.meshes[0] = replace(mesh, wedge_attributes={**mesh.wedge_attributes, "TEXCOORD_0": uv})
    with pytest.raises(InputError, match=r"^fox1: TEXCOORD_0 has infinite values$"):
        simplify_asset(asset, [0.25])

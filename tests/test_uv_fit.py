"""The levels' UVs fitted to where the input's texture lands on them (skinlod.pipeline.uv_fit): part of
the default attributes with the refit on; an explicit ``attributes=`` mode keeps its own values."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from conftest import data_file
from skinlod import _core
from skinlod.io import read_gltf
from skinlod.pipeline import corner_groups, simplify_asset, uv_charts
from skinlod.pipeline.uv_fit import fit_corner_uvs


def texture_misses(mesh, geometry, samples: int = 40_000) -> np.ndarray:
    """UV distance between the input's UV at area samples of its rest surface and the level's UV at
    their closest points on the level (mesh space), per sample."""
    tri = mesh.vertices[mesh.faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    rng = np.random.default_rng(3)
    face = rng.choice(len(tri), size=samples, p=area / area.sum())
    r1, r2 = np.sqrt(rng.random(samples)), rng.random(samples)
    bary = np.stack([1 - r1, r1 * (1 - r2), r1 * r2], axis=1)
    points = np.einsum("sk,skd->sd", bary, tri[face])
    uv = mesh.wedge_attributes["TEXCOORD_0"][:, :2]
    want = np.einsum("sk,skd->sd", bary, uv[mesh.face_wedges[face]])
    _, hit, hit_bary = _core.closest_points(geometry.vertices, geometry.faces.astype(np.int64), points)
    got = np.einsum("sk,skd->sd", hit_bary, geometry.corner_attributes["TEXCOORD_0"][hit][:, :, :2])
    return np.linalg.norm(got - want, axis=1)


@pytest.fixture(scope="module", params=["CesiumMan", "Fox"])
def fitted_and_solved(request):
    asset = read_gltf(data_file(f"khronos/{request.param}.glb"))
    fitted = simplify_asset(asset, [0.25, 0.1])  # the defaults: solved attributes, then the UV fit
    solved = simplify_asset(asset, [0.25, 0.1], attributes="solved")  # asked for: no fit
    return request.param, asset.meshes[0], fitted.meshes[0], solved.meshes[0]


def test_fitted_uvs_land_the_texture_closer_than_the_solved_ones(fitted_and_solved):
    name, mesh, fitted, solved = fitted_and_solved
    for f, s in zip(fitted.geometries, solved.geometries):
        np.testing.assert_array_equal(f.vertices, s.vertices)  # the same level: only its UVs differ
        a, b = texture_misses(mesh, f), texture_misses(mesh, s)
        near = 4.0 / 1024  # 4 texels of a 1024 texture
        print(f"{name} {len(f.faces)} triangles: UV miss median {np.median(a):.5f} vs {np.median(b):.5f}, "
              f"mean {a.mean():.5f} vs {b.mean():.5f}, within 4 texels {np.mean(a < near):.3f} vs {np.mean(b < near):.3f}")
        assert np.median(a) < 0.8 * np.median(b)
        assert a.mean() < b.mean() and np.mean(a < near) >= np.mean(b < near)


def test_fitted_uvs_keep_the_seams_closed_and_stay_on_their_charts(fitted_and_solved):
    _, mesh, fitted, solved = fitted_and_solved
    charts = uv_charts(mesh, corner_groups(mesh))
    table = mesh.wedge_attributes["TEXCOORD_0"][:, :2]
    for level, geometry, unfitted in zip(fitted.result.levels, fitted.geometries, solved.geometries):
        uv = geometry.corner_attributes["TEXCOORD_0"][:, :, :2].reshape(-1, 2)
        assert np.isfinite(uv).all()
        # Corners of one vertex with one input wedge: one value (the writer makes one glTF vertex of them).
        key = geometry.faces.ravel().astype(np.int64) * len(table) + geometry.face_wedges.ravel()
        order = np.argsort(key, kind="stable")
        same = key[order][1:] == key[order][:-1]
        np.testing.assert_array_equal(uv[order][1:][same], uv[order][:-1][same])
        # Corners of one vertex that had one value keep one value: no crack where the UVs were continuous
        # (across a crease that splits the charts, or input vertices merged into one).
        before = unfitted.corner_attributes["TEXCOORD_0"][:, :, :2].reshape(-1, 2)
        rows = np.column_stack([geometry.faces.ravel(), np.ascontiguousarray(before).view(np.int64)])
        _, group = np.unique(rows, axis=0, return_inverse=True)
        order = np.argsort(group.ravel(), kind="stable")
        same = group.ravel()[order][1:] == group.ravel()[order][:-1]
        np.testing.assert_array_equal(uv[order][1:][same], uv[order][:-1][same])
        # Inside the box of its chart's UVs in the input.
        chart = np.repeat(charts[level.source_face], 3)
        for c in np.unique(chart):
            box = table[mesh.face_wedges[charts == c]].reshape(-1, 2)
            mine = uv[chart == c]
            assert (mine >= box.min(axis=0) - 1e-12).all() and (mine <= box.max(axis=0) + 1e-12).all()


def test_the_fit_is_the_same_in_any_unit_of_the_file(fitted_and_solved):
    _, mesh, _, solved = fitted_and_solved
    groups = corner_groups(mesh)
    charts = uv_charts(mesh, groups)
    level, geometry = solved.result.levels[-1], solved.geometries[-1]
    given = {"TEXCOORD_0": geometry.corner_attributes["TEXCOORD_0"]}
    base = fit_corner_uvs(mesh, level.vertices, level.faces, level.source_face, geometry.face_wedges, charts,
                          groups, given)["TEXCOORD_0"]
    assert not np.allclose(base, given["TEXCOORD_0"])  # it does change them
    for scale in (1e-3, 1e3):
        scaled = fit_corner_uvs(replace(mesh, vertices=mesh.vertices * scale), level.vertices * scale, level.faces,
                                level.source_face, geometry.face_wedges, charts, groups, given)["TEXCOORD_0"]
        np.testing.assert_allclose(scaled, base, rtol=0, atol=1e-6)


def test_an_asked_for_mode_and_no_refit_keep_their_own_values():
    asset = read_gltf(data_file("khronos/CesiumMan.glb"))
    no_refit = simplify_asset(asset, [0.1], refit=False).meshes[0].geometries[0]
    solved = simplify_asset(asset, [0.1], refit=False, attributes="solved").meshes[0].geometries[0]
    np.testing.assert_array_equal(no_refit.corner_attributes["TEXCOORD_0"], solved.corner_attributes["TEXCOORD_0"])


def test_a_missing_uv_leaves_the_fit_on_and_its_corners_missing(fitted_and_solved):
    """NaN UVs in the input: their samples are left out, the rest is fitted; a vertex given NaN stays NaN."""
    _, mesh, _, solved = fitted_and_solved
    uv = mesh.wedge_attributes["TEXCOORD_0"].copy()
    uv[::50] = np.nan
    broken = replace(mesh, wedge_attributes={**mesh.wedge_attributes, "TEXCOORD_0": uv})
    groups = corner_groups(mesh)
    charts = uv_charts(mesh, groups)
    level, geometry = solved.result.levels[-1], solved.geometries[-1]
    given = geometry.corner_attributes["TEXCOORD_0"].copy()
    missing = level.faces == level.faces[0, 0]  # every corner of one vertex
    given[missing] = np.nan
    out = fit_corner_uvs(broken, level.vertices, level.faces, level.source_face, geometry.face_wedges, charts, groups,
                         {"TEXCOORD_0": given})["TEXCOORD_0"]
    assert np.isnan(out[missing]).all()
    finite = np.isfinite(given).all(axis=-1)
    assert np.isfinite(out[finite]).all()
    assert (np.abs(out[finite] - given[finite]).max(axis=-1) > 1e-6).mean() > 0.5  # still fitted

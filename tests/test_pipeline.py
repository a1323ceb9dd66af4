"""skinlod.pipeline: rigid (unskinned) parts, the file's triangle budget over its meshes, full-detail levels.

The files are built here: a two-bone skinned strip with, parented to its elbow joint, a flat textured
plate and a closed tetrahedron (4 triangles, no legal collapse) as rigid parts.
"""
from __future__ import annotations

import numpy as np
import pytest
from mesh_checks import assert_valid_gltf
from synthetic_gltf import Builder, add_two_bone_rig, strip_geometry

from skinlod.errors import InputError
from skinlod.io import read_gltf, write_gltf
from skinlod.io.accessors import read_accessor
from skinlod.pipeline import rigid_method, simplify_asset, split_budget


def grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(n+1)^2 vertices of a flat unit square at z=0 and its 2 n^2 triangles."""
    xs = np.linspace(0.0, 1.0, n + 1)
    positions = np.array([(x, y, 0.0) for y in xs for x in xs], dtype=np.float32)
    faces = []
    for r in range(n):
        for c in range(n):
            a = r * (n + 1) + c
            faces += [(a, a + 1, a + n + 2), (a, a + n + 2, a + n + 1)]
    return positions, np.array(faces, dtype=np.uint16)


TETRAHEDRON = (np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float32),
               np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], dtype=np.uint16))


def character_with_rigid_parts(path, *, columns: int = 12, plate: int = 8, skin_attributes_on_plate: bool = False,
                               duplicate_back_face: bool = False):
    b = Builder()
    positions, triangles, joints, weights = strip_geometry(columns)
    if duplicate_back_face:  # a back-to-back twin of the first triangle (a double-sided card)
        triangles = np.concatenate([triangles, triangles[:1, ::-1]])
    strip_attributes = {"POSITION": b.accessor(positions, bounds=True), "JOINTS_0": b.accessor(joints),
                        "WEIGHTS_0": b.accessor(weights)}
    plate_positions, plate_faces = grid(plate)
    plate_attributes = {"POSITION": b.accessor(plate_positions, bounds=True),
                        "NORMAL": b.accessor(np.tile(np.array([0, 0, 1], np.float32), (len(plate_positions), 1))),
                        "TEXCOORD_0": b.accessor(np.ascontiguousarray(plate_positions[:, :2]))}
    if skin_attributes_on_plate:
        plate_attributes["JOINTS_0"] = b.accessor(np.zeros((len(plate_positions), 4), np.uint8))
        plate_attributes["WEIGHTS_0"] = b.accessor(np.tile(np.array([1, 0, 0, 0], np.float32),
                                                           (len(plate_positions), 1)))
    tet_positions, tet_faces = TETRAHEDRON
    b.gltf["materials"] = [{"name": "skin"}, {"name": "metal"}]
    b.gltf["meshes"] = [
        {"name": "strip", "primitives": [{"attributes": strip_attributes, "indices": b.accessor(triangles.ravel()),
                                          "material": 0}]},
        {"name": "plate", "primitives": [{"attributes": plate_attributes, "indices": b.accessor(plate_faces.ravel()),
                                          "material": 1}]},
        {"name": "tet", "primitives": [{"attributes": {"POSITION": b.accessor(tet_positions, bounds=True)},
                                        "indices": b.accessor(tet_faces.ravel()), "material": 1}]},
    ]
    add_two_bone_rig(b, 0)
    nodes = b.gltf["nodes"]
    nodes.append({"name": "plate_node", "mesh": 1, "translation": [0.5, 0.0, 0.0], "scale": [2.0, 2.0, 2.0]})
    nodes.append({"name": "tet_node", "mesh": 2, "translation": [0.0, 0.2, 0.0]})
    nodes[1]["children"] = [3, 4]
    return b.finish_glb(path)


# ---------------------------------------------------------------------------------------------- budget split

def test_split_budget_sums_and_bounds():
    x = split_budget(100, [1, 1, 2], [0, 0, 0], [100, 100, 100])
    assert x.tolist() == [25, 25, 50]
    x = split_budget(10, [1, 1, 1], [1, 1, 1], [2, 100, 100])  # the capped share's rest goes to the others
    assert x.sum() == 10 and x[0] == 2 and 1 <= x.min() and abs(int(x[1]) - int(x[2])) <= 1
    x = split_budget(2, [5, 5, 5], [1, 1, 1], [9, 9, 9])  # the lower bounds win over the total
    assert x.tolist() == [1, 1, 1]
    x = split_budget(7, [0, 0, 0], [0, 0, 0], [9, 9, 9])  # no weights: evenly
    assert x.sum() == 7 and x.max() - x.min() <= 1


def test_rigid_method_follows_the_placement():
    assert rigid_method("skinlod") == "static-optimal"
    assert rigid_method("static-optimal") == "static-optimal"
    assert rigid_method("static") == "static"
    assert rigid_method("mohr-gleicher") == "static"


# ---------------------------------------------------------------------------------------------- rigid parts

def test_reader_exposes_rigid_meshes(tmp_path):
    asset = read_gltf(character_with_rigid_parts(tmp_path / "c.glb"))
    assert [m.name for m in asset.meshes] == ["strip"]
    assert [(m.name, m.skin_index, m.node_indices) for m in asset.rigid_meshes] == [("plate", None, [3]),
                                                                                      ("tet", None, [4])]
    plate = asset.rigid_meshes[0]
    assert not plate.is_skinned and plate.joints.shape == (81, 1) and np.all(plate.joints == 0)
    assert plate.weights.shape == (81, 1) and np.all(plate.weights == 1.0)
    assert set(plate.wedge_attributes) == {"NORMAL", "TEXCOORD_0"}
    assert asset.mesh(2).name == "tet"
    assert read_gltf(tmp_path / "c.glb", rigid=False).rigid_meshes == []


def test_rigid_parts_simplified_and_written_unskinned(tmp_path):
    path = character_with_rigid_parts(tmp_path / "c.glb")
    asset = read_gltf(path)
    run = simplify_asset(asset, [1.0, 0.5, 0.1], poses="anim:4")
    kinds = {m.mesh.name: (m.mesh.is_skinned, m.result.method) for m in run.meshes}
    assert kinds == {"strip": (True, "skinlod"), "plate": (False, "static-optimal"), "tet": (False, "static-optimal")}
    total = 48 + 128 + 4
    assert run.budgets == [total, 90, 18] and run.untouched_triangles == 0
    counts = run.triangle_counts()
    assert counts[0] == total
    for count, budget in zip(counts, run.budgets):
        assert abs(count - budget) <= max(1, 0.02 * budget)
    tet = next(m for m in run.meshes if m.mesh.name == "tet")
    # a tetrahedron has no legal collapse: it stalls, or its probe run already said so and it was asked for 4
    assert tet.reached == [4, 4, 4] and (tet.stalled[-1] or tet.targets[-1] == 4)
    plate = next(m for m in run.meshes if m.mesh.name == "plate")
    np.testing.assert_allclose(plate.geometries[-1].vertices[:, 2], 0.0, atol=1e-9)  # a flat plate stays flat
    for lods in run.meshes:
        assert lods.targets == sorted(lods.targets, reverse=True)

    for i in range(3):
        out = tmp_path / f"c_LOD{i}.glb"
        write_gltf(asset, out, {k: [v[i]] for k, v in run.replacements().items()})
        assert_valid_gltf(out)
        again = read_gltf(out)
        gltf = again.gltf
        assert [n.get("mesh") for n in gltf["nodes"]] == [None, None, 0, 1, 2]
        assert gltf["nodes"][1]["children"] == [3, 4] and "skin" not in gltf["nodes"][3]
        for mesh_index in (1, 2):
            (prim,) = gltf["meshes"][mesh_index]["primitives"]
            assert prim["material"] == 1
            assert not any(a.startswith(("JOINTS_", "WEIGHTS_")) for a in prim["attributes"])
        assert set(gltf["meshes"][1]["primitives"][0]["attributes"]) == {"POSITION", "NORMAL", "TEXCOORD_0"}
        uv = again.rigid_meshes[0].wedge_attributes["TEXCOORD_0"]
        xy = again.rigid_meshes[0].vertices[again.rigid_meshes[0].wedge_vertex][:, :2]
        np.testing.assert_allclose(uv, xy, atol=1e-6)  # the plate's UVs are its x, y: still where they belong
        assert sum(len(m.faces) for m in again.all_meshes) == counts[i]


def test_skinned_only_leaves_rigid_parts(tmp_path):
    asset = read_gltf(character_with_rigid_parts(tmp_path / "c.glb"))
    run = simplify_asset(asset, [0.5], poses="anim:4", skinned_only=True)
    assert [m.mesh.name for m in run.meshes] == ["strip"]
    assert run.budgets == [24] and run.untouched_triangles == 132
    assert run.file_triangle_counts() == [run.triangle_counts()[0] + 132]
    assert any("kept 132 triangles as they are (rigid meshes, skinned only)" in line for line in run.report)


def test_skin_attributes_on_an_unskinned_node_are_dropped(tmp_path):
    asset = read_gltf(character_with_rigid_parts(tmp_path / "c.glb", skin_attributes_on_plate=True))
    plate = asset.rigid_meshes[0]
    assert any("ignored JOINTS_n/WEIGHTS_n" in line for line in plate.report)
    out = tmp_path / "out.glb"
    write_gltf(asset, out, {plate.mesh_index: plate.geometry()})
    assert_valid_gltf(out)
    assert "JOINTS_0" not in read_gltf(out).gltf["meshes"][1]["primitives"][0]["attributes"]


def test_integer_levels_are_face_counts(tmp_path):
    asset = read_gltf(character_with_rigid_parts(tmp_path / "c.glb"))
    run = simplify_asset(asset, [100, 30], poses="rest")
    assert run.budgets == [100, 30]
    assert run.ratios == pytest.approx([100 / 180, 30 / 180])
    for count, budget in zip(run.triangle_counts(), run.budgets):
        assert abs(count - budget) <= 1
    with pytest.raises(InputError):
        simplify_asset(asset, [0], poses="rest")
    with pytest.raises(InputError):
        simplify_asset(asset, [1.5], poses="rest")


def test_full_detail_level_keeps_the_input_faces(tmp_path):
    """The decimater drops a back-to-back twin face; a level that asks for no decimation keeps it."""
    asset = read_gltf(character_with_rigid_parts(tmp_path / "c.glb", duplicate_back_face=True))
    strip = asset.meshes[0]
    assert len(strip.faces) == 49
    run = simplify_asset(asset, [1.0, 0.5], poses="anim:4")
    lods = run.meshes[0]
    assert any("duplicate" in line for line in lods.result.report)
    full = lods.geometries[0]
    np.testing.assert_array_equal(full.faces, strip.faces)
    np.testing.assert_array_equal(full.face_wedges, strip.face_wedges)
    np.testing.assert_allclose(full.weights.sum(axis=1), 1.0)
    out = tmp_path / "full.glb"
    write_gltf(asset, out, {k: [v[0]] for k, v in run.replacements().items()})
    assert_valid_gltf(out)
    again = read_gltf(out)
    assert len(again.meshes[0].faces) == 49


def test_full_detail_level_caps_influences(tmp_path):
    from synthetic_gltf import skinned_chain

    asset = read_gltf(skinned_chain(tmp_path / "chain.glb", bones=8, influences=6))
    run = simplify_asset(asset, [1.0], poses="random:4:30", max_influences=2)
    full = run.meshes[0].geometries[0]
    assert full.joints.shape[1] == 2 and np.all((full.weights > 0).sum(axis=1) <= 2)
    np.testing.assert_array_equal(full.faces, asset.meshes[0].faces)
    out = tmp_path / "capped.glb"
    write_gltf(asset, out, {0: full}, weights_type="u16")
    assert_valid_gltf(out)
    prim = read_gltf(out).gltf["meshes"][0]["primitives"][0]
    raw = read_accessor(read_gltf(out).source, prim["attributes"]["WEIGHTS_0"], "w").astype(np.int64)
    assert np.all(raw.sum(axis=1) == 65535) and np.all((raw > 0).sum(axis=1) <= 2)


def test_rigid_mesh_with_nothing_to_simplify_is_left_alone(tmp_path):
    b = Builder()
    positions, triangles, joints, weights = strip_geometry(6)
    flat = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], dtype=np.float32)  # collinear: zero area
    b.gltf["meshes"] = [
        {"name": "strip", "primitives": [{"attributes": {"POSITION": b.accessor(positions, bounds=True),
                                                         "JOINTS_0": b.accessor(joints),
                                                         "WEIGHTS_0": b.accessor(weights)},
                                          "indices": b.accessor(triangles.ravel())}]},
        {"name": "sliver", "primitives": [{"attributes": {"POSITION": b.accessor(flat, bounds=True)},
                                           "indices": b.accessor(np.array([0, 1, 2], np.uint16))}]},
    ]
    add_two_bone_rig(b, 0)
    b.gltf["nodes"].append({"name": "sliver", "mesh": 1})
    b.gltf["scenes"][0]["nodes"].append(3)
    asset = read_gltf(b.finish_glb(tmp_path / "s.glb"))
    run = simplify_asset(asset, [0.5], poses="rest")
    assert [m.mesh.name for m in run.meshes] == ["strip"]
    assert run.untouched_triangles == 1
    assert any("rigid mesh 'sliver' left unchanged" in line for line in run.report)

"""skinlod.io.write_gltf: round trips of every data file (validated by the Khronos validator),
layouts, weight encodings, normals, compaction, pass-through of everything else, refusals."""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import data_file, slow_cases
from mesh_checks import assert_valid_gltf
from synthetic_gltf import run_gltfpack, skinned_chain, skinned_cube, skinned_strip

from skinlod.errors import InputError
from skinlod.io import MeshGeometry, read_gltf, write_gltf
from skinlod.io.accessors import read_accessor, read_float
from skinlod.io.writer import quantize_weights, recomputed_normals

ROUND_TRIP_FILES = [
    "khronos/RiggedSimple.glb", "khronos/RiggedFigure.glb", "khronos/Fox.glb", "khronos/CesiumMan.glb",
    "orange_juice_games/male_base_mesh.glb", "threejs/RobotExpressive.glb", "rocketbox/Male_Adult_08.glb",
    "godot_tps_demo/red_robot.glb", "makehuman/MakeHuman_default_body.glb",
    "makehuman/derived/MakeHuman_default_body_subdiv1.glb",
    *slow_cases("makehuman/derived/MakeHuman_default_body_subdiv2.glb"),  # 428k triangles
]


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()




def dense(joints: np.ndarray, weights: np.ndarray, bones: int) -> np.ndarray:
    out = np.zeros((len(joints), bones))
    np.add.at(out, (np.repeat(np.arange(len(joints)), joints.shape[1]), joints.ravel()), weights.ravel())
    return out


def lex_order(rows: np.ndarray) -> np.ndarray:
    return np.lexsort(rows.T[::-1])


def canonical_faces(faces: np.ndarray) -> np.ndarray:
    """Faces rotated so their smallest index comes first (orientation kept), sorted."""
    shift = np.argmin(faces, axis=1)
    rolled = np.stack([faces[np.arange(len(faces)), (shift + i) % 3] for i in range(3)], axis=1)
    return rolled[lex_order(rolled)]


def assert_same_mesh(a, b, bones: int, attributes: bool) -> None:
    """Same referenced welded vertices, faces, skin weights and (optionally) wedge attribute rows."""
    used_a = np.unique(a.faces)
    va, vb = a.vertices[used_a], b.vertices
    assert len(va) == len(vb)
    oa, ob = lex_order(va), lex_order(vb)
    np.testing.assert_array_equal(va[oa], vb[ob])
    b_to_a = np.empty(len(vb), dtype=np.int64)
    b_to_a[ob] = used_a[oa]
    np.testing.assert_array_equal(canonical_faces(b_to_a[b.faces]), canonical_faces(a.faces))
    np.testing.assert_allclose(dense(b.joints, b.weights, bones)[np.argsort(b_to_a)],
                               dense(a.joints, a.weights, bones)[np.sort(b_to_a)], atol=2e-7)
    if attributes:
        for prim in a.primitive_attributes:
            names = sorted(a.primitive_attributes[prim])
            wa = np.unique(a.face_wedges[a.face_primitive == prim])
            wb = np.unique(b.face_wedges[b.face_primitive == prim])
            rows_a = np.column_stack([a.vertices[a.wedge_vertex[wa]]] +
                                     [a.wedge_attributes[n][wa][:, :a.primitive_attributes[prim][n]] for n in names])
            rows_b = np.column_stack([b.vertices[b.wedge_vertex[wb]]] +
                                     [b.wedge_attributes[n][wb][:, :b.primitive_attributes[prim][n]] for n in names])
            np.testing.assert_array_equal(np.unique(rows_a, axis=0), np.unique(rows_b, axis=0))


# ---------------------------------------------------------------------------------------------- round trips

@pytest.mark.parametrize("relative", ROUND_TRIP_FILES)
def test_round_trip_preserves_everything(relative, tmp_path):
    path = data_file(relative)
    digest = sha256(path)
    original = read_gltf(path)
    out = tmp_path / Path(relative).name
    write_gltf(original, out, {m.mesh_index: m.geometry() for m in original.meshes}, normals="copy")
    assert sha256(path) == digest, "writing must not modify the input"
    assert_valid_gltf(out)
    again = read_gltf(out)
    a_json, b_json = original.gltf, again.gltf

    assert [m.mesh_index for m in again.meshes] == [m.mesh_index for m in original.meshes]
    for a, b in zip(original.meshes, again.meshes):
        assert (a.name, a.node_indices, a.skin_index) == (b.name, b.node_indices, b.skin_index)
        assert_same_mesh(a, b, original.skeletons[a.skin_index].bone_count, attributes=True)
    for skin_index, skeleton in original.skeletons.items():
        np.testing.assert_array_equal(again.skeletons[skin_index].inverse_bind, skeleton.inverse_bind)
        np.testing.assert_array_equal(again.skeletons[skin_index].joint_nodes, skeleton.joint_nodes)
    # Animations: as many, every sampler's decoded keys and values, and the channels. (zip(strict=True)
    # throughout: a writer that drops or adds an element fails, it does not shorten the comparison.)
    assert len(a_json.get("animations", [])) == len(b_json.get("animations", []))
    assert len(a_json.get("images", [])) == len(b_json.get("images", []))
    assert len(a_json["meshes"]) == len(b_json["meshes"]) and len(a_json.get("skins", [])) == len(b_json.get("skins", []))
    for anim_a, anim_b in zip(a_json.get("animations", []), b_json.get("animations", []), strict=True):
        assert anim_a.get("name") == anim_b.get("name")
        assert anim_a["channels"] == anim_b["channels"]
        for s_a, s_b in zip(anim_a["samplers"], anim_b["samplers"], strict=True):
            assert s_a.get("interpolation") == s_b.get("interpolation")
            for key in ("input", "output"):
                np.testing.assert_array_equal(read_accessor(original.source, s_a[key], key),
                                              read_accessor(again.source, s_b[key], key))
    for key in ("materials", "textures", "samplers", "nodes", "scenes", "scene", "cameras", "extensionsUsed",
                "asset"):
        assert a_json.get(key) == b_json.get(key), key
    for image_a, image_b in zip(a_json.get("images", []), b_json.get("images", []), strict=True):
        assert again.source.buffer_view_bytes(image_b["bufferView"], "image").tobytes() == \
            original.source.buffer_view_bytes(image_a["bufferView"], "image").tobytes()
    # Meshes nobody skins pass through with the same data.
    skinned = {m.mesh_index for m in original.meshes}
    for mesh_index, mesh in enumerate(a_json["meshes"]):
        if mesh_index in skinned:
            continue
        for p_a, p_b in zip(mesh["primitives"], b_json["meshes"][mesh_index]["primitives"], strict=True):
            assert sorted(p_a["attributes"]) == sorted(p_b["attributes"])
            for name in p_a["attributes"]:
                np.testing.assert_array_equal(read_float(original.source, p_a["attributes"][name], name),
                                              read_float(again.source, p_b["attributes"][name], name))


def test_round_trip_weights_are_renormalised_on_cesium_man(tmp_path):
    original = read_gltf(data_file("khronos/CesiumMan.glb"))
    out = tmp_path / "cesium.glb"
    write_gltf(original, out, {0: original.meshes[0].geometry()})
    again = read_gltf(out)
    assert not any("renormalised" in line for line in again.meshes[0].report)
    assert assert_valid_gltf(out)["codes"].get("ACCESSOR_WEIGHTS_NON_NORMALIZED") is None


def test_round_trip_gltf_output_writes_sibling_bin(tmp_path):
    original = read_gltf(data_file("khronos/Fox.glb"))
    out = tmp_path / "fox.gltf"
    write_gltf(original, out, {0: original.meshes[0].geometry()}, normals="copy")
    assert (tmp_path / "fox.bin").is_file()
    assert json.loads(out.read_text())["buffers"][0]["uri"] == "fox.bin"
    assert_valid_gltf(out)
    again = read_gltf(out)
    assert_same_mesh(original.meshes[0], again.meshes[0], 24, attributes=True)


def test_synthetic_gltf_input_round_trip_and_extras(tmp_path):
    path = skinned_strip(tmp_path / "strip.gltf")
    text = json.loads(path.read_text())
    # Things the writer must carry over untouched.
    text["asset"]["extras"] = {"author": "tests"}
    text["cameras"] = [{"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.1}}]
    text["nodes"].append({"name": "eye", "camera": 0, "extras": {"note": 1},
                          "extensions": {"KHR_lights_punctual": {"light": 0}}})
    text["scenes"][0]["nodes"].append(3)
    text["extensionsUsed"] = ["KHR_lights_punctual"]
    text["extensions"] = {"KHR_lights_punctual": {"lights": [{"type": "point", "intensity": 2.0}]}}
    text["meshes"][0]["extras"] = {"lod_source": True}
    path.write_text(json.dumps(text))
    asset = read_gltf(path)
    for suffix in (".glb", ".gltf"):
        out = tmp_path / f"out{suffix}"
        write_gltf(asset, out, {0: asset.meshes[0].geometry()})
        assert_valid_gltf(out)
        again = read_gltf(out).gltf
        for key in ("asset", "cameras", "nodes", "scenes", "extensions", "extensionsUsed", "materials"):
            assert again[key] == text[key], key
        assert again["meshes"][0]["extras"] == {"lod_source": True}


def test_quantized_input_keeps_its_attribute_encodings(tmp_path):
    """gltfpack's KHR_mesh_quantization output (int8 normals: 3-byte elements that need a padded stride)."""
    packed = run_gltfpack(data_file("threejs/RobotExpressive.glb"), tmp_path / "robot_packed.glb")
    asset = read_gltf(packed)
    out = tmp_path / "robot_out.glb"
    write_gltf(asset, out, {m.mesh_index: m.geometry() for m in asset.meshes}, normals="copy")
    assert_valid_gltf(out)
    again = read_gltf(out)
    for a, b in zip(asset.meshes, again.meshes):
        assert b.primitive_attribute_formats == a.primitive_attribute_formats
        assert_same_mesh(a, b, asset.skeletons[a.skin_index].bone_count, attributes=True)


def test_external_image_is_embedded(tmp_path):
    import matplotlib.image

    path = skinned_strip(tmp_path / "strip.gltf")
    matplotlib.image.imsave(tmp_path / "skin tex.png", np.random.default_rng(0).random((4, 4, 3)))
    text = json.loads(path.read_text())
    text["images"] = [{"uri": "skin%20tex.png"}]
    text["textures"] = [{"source": 0}]
    text["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = {"index": 0}
    path.write_text(json.dumps(text))
    asset = read_gltf(path)
    out = tmp_path / "sub" / "embedded.glb"
    write_gltf(asset, out, {0: asset.meshes[0].geometry()})
    assert_valid_gltf(out)
    again = read_gltf(out)
    image = again.gltf["images"][0]
    assert "uri" not in image and image["mimeType"] == "image/png"
    assert again.source.buffer_view_bytes(image["bufferView"], "image").tobytes() == \
        (tmp_path / "skin tex.png").read_bytes()


# ---------------------------------------------------------------------------------------------- simplified

def half_geometry(mesh) -> MeshGeometry:
    """A 'simplified' level: the first half of the faces, vertices renumbered, weights kept."""
    faces = mesh.faces[: len(mesh.faces) // 2]
    used, inverse = np.unique(faces, return_inverse=True)
    return MeshGeometry(vertices=mesh.vertices[used], faces=inverse.reshape(-1, 3), joints=mesh.joints[used],
                        weights=mesh.weights[used], face_primitive=mesh.face_primitive[: len(faces)],
                        face_wedges=mesh.face_wedges[: len(faces)])


def test_replace_compacts_the_buffer(tmp_path):
    path = skinned_chain(tmp_path / "chain.glb")
    asset = read_gltf(path)
    mesh = asset.meshes[0]
    full, half = tmp_path / "full.glb", tmp_path / "half.glb"
    # Copied normals on both: a recomputed level would drop the chain's TANGENT (no normal texture).
    write_gltf(asset, full, {0: mesh.geometry()}, normals="copy")
    write_gltf(asset, half, {0: half_geometry(mesh)}, normals="copy")
    assert_valid_gltf(half)
    doc_full, doc_half = read_gltf(full).gltf, read_gltf(half).gltf
    # The old geometry is gone: no accessor of the original vertex count is left (except none needed).
    counts = [a["count"] for a in doc_half["accessors"]]
    assert len(mesh.wedge_vertex) not in counts
    assert len(doc_half["accessors"]) == len(doc_full["accessors"])
    assert doc_half["buffers"][0]["byteLength"] < 0.7 * doc_full["buffers"][0]["byteLength"]
    again = read_gltf(half).meshes[0]
    assert len(again.faces) == len(mesh.faces) // 2


def test_lod_siblings_layout(tmp_path):
    asset = read_gltf(data_file("khronos/Fox.glb"))
    mesh = asset.meshes[0]
    out = tmp_path / "fox_lods.glb"
    report = write_gltf(asset, out, {0: [mesh.geometry(), half_geometry(mesh), half_geometry(mesh)]},
                        layout="lod_siblings")
    assert_valid_gltf(out)
    again = read_gltf(out)
    doc = again.gltf
    names = [m.get("name") for m in doc["meshes"]]
    assert names == ["fox1", "fox1_LOD1", "fox1_LOD2"]  # level 0 keeps the names engines look up
    node_index = mesh.node_indices[0]
    base = asset.gltf["nodes"][node_index]["name"]
    assert doc["nodes"][node_index]["name"] == base
    lod_nodes = {n["name"]: i for i, n in enumerate(doc["nodes"])}
    ids = [lod_nodes[f"{base}_LOD{level}"] for level in (1, 2)]
    # MSFT_lod: the original node lists its levels, which stay out of the scene graph (a viewer
    # without the extension draws level 0 only)
    assert doc["nodes"][node_index]["extensions"]["MSFT_lod"] == {"ids": ids}
    assert "MSFT_lod" in doc["extensionsUsed"] and "MSFT_lod" not in doc.get("extensionsRequired", [])
    in_graph = {c for n in doc["nodes"] for c in n.get("children", [])} | set(doc["scenes"][0]["nodes"])
    for level, sibling in zip((1, 2), ids):
        node = doc["nodes"][sibling]
        assert node["skin"] == asset.gltf["nodes"][node_index]["skin"] and node["mesh"] == level
        assert sibling not in in_graph
        assert not any(key in node for key in ("translation", "rotation", "scale", "matrix"))  # skinned: ignored
    assert [len(m.faces) for m in again.meshes] == [576, 288, 288]
    assert all(m.skin_index == 0 for m in again.meshes)
    assert any("level 1 288 triangles" in line for line in report)


def test_lod_siblings_follow_node_animation_channels(tmp_path):
    """A channel animating the skinned node itself (RobotExpressive animates mesh nodes' morph weights)
    is duplicated onto each LOD sibling."""
    from test_io_read import _rewrite_json

    path = skinned_strip(tmp_path / "strip.glb")
    gltf = read_gltf(path).gltf
    body = 2  # the skinned mesh node of the synthetic strip
    gltf["animations"][0]["channels"].append({"sampler": 1, "target": {"node": body, "path": "translation"}})
    asset = read_gltf(_rewrite_json(path, tmp_path / "animated_node.glb", gltf))
    mesh = asset.meshes[0]
    out = tmp_path / "lods.glb"
    write_gltf(asset, out, {0: [mesh.geometry(), half_geometry(mesh)]}, layout="lod_siblings")
    assert_valid_gltf(out)
    doc = read_gltf(out).gltf
    targets = [c["target"]["node"] for c in doc["animations"][0]["channels"]]
    sibling = len(doc["nodes"]) - 1
    assert doc["nodes"][sibling]["name"] == "body_LOD1"
    assert targets == [1, 0, body, sibling]


# ---------------------------------------------------------------------------------------------- weights

def test_quantize_weights_largest_remainder():
    rng = np.random.default_rng(3)
    weights = rng.random((1000, 6))
    weights[:, 4:] *= rng.random((1000, 1)) < 0.5
    weights /= weights.sum(axis=1, keepdims=True)
    for total in (255, 65535):
        q = quantize_weights(weights, total)
        assert np.all(q.sum(axis=1) == total)
        assert np.all(np.abs(q - weights * total) < 1.0)
        assert np.all(q[weights == 0] == 0)


@pytest.mark.parametrize("weights_type,ctype,total", [("u8", 5121, 255), ("u16", 5123, 65535), ("float", 5126, 1)])
def test_weight_encodings_and_joints_1(tmp_path, weights_type, ctype, total):
    asset = read_gltf(skinned_chain(tmp_path / "chain.glb", bones=6, influences=6))
    mesh = asset.meshes[0]
    assert mesh.joints.shape[1] == 6
    out = tmp_path / f"chain_{weights_type}.glb"
    write_gltf(asset, out, {0: mesh.geometry()}, weights_type=weights_type)
    assert_valid_gltf(out)
    again = read_gltf(out)
    prim = again.gltf["meshes"][0]["primitives"][0]["attributes"]
    assert {"JOINTS_0", "JOINTS_1", "WEIGHTS_0", "WEIGHTS_1"} <= set(prim) and "JOINTS_2" not in prim
    raw = [read_accessor(again.source, prim[f"WEIGHTS_{i}"], "w") for i in (0, 1)]
    joints = [read_accessor(again.source, prim[f"JOINTS_{i}"], "j") for i in (0, 1)]
    accessor = again.gltf["accessors"][prim["WEIGHTS_0"]]
    assert accessor["componentType"] == ctype and accessor.get("normalized", False) == (ctype != 5126)
    if total > 1:
        assert np.all(raw[0].astype(np.int64).sum(axis=1) + raw[1].astype(np.int64).sum(axis=1) == total)
    else:
        np.testing.assert_allclose(raw[0].sum(axis=1) + raw[1].sum(axis=1), 1.0, atol=1e-6)
    stacked_w = np.concatenate(raw, axis=1)
    stacked_j = np.concatenate(joints, axis=1)
    assert np.all(stacked_j[stacked_w == 0] == 0), "unused joint slots must be 0"
    tolerance = 1.0 / total if total > 1 else 1e-6
    new = again.meshes[0]
    np.testing.assert_allclose(dense(new.joints, new.weights, 6)[lex_order(new.vertices)],
                               dense(mesh.joints, mesh.weights, 6)[lex_order(mesh.vertices)], atol=tolerance)


def test_influences_beyond_eight_write_joints_2(tmp_path):
    asset = read_gltf(skinned_chain(tmp_path / "chain.glb", bones=12, influences=10))
    out = tmp_path / "ten.glb"
    write_gltf(asset, out, {0: asset.meshes[0].geometry()}, weights_type="u8")
    assert_valid_gltf(out)
    prim = read_gltf(out).gltf["meshes"][0]["primitives"][0]["attributes"]
    assert {"JOINTS_2", "WEIGHTS_2"} <= set(prim)


# ---------------------------------------------------------------------------------------------- normals

@pytest.mark.parametrize("hard", [True, False])
def test_recomputed_normals_keep_hard_edges(tmp_path, hard):
    asset = read_gltf(skinned_cube(tmp_path / "cube.glb", hard=hard))
    mesh = asset.meshes[0]
    out = tmp_path / "cube_out.glb"
    write_gltf(asset, out, {0: mesh.geometry()}, normals="recompute")
    assert_valid_gltf(out)
    again = read_gltf(out).meshes[0]
    normals = again.wedge_attributes["NORMAL"]
    positions = again.vertices[again.wedge_vertex]
    if hard:
        assert len(normals) == 24
        # Each wedge's normal is its face's: axis-aligned, pointing out of the cube.
        assert np.allclose(np.abs(normals).max(axis=1), 1.0, atol=1e-6)
        outward = (positions - 0.5) * normals
        assert np.all(outward.sum(axis=1) > 0)
    else:
        assert len(normals) == 8
        assert np.all(np.abs(normals).max(axis=1) < 0.99)  # smoothed across faces
        assert np.all(np.sum((positions - 0.5) * normals, axis=1) > 0.8 * np.linalg.norm(positions - 0.5, axis=1))


def test_angle_weighted_normals_reproduce_the_exporters(tmp_path):
    """COLLADA2GLTF wrote CesiumMan's normals with angle weighting: recomputing them that way on the
    unsimplified mesh gives them back; area weighting stays close."""
    asset = read_gltf(data_file("khronos/CesiumMan.glb"))
    mesh = asset.meshes[0]
    stored = mesh.wedge_attributes["NORMAL"][mesh.face_wedges.ravel()]
    for weighting, p99_degrees in (("angle", 0.1), ("area", 15.0)):
        normals = recomputed_normals(mesh.vertices, mesh.faces, stored, weighting)
        angle = np.degrees(np.arccos(np.clip(np.sum(normals * stored, axis=1), -1, 1)))
        assert np.percentile(angle, 99) < p99_degrees, weighting
    out = tmp_path / "angle.glb"
    write_gltf(asset, out, {0: mesh.geometry()}, normal_weighting="angle")
    again = read_gltf(out).meshes[0]

    def by_key(m):  # wedge -> its normal, keyed by (position, UV)
        keys = np.column_stack([m.vertices[m.wedge_vertex], m.wedge_attributes["TEXCOORD_0"]])
        return {tuple(k): n for k, n in zip(keys, m.wedge_attributes["NORMAL"])}

    before, after = by_key(mesh), by_key(again)
    assert set(after) <= set(before)
    cosines = [float(np.dot(before[k], n)) for k, n in after.items()]
    assert np.degrees(np.arccos(np.clip(min(cosines), -1, 1))) < 1.0


@pytest.mark.parametrize("relative", ["rocketbox/Male_Adult_08.glb", "khronos/CesiumMan.glb"])
def test_recomputed_normals_through_wedges_are_the_same_bits(relative):
    """Grouping the corners through their wedges (the writer's fast path) gives the same normals as
    grouping them by (vertex, source normal); a wedge at two vertices falls back to the latter."""
    mesh = read_gltf(data_file(relative)).meshes[0]  # Male_Adult_08: creased, so hard edges matter
    wedges = mesh.face_wedges.ravel()
    stored = mesh.wedge_attributes["NORMAL"][wedges]
    plain = recomputed_normals(mesh.vertices, mesh.faces, stored)
    assert recomputed_normals(mesh.vertices, mesh.faces, stored, corner_wedges=wedges).tobytes() == plain.tobytes()
    # A level whose corners reuse one wedge at two vertices (a merged vertex's neighbour's wedge).
    faces = mesh.faces.copy()
    shared = wedges.copy()
    shared[3] = shared[0]
    stored_shared = mesh.wedge_attributes["NORMAL"][shared]
    assert faces.ravel()[3] != faces.ravel()[0]
    np.testing.assert_array_equal(recomputed_normals(mesh.vertices, faces, stored_shared, corner_wedges=shared),
                                  recomputed_normals(mesh.vertices, faces, stored_shared))


def test_back_to_back_faces_do_not_cancel():
    """A double-sided card: two faces on the same corners, opposite windings, one source normal."""
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=np.float64)
    faces = np.array([[0, 1, 2], [0, 2, 1]])
    source = np.tile([0.0, 0.0, 1.0], (6, 1))
    for weighting in ("area", "angle"):
        np.testing.assert_allclose(recomputed_normals(vertices, faces, source, weighting), source, atol=1e-12)
    # Without source normals the winding decides; cancelled sums fall back to +z, never NaN.
    result = recomputed_normals(vertices, faces, np.full((6, 3), np.nan))
    assert np.all(np.isfinite(result))


def test_tangents_dropped_with_recomputed_normals_and_kept_when_copied(tmp_path):
    asset = read_gltf(skinned_chain(tmp_path / "chain.glb"))
    mesh = asset.meshes[0]
    recomputed, copied = tmp_path / "r.glb", tmp_path / "c.glb"
    report = write_gltf(asset, recomputed, {0: half_geometry(mesh)}, normals="recompute")
    assert any("dropped TANGENT" in line and "recomputed" in line for line in report)
    assert "TANGENT" not in read_gltf(recomputed).gltf["meshes"][0]["primitives"][0]["attributes"]
    write_gltf(asset, copied, {0: mesh.geometry()}, normals="copy")
    again = read_gltf(copied).meshes[0]
    np.testing.assert_array_equal(again.wedge_attributes["TANGENT"], np.tile([1.0, 0, 0, 1], (len(again.wedge_vertex), 1)))
    assert_valid_gltf(copied)


def test_an_unsimplified_level_keeps_its_authored_normals_and_tangents(tmp_path):
    asset = read_gltf(skinned_chain(tmp_path / "chain.glb"))
    mesh = asset.meshes[0]
    out = tmp_path / "lod0.glb"
    report = write_gltf(asset, out, {0: mesh.geometry()}, normals="recompute")
    assert not any("TANGENT" in line for line in report)
    again = read_gltf(out).meshes[0]
    for name in ("NORMAL", "TANGENT"):
        np.testing.assert_array_equal(again.wedge_attributes[name][again.face_wedges],
                                      mesh.wedge_attributes[name][mesh.face_wedges])
    # One vertex moved: no longer the mesh itself, so normals are recomputed (and the tangent dropped).
    moved = mesh.geometry()
    moved.vertices = moved.vertices.copy()
    moved.vertices[0] += 0.01
    write_gltf(asset, out, {0: moved}, normals="recompute")
    assert "TANGENT" not in read_gltf(out).gltf["meshes"][0]["primitives"][0]["attributes"]


def test_morph_targets_follow_their_wedges(tmp_path):
    asset = read_gltf(skinned_chain(tmp_path / "chain.glb"))
    mesh = asset.meshes[0]
    out = tmp_path / "morph.glb"
    write_gltf(asset, out, {0: half_geometry(mesh)})
    assert_valid_gltf(out)
    again = read_gltf(out)
    new = again.meshes[0]
    assert again.gltf["meshes"][0]["weights"] == [0.5]
    assert again.gltf["meshes"][0]["extras"] == {"targetNames": ["bulge"]}
    deltas = new.morph_targets[0]["POSITION"]
    np.testing.assert_allclose(deltas[:, 2], new.vertices[new.wedge_vertex][:, 0] * 0.1, atol=1e-6)


# ---------------------------------------------------------------------------------------------- refusals

def test_refuses_to_overwrite_the_input(tmp_path):
    path = skinned_strip(tmp_path / "strip.glb")
    asset = read_gltf(path)
    digest = sha256(path)
    with pytest.raises(InputError, match="refusing to overwrite"):
        write_gltf(asset, path, {0: asset.meshes[0].geometry()})
    with pytest.raises(InputError, match="refusing to overwrite"):
        write_gltf(asset, tmp_path / "." / "strip.glb", {0: asset.meshes[0].geometry()})
    assert sha256(path) == digest
    gltf_path = skinned_strip(tmp_path / "strip.gltf")
    gltf_asset = read_gltf(gltf_path)
    with pytest.raises(InputError, match="refusing to overwrite"):  # its .bin would replace the input's
        write_gltf(gltf_asset, tmp_path / "strip data.gltf", {0: gltf_asset.meshes[0].geometry()})


def test_bad_replacements_are_input_errors(tmp_path):
    asset = read_gltf(skinned_strip(tmp_path / "strip.glb"))
    mesh = asset.meshes[0]
    good = mesh.geometry()
    out = tmp_path / "out.glb"

    def variant(**changes):
        fields = {k: getattr(good, k) for k in ("vertices", "faces", "joints", "weights", "face_primitive",
                                                "face_wedges")}
        fields.update(changes)
        return MeshGeometry(**fields)

    cases = [
        ({7: good}, "mesh 7 is not a skinned mesh"),
        ({0: variant(faces=good.faces + 100)}, "face index out of range"),
        ({0: variant(joints=good.joints + 5)}, "joint index out of range"),
        ({0: variant(weights=good.weights[:, :1])}, "joints (int) and weights"),
        ({0: variant(vertices=good.vertices * np.nan)}, "finite"),
        ({0: variant(face_wedges=good.face_wedges + 10_000)}, "face_wedges"),
        ({0: variant(face_primitive=good.face_primitive + 3)}, "not a triangle primitive"),
        ({0: variant(weights=np.zeros_like(good.weights))}, "all-zero weights"),
        ({0: []}, "non-empty list"),
    ]
    for replacements, message in cases:
        with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
            write_gltf(asset, out, replacements)
    with pytest.raises(InputError, match="layout"):
        write_gltf(asset, out, {0: good}, layout="stacked")
    with pytest.raises(InputError, match=r"\.glb or \.gltf"):
        write_gltf(asset, tmp_path / "out.fbx", {0: good})
    assert not out.exists()


def test_points_primitive_kept_unchanged(tmp_path):
    path = skinned_strip(tmp_path / "strip.glb")
    asset = read_gltf(path)
    gltf = asset.gltf
    points = {"attributes": dict(gltf["meshes"][0]["primitives"][0]["attributes"]), "mode": 0}
    gltf["meshes"][0]["primitives"].append(points)
    try:
        mesh = asset.meshes[0]
        mesh.other_primitives.append(1)
        out = tmp_path / "points.glb"
        write_gltf(asset, out, {0: half_geometry(mesh)})
    finally:
        gltf["meshes"][0]["primitives"].pop()
        asset.meshes[0].other_primitives.pop()
    again = read_gltf(out)
    prims = again.gltf["meshes"][0]["primitives"]
    assert [p.get("mode", 4) for p in prims] == [4, 0]
    np.testing.assert_array_equal(read_float(again.source, prims[1]["attributes"]["POSITION"], "p"),
                                  read_float(asset.source, points["attributes"]["POSITION"], "p"))


def test_msft_lod_file_simplified_again_gets_a_fresh_chain(tmp_path):
    """An MSFT_lod file (our own --layout single) written again as one: the original node lists the
    new levels only, finest first, not the old ones followed by the new."""
    asset = read_gltf(data_file("khronos/Fox.glb"))
    mesh = asset.meshes[0]
    first = tmp_path / "first.glb"
    write_gltf(asset, first, {0: [mesh.geometry(), half_geometry(mesh)]}, layout="lod_siblings")
    again = read_gltf(first)
    base = again.meshes[0]
    second = tmp_path / "second.glb"
    write_gltf(again, second, {base.mesh_index: [base.geometry(), half_geometry(base), half_geometry(base)]},
               layout="lod_siblings")
    assert_valid_gltf(second)
    doc = read_gltf(second).gltf
    node = doc["nodes"][base.node_indices[0]]
    ids = node["extensions"]["MSFT_lod"]["ids"]
    assert [doc["nodes"][i]["name"] for i in ids] == [f"{node['name']}_LOD1", f"{node['name']}_LOD2"]
    assert ids == sorted(ids) and min(ids) > len(read_gltf(first).gltf["nodes"]) - 1

"""skinlod.io.read_gltf / inspect: real third-party files, synthetic accessor layouts, bad input."""
from __future__ import annotations

import hashlib
import json
import struct
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import data_file
from synthetic_gltf import Builder, add_two_bone_rig, run_gltfpack, skinned_strip, strip_geometry

from skinlod.errors import InputError
from skinlod.io import inspect, read_gltf
from skinlod.io.posing import bone_matrices, skin_matrices
from skinlod.io.reader import compact_influences

# The data README's table, per file: skinned triangles, stored vertices, joints, max influences,
# influence histogram, stored weight-sum range, clip count, closed 2-manifold after welding.
# RobotExpressive: the histogram is the raw count of non-zero weights (README: .../242/238, which does
# not match the file's bytes), and only its two skinned hands are counted (README's topology is of all
# meshes). Weld counts are checked against an independent np.unique weld, not the README (whose
# red_robot / Rocketbox counts merged nearly-equal positions).
README = {
    "khronos/RiggedSimple.glb": (188, 96, 2, 2, [64, 32], (1.0, 1.0), 1, True),
    "khronos/RiggedFigure.glb": (256, 370, 19, 4, [36, 127, 117, 90], (0.200, 1.0), 1, True),
    "khronos/Fox.glb": (576, 1728, 24, 4, [772, 917, 33, 6], (1.0, 1.0), 3, True),
    "orange_juice_games/male_base_mesh.glb": (1804, 1226, 56, 4, [249, 628, 182, 167], (1.0, 1.0), 0, True),
    "threejs/RobotExpressive.glb": (544, 1108, 43, 4, [356, 272, 237, 243], (1.0, 1.755), 14, True),
    "khronos/CesiumMan.glb": (4672, 3273, 19, 4, [458, 1678, 717, 420], (0.185, 1.0), 1, True),
    "rocketbox/Male_Adult_08.glb": (7364, 4584, 80, 4, [2910, 1119, 501, 54], (1.0, 1.0), 1, False),
    "godot_tps_demo/red_robot.glb": (12836, 18751, 64, 3, [18668, 79, 4], (1.0, 1.0), 14, False),
    "makehuman/MakeHuman_default_body.glb": (26756, 13380, 163, 8, [2170, 4440, 2756, 1383, 1061, 740, 358, 472],
                                             (1.0, 1.0), 0, True),
    "makehuman/derived/MakeHuman_default_body_subdiv1.glb": (
        107024, 53514, 163, 12, [7488, 16337, 11943, 5869, 4487, 3357, 1844, 1745, 377, 53, 13, 1], (1.0, 1.0), 0,
        True),
    "makehuman/derived/MakeHuman_default_body_subdiv2.glb": (
        428096, 214050, 163, 12, [27743, 62559, 49272, 24123, 18437, 14302, 8231, 6817, 2125, 340, 92, 9],
        (1.0, 1.0), 0, True),
}
DATA_FILES = sorted(README)


def dense_weights(joints: np.ndarray, weights: np.ndarray, bones: int) -> np.ndarray:
    """(n, bones) weight of every bone, from slot arrays (n,k)."""
    out = np.zeros((len(joints), bones))
    np.add.at(out, (np.repeat(np.arange(len(joints)), joints.shape[1]), joints.ravel()), weights.ravel())
    return out


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


# ---------------------------------------------------------------------------------------------- real files

@pytest.mark.parametrize("relative", DATA_FILES)
def test_data_file_matches_readme(relative):
    path = data_file(relative)
    digest = sha256(path)
    started = time.perf_counter()
    asset = read_gltf(path)
    seconds = time.perf_counter() - started
    assert seconds < 10, f"reading {relative} took {seconds:.1f} s"
    triangles, stored, joints, max_infl, histogram, (sum_min, sum_max), clips, closed = README[relative]
    info = inspect(asset)
    assert info["triangles"] == triangles
    assert info["vertices_stored"] == stored
    assert info["joints"] == joints
    assert info["max_influences"] == max_infl
    assert info["influence_histogram"] == histogram
    assert info["weight_sum_min"] == pytest.approx(sum_min, abs=1e-3)
    assert info["weight_sum_max"] == pytest.approx(sum_max, abs=1e-3)
    assert len(info["animations"]) == clips
    assert (info["boundary_edges"] == 0 and info["non_manifold_edges"] == 0) == closed
    for mesh in asset.meshes:
        n, m, w = len(mesh.vertices), len(mesh.faces), len(mesh.wedge_vertex)
        # Independent weld: distinct stored positions (np.unique on rows).
        stored_positions = mesh.vertices[mesh.wedge_vertex]
        assert n == len(np.unique(stored_positions, axis=0))
        assert mesh.faces.shape == (m, 3) and mesh.faces.dtype == np.int64
        assert mesh.joints.dtype == np.int32 and mesh.joints.shape == mesh.weights.shape == (n, mesh.joints.shape[1])
        np.testing.assert_allclose(mesh.weights.sum(axis=1), 1.0, atol=1e-12)
        assert mesh.weights.min() >= 0
        assert np.all(mesh.faces == mesh.wedge_vertex[mesh.face_wedges])
        assert mesh.wedge_primitive.shape == (w,) and mesh.face_primitive.shape == (m,)
        assert np.all(mesh.wedge_primitive[mesh.face_wedges] == mesh.face_primitive[:, None])
        for table in mesh.wedge_attributes.values():
            assert table.shape[0] == w and table.dtype == np.float64
    assert sha256(path) == digest, "reading must not modify the input"


def test_rigid_parts_of_robot_expressive():
    """RobotExpressive's 12 unskinned meshes (parented to joint nodes) are read as one-bone records."""
    asset = read_gltf(data_file("threejs/RobotExpressive.glb"))
    assert [m.name for m in asset.meshes] == ["Hand.R", "Hand.L"]
    rigid = asset.rigid_meshes
    assert len(rigid) == 12 and sum(len(m.faces) for m in rigid) == 3237 - 544
    nodes = asset.gltf["nodes"]
    joints = {int(j) for s in asset.skeletons.values() for j in s.joint_nodes}
    parent = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}
    for mesh in rigid:
        assert mesh.skin_index is None and not mesh.is_skinned
        assert mesh.joints.shape == (len(mesh.vertices), 1) and np.all(mesh.joints == 0)
        assert np.all(mesh.weights == 1.0)
        assert all("skin" not in nodes[n] and parent.get(n) in joints for n in mesh.node_indices)
        assert np.all(mesh.faces == mesh.wedge_vertex[mesh.face_wedges])
    head = asset.mesh(2)
    assert head.name == "Head" and len(head.morph_targets) == 3 and len(head.primitive_attributes) == 3
    info = inspect(asset)
    assert info["rigid_triangles"] == 2693 and info["all_vertices_stored"] == 7214
    assert info["all_boundary_edges"] == 232
    assert read_gltf(data_file("threejs/RobotExpressive.glb"), rigid=False).rigid_meshes == []


def test_readme_reports_renormalisation_and_weld():
    asset = read_gltf(data_file("khronos/CesiumMan.glb"))
    report = asset.meshes[0].report
    assert "renormalised weights on 210 of 3273 vertices (sums 0.185-1.000)" in report
    assert "welded 3273 stored vertices into 2338" in report


def test_skeleton_and_clips_of_fox():
    asset = read_gltf(data_file("khronos/Fox.glb"))
    skeleton = asset.skeletons[0]
    assert skeleton.inverse_bind.shape == (24, 4, 4) and skeleton.inverse_bind.dtype == np.float64
    assert len(skeleton.joint_names) == 24 and skeleton.joint_names[:2] == ["_rootJoint", "b_Root_00"]
    clips = {c.name: (c.key_count, round(c.duration, 2)) for c in asset.animations}
    assert clips == {"Survey": (83, 3.42), "Walk": (18, 0.71), "Run": (25, 1.16)}
    # The pygltflib document is there for callers that want it.
    assert asset.document.skins[0].joints == list(skeleton.joint_nodes)


def test_document_is_pygltflib():
    import pygltflib

    asset = read_gltf(data_file("khronos/RiggedSimple.glb"))
    assert isinstance(asset.document, pygltflib.GLTF2)
    assert asset.document.binary_blob() == asset.source.buffers[0]


def test_gltfpack_quantized_file_reads_like_the_original(tmp_path):
    """gltfpack (no -c) writes KHR_mesh_quantization: integer positions, normalized u16 UVs, interleaved
    (strided) vertex data and normalized int16 rotation keys. Posed vertices must match the original."""
    original_path = data_file("khronos/Fox.glb")
    packed = run_gltfpack(original_path, tmp_path / "fox_packed.glb", "-vi", "-af", "0")
    gltf = read_gltf(packed)
    assert "KHR_mesh_quantization" in gltf.gltf["extensionsUsed"]
    assert any(v.get("byteStride") for v in gltf.gltf["bufferViews"])
    original = read_gltf(original_path)
    a, b = original.meshes[0], gltf.meshes[0]
    assert len(a.faces) == len(b.faces)

    def posed(asset, mesh, pose):
        matrices = bone_matrices(asset, mesh.skin_index, *pose)
        homogeneous = np.concatenate([mesh.vertices, np.ones((len(mesh.vertices), 1))], axis=1)
        blended = np.einsum("nk,nkij->nij", mesh.weights, matrices[mesh.joints])
        return np.einsum("nij,nj->ni", blended, homogeneous)[:, :3]

    diagonal = np.linalg.norm(np.ptp(a.vertices, axis=0))
    for pose in [(None, None), ("Walk", 0.3), ("Run", 0.8)]:
        pa, pb = posed(original, a, pose), posed(gltf, b, pose)
        # Same point sets up to quantization (14-bit positions, 12-bit rotations, 8-bit weights).
        nearest = np.min(np.linalg.norm(pa[:, None] - pb[None], axis=2), axis=1)
        assert nearest.max() < 1e-2 * diagonal, pose


# ---------------------------------------------------------------------------------------------- synthetic

def _write_strip_variant(tmp_path: Path, build) -> Path:
    """A two-bone strip whose primitive is made by ``build(builder, positions, triangles, joints, weights)``."""
    positions, triangles, joints, weights = strip_geometry(3)
    b = Builder()
    primitive = build(b, positions, triangles, joints, weights)
    b.gltf["meshes"] = [{"name": "variant", "primitives": [primitive]}]
    add_two_bone_rig(b, 0, animation=False)
    return b.finish_glb(tmp_path / "variant.glb")


def _read_strip(path):
    mesh = read_gltf(path).meshes[0]
    positions, triangles, joints, weights = strip_geometry(3)
    return mesh, positions, triangles, weights


def test_interleaved_strided_attributes(tmp_path):
    def build(b, positions, triangles, joints, weights):
        # One bufferView, stride 36: position (12) | weights (16) | joints u8 (4) | 4 padding bytes.
        n = len(positions)
        record = np.zeros((n, 36), dtype=np.uint8)
        record[:, 0:12] = positions.view(np.uint8).reshape(n, 12)
        record[:, 12:28] = weights.view(np.uint8).reshape(n, 16)
        record[:, 28:32] = joints
        view = b.view(record.tobytes(), stride=36, target=34962)
        pos = b.raw_accessor({"bufferView": view, "byteOffset": 0, "componentType": 5126, "count": n, "type": "VEC3",
                              "min": positions.min(0).tolist(), "max": positions.max(0).tolist()})
        wts = b.raw_accessor({"bufferView": view, "byteOffset": 12, "componentType": 5126, "count": n, "type": "VEC4"})
        jts = b.raw_accessor({"bufferView": view, "byteOffset": 28, "componentType": 5121, "count": n, "type": "VEC4"})
        return {"attributes": {"POSITION": pos, "WEIGHTS_0": wts, "JOINTS_0": jts},
                "indices": b.accessor(triangles.ravel())}

    mesh, positions, triangles, weights = _read_strip(_write_strip_variant(tmp_path, build))
    np.testing.assert_array_equal(mesh.vertices, positions.astype(np.float64))
    np.testing.assert_array_equal(mesh.faces, triangles)
    np.testing.assert_allclose(dense_weights(mesh.joints, mesh.weights, 2), weights[:, :2], atol=1e-7)


def test_sparse_positions_and_quantized_normalized_attributes(tmp_path):
    def build(b, positions, triangles, joints, weights):
        n = len(positions)
        # POSITION: int16 (KHR_mesh_quantization) with no bufferView, all values from a sparse substitution.
        quantized = np.round(positions * 1000).astype(np.int16)
        sparse_indices = b.view(np.arange(n, dtype=np.uint16).tobytes())
        sparse_values = b.view(quantized.tobytes())
        pos = b.raw_accessor({"componentType": 5122, "count": n, "type": "VEC3",
                              "min": quantized.min(0).tolist(), "max": quantized.max(0).tolist(),
                              "sparse": {"count": n, "indices": {"bufferView": sparse_indices, "componentType": 5123},
                                         "values": {"bufferView": sparse_values}}})
        uv = b.accessor(np.round(positions[:, :2] / 2 * 65535).astype(np.uint16), normalized=True)
        normal = b.accessor(np.tile(np.array([0, 0, 127], dtype=np.int8), (n, 1)), normalized=True)
        w8 = np.round(weights * 255).astype(np.uint8)
        w8[:, 0] = 255 - w8[:, 1]
        b.gltf["extensionsUsed"] = b.gltf["extensionsRequired"] = ["KHR_mesh_quantization"]
        return {"attributes": {"POSITION": pos, "TEXCOORD_0": uv, "NORMAL": normal,
                               "WEIGHTS_0": b.accessor(w8, normalized=True), "JOINTS_0": b.accessor(joints)},
                "indices": b.accessor(triangles.ravel().astype(np.uint8))}

    mesh, positions, triangles, weights = _read_strip(_write_strip_variant(tmp_path, build))
    np.testing.assert_array_equal(mesh.vertices, np.round(positions * 1000))
    np.testing.assert_allclose(mesh.wedge_attributes["TEXCOORD_0"], positions[:, :2] / 2, atol=1e-4)
    np.testing.assert_allclose(mesh.wedge_attributes["NORMAL"], [[0, 0, 1]] * len(positions))
    np.testing.assert_allclose(mesh.weights.sum(axis=1), 1.0)
    np.testing.assert_allclose(dense_weights(mesh.joints, mesh.weights, 2), weights[:, :2], atol=1 / 255)
    assert mesh.primitive_attribute_formats[0]["TEXCOORD_0"] == (5123, True)


@pytest.mark.parametrize("mode", [4, 5, 6])
@pytest.mark.parametrize("indexed", [True, False])
def test_strip_fan_and_non_indexed_triangles(tmp_path, mode, indexed):
    # A square fan / strip over 4 + 2 vertices; the reference triangles follow the spec's formulas.
    positions = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [-1, 1, 0], [-1, 0, 0]], dtype=np.float32)
    order = np.array([0, 1, 2, 3, 4, 5])
    expected = {4: [(0, 1, 2), (3, 4, 5)],
                5: [(0, 1, 2), (1, 3, 2), (2, 3, 4), (3, 5, 4)],
                6: [(1, 2, 0), (2, 3, 0), (3, 4, 0), (4, 5, 0)]}[mode]

    def build(b, *_):
        n = len(positions)
        joints = np.zeros((n, 4), dtype=np.uint8)
        weights = np.tile(np.array([1, 0, 0, 0], dtype=np.float32), (n, 1))
        prim = {"attributes": {"POSITION": b.accessor(positions, bounds=True), "JOINTS_0": b.accessor(joints),
                               "WEIGHTS_0": b.accessor(weights)}, "mode": mode}
        if indexed:
            prim["indices"] = b.accessor(order.astype(np.uint32))
        return prim

    mesh = read_gltf(_write_strip_variant(tmp_path, build)).meshes[0]
    np.testing.assert_array_equal(mesh.faces, expected)


def test_points_and_lines_primitives_are_kept_aside(tmp_path):
    def build(b, positions, triangles, joints, weights):
        return {"attributes": {"POSITION": b.accessor(positions, bounds=True), "JOINTS_0": b.accessor(joints),
                               "WEIGHTS_0": b.accessor(weights)}, "indices": b.accessor(triangles.ravel())}

    path = _write_strip_variant(tmp_path, build)
    gltf_json = read_gltf(path).gltf
    lines = dict(gltf_json["meshes"][0]["primitives"][0])
    lines.pop("indices")
    lines["mode"] = 1
    gltf_json["meshes"][0]["primitives"].insert(0, lines)
    path2 = tmp_path / "with_lines.glb"
    _rewrite_json(path, path2, gltf_json)
    mesh = read_gltf(path2).meshes[0]
    assert mesh.other_primitives == [0]
    assert set(mesh.face_primitive.tolist()) == {1}


def test_eight_influences_merge_joints_sets_and_duplicates(tmp_path):
    def build(b, positions, triangles, joints, weights):
        n = len(positions)
        j0 = np.tile(np.array([0, 1, 0, 1], dtype=np.uint8), (n, 1))        # joint 0 and 1 twice each
        w0 = np.tile(np.array([0.1, 0.2, 0.1, 0.2], dtype=np.float32), (n, 1))
        j1 = np.tile(np.array([1, 0, 0, 0], dtype=np.uint8), (n, 1))
        w1 = np.tile(np.array([0.4, 0.0, 0.0, 0.0], dtype=np.float32), (n, 1))
        return {"attributes": {"POSITION": b.accessor(positions, bounds=True), "JOINTS_0": b.accessor(j0),
                               "WEIGHTS_0": b.accessor(w0), "JOINTS_1": b.accessor(j1), "WEIGHTS_1": b.accessor(w1)},
                "indices": b.accessor(triangles.ravel())}

    mesh = read_gltf(_write_strip_variant(tmp_path, build)).meshes[0]
    assert mesh.joints.shape[1] == 2
    np.testing.assert_array_equal(mesh.joints[0], [1, 0])
    np.testing.assert_allclose(mesh.weights[0], [0.8, 0.2], atol=1e-6)
    assert any("merged" in line for line in mesh.report)


def test_weld_conflicting_weights_keeps_first(tmp_path):
    def build(b, positions, triangles, joints, weights):
        # Duplicate every vertex (a UV seam everywhere) and give the copies other weights.
        n = len(positions)
        pos2 = np.concatenate([positions, positions])
        j2 = np.concatenate([joints, joints])
        w2 = np.concatenate([weights, np.tile(np.array([0.5, 0.5, 0, 0], dtype=np.float32), (n, 1))])
        tris = np.concatenate([triangles[:6], triangles[6:] + n])
        uv = np.concatenate([pos2[:n, :2], pos2[n:, :2] + 5])
        return {"attributes": {"POSITION": b.accessor(pos2, bounds=True), "JOINTS_0": b.accessor(j2),
                               "WEIGHTS_0": b.accessor(w2), "TEXCOORD_0": b.accessor(uv)},
                "indices": b.accessor(tris.ravel())}

    mesh, positions, triangles, weights = _read_strip(_write_strip_variant(tmp_path, build))
    n = len(positions)
    assert len(mesh.vertices) == n and len(mesh.wedge_vertex) == 2 * n
    np.testing.assert_array_equal(mesh.wedge_vertex, np.tile(np.arange(n), 2))
    np.testing.assert_allclose(dense_weights(mesh.joints, mesh.weights, 2), weights[:, :2], atol=1e-7)
    assert f"welded {2 * n} stored vertices into {n}" in mesh.report
    differing = int(np.sum(np.abs(weights[:, 0] - 0.5) > 1e-6))
    assert f"{differing} welded vertices had differing weights; kept the first" in mesh.report
    # Wedges keep their own attributes: the seam copies have UVs shifted by 5.
    np.testing.assert_allclose(mesh.wedge_attributes["TEXCOORD_0"][n:] - mesh.wedge_attributes["TEXCOORD_0"][:n], 5)


@pytest.mark.parametrize("embed", [False, True])
def test_gltf_with_external_or_data_uri_buffer(tmp_path, embed):
    path = skinned_strip(tmp_path / "strip.gltf")
    if embed:
        path = skinned_strip(tmp_path / "strip_embedded.gltf")
        text = json.loads(path.read_text())
        bin_file = tmp_path / "strip_embedded data.bin"
        import base64

        text["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(
            bin_file.read_bytes()).decode()
        bin_file.unlink()
        path.write_text(json.dumps(text))
    asset = read_gltf(path)
    assert asset.meshes[0].faces.shape == (16, 3)
    assert asset.animations[0].name == "Bend"


def test_absent_inverse_bind_matrices_are_identity(tmp_path):
    path = tmp_path / "noibm.glb"
    positions, triangles, joints, weights = strip_geometry(2)
    b = Builder()
    b.gltf["meshes"] = [{"primitives": [{"attributes": {"POSITION": b.accessor(positions, bounds=True),
                                                        "JOINTS_0": b.accessor(joints),
                                                        "WEIGHTS_0": b.accessor(weights)},
                                         "indices": b.accessor(triangles.ravel())}]}]
    add_two_bone_rig(b, 0, animation=False, ibm=False)
    asset = read_gltf(b.finish_glb(path))
    np.testing.assert_array_equal(asset.skeletons[0].inverse_bind, np.tile(np.eye(4), (2, 1, 1)))
    assert asset.meshes[0].name == "mesh0"


# ---------------------------------------------------------------------------------------------- bad input

def _rewrite_json(source: Path, target: Path, gltf_json: dict) -> Path:
    """``source`` (.glb) with its JSON chunk replaced (BIN chunk kept)."""
    data = source.read_bytes()
    json_length = struct.unpack_from("<I", data, 12)[0]
    bin_part = data[20 + json_length:]
    text = json.dumps(gltf_json).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + bin_part
    target.write_bytes(b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body)
    return target


def _expect_error(path: Path, *fragments: str) -> None:
    digest = sha256(path) if path.exists() else None
    with pytest.raises(InputError) as info:
        read_gltf(path)
    message = str(info.value)
    for fragment in fragments:
        assert fragment.lower() in message.lower(), message
    if digest:
        assert sha256(path) == digest


def test_missing_file(tmp_path):
    _expect_error(tmp_path / "nothing.glb", "nothing.glb", "no such file")


def test_truncated_glb(tmp_path):
    whole = skinned_strip(tmp_path / "whole.glb").read_bytes()
    for cut in (10, 30, len(whole) // 2, len(whole) - 7):
        path = tmp_path / f"cut{cut}.glb"
        path.write_bytes(whole[:cut])
        _expect_error(path, f"cut{cut}.glb", "truncated")


def test_png_renamed_glb(tmp_path):
    path = tmp_path / "picture.glb"
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(100))
    _expect_error(path, "picture.glb", "not a glTF", "PNG")


def test_garbage_json(tmp_path):
    path = tmp_path / "broken.gltf"
    path.write_text('{"asset": {"version": "2.0"}, "meshes": [')
    _expect_error(path, "broken.gltf", "cannot be parsed")


def test_gltf_1_rejected(tmp_path):
    path = tmp_path / "old.gltf"
    path.write_text('{"asset": {"version": "1.0"}}')
    _expect_error(path, "not a glTF 2.0")


def test_no_skin(tmp_path):
    path = skinned_strip(tmp_path / "strip.glb")
    gltf_json = read_gltf(path).gltf
    for node in gltf_json["nodes"]:
        node.pop("skin", None)
    gltf_json.pop("skins")
    _expect_error(_rewrite_json(path, tmp_path / "unskinned.glb", gltf_json), "unskinned.glb", "no skinned mesh")


def test_draco_primitive(tmp_path):
    path = tmp_path / "draco.gltf"
    path.write_text(json.dumps({
        "asset": {"version": "2.0"}, "extensionsUsed": ["KHR_draco_mesh_compression"],
        "extensionsRequired": ["KHR_draco_mesh_compression"],
        "nodes": [{"mesh": 0, "skin": 0}, {"name": "j"}], "skins": [{"joints": [1]}],
        "meshes": [{"name": "squashed", "primitives": [{
            "attributes": {"POSITION": 0, "JOINTS_0": 1, "WEIGHTS_0": 2},
            "extensions": {"KHR_draco_mesh_compression": {"bufferView": 0,
                                                          "attributes": {"POSITION": 0, "JOINTS_0": 1,
                                                                         "WEIGHTS_0": 2}}}}]}],
        "accessors": [{"componentType": 5126, "count": 3, "type": "VEC3"},
                      {"componentType": 5121, "count": 3, "type": "VEC4"},
                      {"componentType": 5126, "count": 3, "type": "VEC4"}],
        "bufferViews": [{"buffer": 0, "byteLength": 4}],
        "buffers": [{"byteLength": 4, "uri": "data:application/octet-stream;base64,AAAAAA=="}]}))
    _expect_error(path, "draco.gltf", "'squashed'", "primitive 0", "KHR_draco_mesh_compression")


def test_joint_index_out_of_range(tmp_path):
    def build(b, positions, triangles, joints, weights):
        bad = joints.copy()
        bad[4, 1] = 7  # the skin has 2 joints
        return {"attributes": {"POSITION": b.accessor(positions, bounds=True), "JOINTS_0": b.accessor(bad),
                               "WEIGHTS_0": b.accessor(weights)}, "indices": b.accessor(triangles.ravel())}

    _expect_error(_write_strip_variant(tmp_path, build), "variant.glb", "joint index 7", "2 joints")


def test_nan_position(tmp_path):
    def build(b, positions, triangles, joints, weights):
        bad = positions.copy()
        bad[3, 1] = np.nan
        return {"attributes": {"POSITION": b.accessor(bad), "JOINTS_0": b.accessor(joints),
                               "WEIGHTS_0": b.accessor(weights)}, "indices": b.accessor(triangles.ravel())}

    _expect_error(_write_strip_variant(tmp_path, build), "variant.glb", "POSITION", "NaN", "stored vertex 3")


def test_accessor_out_of_buffer_range(tmp_path):
    path = skinned_strip(tmp_path / "strip.glb")
    gltf_json = read_gltf(path).gltf
    gltf_json["accessors"][gltf_json["meshes"][0]["primitives"][0]["attributes"]["POSITION"]]["count"] = 10_000
    _expect_error(_rewrite_json(path, tmp_path / "overrun.glb", gltf_json), "overrun.glb", "POSITION",
                  "out of its buffer range")


def test_index_out_of_range(tmp_path):
    def build(b, positions, triangles, joints, weights):
        bad = triangles.copy()
        bad[2, 2] = 999
        return {"attributes": {"POSITION": b.accessor(positions, bounds=True), "JOINTS_0": b.accessor(joints),
                               "WEIGHTS_0": b.accessor(weights)}, "indices": b.accessor(bad.ravel())}

    _expect_error(_write_strip_variant(tmp_path, build), "primitive 0", "index 999")


def test_skinned_mesh_without_weights(tmp_path):
    def build(b, positions, triangles, joints, weights):
        return {"attributes": {"POSITION": b.accessor(positions, bounds=True)}, "indices": b.accessor(triangles.ravel())}

    _expect_error(_write_strip_variant(tmp_path, build), "primitive 0", "JOINTS_0")


def test_missing_external_buffer(tmp_path):
    path = skinned_strip(tmp_path / "strip.gltf")
    (tmp_path / "strip data.bin").unlink()
    _expect_error(path, "buffer 0", "not found")


# ---------------------------------------------------------------------------------------------- fuzzing

def _mutations(document, rng):
    """A copy of ``document`` with one to three properties replaced by wrong-typed / out-of-range values."""
    import copy

    values = [None, -1, 0, 1, 7, 10**9, 2.5, "x", [], {}, [1], {"a": 1}, True, "VEC3", 5126]
    doc = copy.deepcopy(document)

    def paths(node, prefix=()):
        items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else []
        for key, value in items:
            yield prefix + (key,)
            yield from paths(value, prefix + (key,))

    for _ in range(rng.choice([1, 2, 3])):
        path = rng.choice(list(paths(doc)))
        parent = doc
        for key in path[:-1]:
            parent = parent[key]
        if isinstance(parent, dict) and rng.random() < 0.15:
            parent.pop(path[-1])
        else:
            parent[path[-1]] = rng.choice(values)
    return doc


def _read_pose_write(path: Path, out: Path) -> None:
    asset = read_gltf(path)
    for skin in asset.skeletons:
        skin_matrices(asset, skin, [(None, None)] + [(c.index, 0.7) for c in asset.animations])
    from skinlod.io import write_gltf

    write_gltf(asset, out, {m.mesh_index: [m.geometry()] * 2 for m in asset.meshes}, layout="lod_siblings",
               weights_type="u8")


def test_malformed_json_never_escapes_as_a_raw_exception(tmp_path):
    import random

    rng = random.Random(1)
    base = skinned_strip(tmp_path / "base.glb", interpolation="CUBICSPLINE")
    document = read_gltf(base).gltf
    for trial in range(150):
        path = _rewrite_json(base, tmp_path / "mutated.glb", _mutations(document, rng))
        try:
            _read_pose_write(path, tmp_path / "out.glb")
        except InputError:
            pass


def test_corrupted_bytes_never_escape_as_a_raw_exception(tmp_path):
    import random
    import warnings

    rng = random.Random(2)
    whole = skinned_strip(tmp_path / "base.glb").read_bytes()
    json_end = 20 + struct.unpack_from("<I", whole, 12)[0]
    for trial in range(150):
        data = bytearray(whole)
        for _ in range(rng.choice([1, 4, 16])):
            data[rng.randrange(json_end, len(data))] = rng.randrange(256)
        path = tmp_path / "flipped.glb"
        path.write_bytes(bytes(data))
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)  # NaN / overflow would mean silently bad numbers
            try:
                _read_pose_write(path, tmp_path / "out.glb")
            except InputError:
                pass


def test_absurd_count_without_buffer_view(tmp_path):
    path = skinned_strip(tmp_path / "strip.glb")
    gltf_json = read_gltf(path).gltf
    position = gltf_json["accessors"][gltf_json["meshes"][0]["primitives"][0]["attributes"]["POSITION"]]
    position.pop("bufferView")
    position["count"] = 10**9
    _expect_error(_rewrite_json(path, tmp_path / "huge.glb", gltf_json), "POSITION", "implausibly large")


def test_compact_influences_matches_a_per_vertex_reference():
    """The row-wise vectorised packing: duplicates summed in slot order, decreasing weight, ties by joint."""
    rng = np.random.default_rng(7)
    joints = rng.integers(0, 5, (300, 6))
    weights = np.round(rng.random((300, 6)) * (rng.random((300, 6)) > 0.3), 1)
    out_joints, out_weights, counts, duplicates = compact_influences(joints, weights)
    expected_duplicates = 0
    for row in range(len(joints)):
        merged: dict[int, float] = {}
        for j, w in zip(joints[row], weights[row]):
            if w > 0:
                expected_duplicates += int(j) in merged
                merged[int(j)] = merged.get(int(j), 0.0) + float(w)
        ranked = sorted(merged.items(), key=lambda item: (-item[1], item[0]))
        assert counts[row] == len(ranked)
        assert [int(j) for j in out_joints[row, :len(ranked)]] == [j for j, _ in ranked]
        assert out_weights[row, :len(ranked)].tolist() == [w for _, w in ranked]
        assert not out_weights[row, len(ranked):].any() and not out_joints[row, len(ranked):].any()
    assert duplicates == expected_duplicates and out_joints.dtype == np.int32

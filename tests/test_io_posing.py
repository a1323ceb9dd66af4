"""skinlod.io.posing.bone_matrices: parity with an independent linear-blend-skinning reference written here
(pygltflib + numpy only: its own accessor reading, TRS / quaternion code and keyframe sampling)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pygltflib
import pytest
from conftest import data_file
from synthetic_gltf import skinned_strip

from skinlod.io import read_gltf
from skinlod.io.posing import attached_joint, bone_matrices, rest_world_matrices, rigid_pose_matrices, skin_matrices

FILES = ["khronos/RiggedSimple.glb", "khronos/RiggedFigure.glb", "khronos/Fox.glb", "khronos/CesiumMan.glb",
         "orange_juice_games/male_base_mesh.glb", "threejs/RobotExpressive.glb", "rocketbox/Male_Adult_08.glb",
         "godot_tps_demo/red_robot.glb", "makehuman/MakeHuman_default_body.glb"]
MAX_CLIPS_PER_FILE = 4


# ---------------------------------------------------------------------------------------------- reference

class Reference:
    """Straightforward glTF skinning, one node / channel / key at a time."""

    DTYPES = {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
    WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
    SCALE = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0}

    def __init__(self, path: Path):
        self.gltf = pygltflib.GLTF2.load(str(path))
        self.blob = self.gltf.binary_blob()
        self.parent = {c: i for i, n in enumerate(self.gltf.nodes) for c in (n.children or [])}
        self.cache: dict[int, np.ndarray] = {}

    def array(self, index: int) -> np.ndarray:
        if index not in self.cache:
            self.cache[index] = self._decode(index)
        return self.cache[index]

    def _decode(self, index: int) -> np.ndarray:
        acc = self.gltf.accessors[index]
        assert acc.sparse is None, "the reference reads dense accessors only"
        view = self.gltf.bufferViews[acc.bufferView]
        dtype = np.dtype(self.DTYPES[acc.componentType])
        width = self.WIDTH[acc.type]
        element = dtype.itemsize * width
        stride = view.byteStride or element
        start = (view.byteOffset or 0) + (acc.byteOffset or 0)
        raw = np.frombuffer(self.blob, np.uint8, count=stride * (acc.count - 1) + element, offset=start)
        raw = np.concatenate([raw, np.zeros(stride - element, np.uint8)]).reshape(acc.count, stride)[:, :element]
        out = raw.copy().view(dtype).astype(np.float64).reshape(acc.count, width)
        if acc.normalized:
            out = np.maximum(out / self.SCALE[acc.componentType], -1.0)
        return out

    @staticmethod
    def rotation(q) -> np.ndarray:
        x, y, z, w = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
        v = np.array([x, y, z])
        cross = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
        return (w * w - v @ v) * np.eye(3) + 2 * np.outer(v, v) + 2 * w * cross

    @staticmethod
    def slerp(a, b, u):
        a, b = np.asarray(a) / np.linalg.norm(a), np.asarray(b) / np.linalg.norm(b)
        d = float(a @ b)
        if d < 0:
            b, d = -b, -d
        if d > 1 - 1e-12:
            return a + u * (b - a)
        angle = math.acos(min(d, 1.0))
        return (math.sin((1 - u) * angle) * a + math.sin(u * angle) * b) / math.sin(angle)

    def sample(self, sampler, path: str, t: float) -> np.ndarray:
        times = self.array(sampler.input)[:, 0]
        values = self.array(sampler.output)
        if sampler.interpolation == "CUBICSPLINE":
            pytest.fail("the reference sampler does not implement CUBICSPLINE (no data file uses it): add it "
                        "before testing a file that does")
        if t <= times[0]:
            return values[0]
        if t >= times[-1]:
            return values[len(times) - 1]
        k = int(np.searchsorted(times, t, side="right")) - 1
        if sampler.interpolation == "STEP":
            return values[k]
        u = (t - times[k]) / (times[k + 1] - times[k])
        if path == "rotation":
            return self.slerp(values[k], values[k + 1], u)
        return (1 - u) * values[k] + u * values[k + 1]

    def local(self, node_index: int, overrides: dict) -> np.ndarray:
        node = self.gltf.nodes[node_index]
        if node.matrix is not None and not overrides:
            return np.array(node.matrix, dtype=np.float64).reshape(4, 4).T
        t = overrides.get("translation", node.translation or [0, 0, 0])
        r = overrides.get("rotation", node.rotation or [0, 0, 0, 1])
        s = overrides.get("scale", node.scale or [1, 1, 1])
        out = np.eye(4)
        out[:3, :3] = self.rotation(r) @ np.diag(s)
        out[:3, 3] = t
        return out

    def joint_matrices(self, skin_index: int, animation: int | None, t: float | None) -> np.ndarray:
        world = self.world_function(animation, t)
        skin = self.gltf.skins[skin_index]
        ibm = self.array(skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
        return np.stack([world(j) @ ibm[b] for b, j in enumerate(skin.joints)])

    def world_function(self, animation: int | None, t: float | None):
        """node index -> its world matrix in the pose (animation, t)."""
        overrides: dict[int, dict] = {}
        if animation is not None:
            anim = self.gltf.animations[animation]
            for channel in anim.channels:
                if channel.target.path in ("translation", "rotation", "scale"):
                    sampler = anim.samplers[channel.sampler]
                    overrides.setdefault(channel.target.node, {})[channel.target.path] = \
                        self.sample(sampler, channel.target.path, t)
        cache: dict[int, np.ndarray] = {}

        def world(n):
            if n not in cache:
                here = self.local(n, overrides.get(n, {}))
                cache[n] = world(self.parent[n]) @ here if n in self.parent else here
            return cache[n]

        return world

    def skinned_primitives(self):
        """(skin, positions (n,3), joints (n,s), normalised weights (n,s)) per triangle primitive of each
        skinned mesh, in file order (the same wedge order as skinlod's)."""
        seen = set()
        for node in self.gltf.nodes:
            if node.mesh is None or node.skin is None or node.mesh in seen:
                continue
            seen.add(node.mesh)
            for prim in self.gltf.meshes[node.mesh].primitives:
                a = prim.attributes
                joints = [self.array(getattr(a, f"JOINTS_{i}")) for i in range(4) if getattr(a, f"JOINTS_{i}", None)
                          is not None]
                weights = [self.array(getattr(a, f"WEIGHTS_{i}")) for i in range(4)
                           if getattr(a, f"WEIGHTS_{i}", None) is not None]
                w = np.concatenate(weights, axis=1)
                yield node.mesh, node.skin, self.array(a.POSITION), np.concatenate(joints, axis=1).astype(int), \
                    w / w.sum(axis=1, keepdims=True)

    @staticmethod
    def deform(positions, joints, weights, matrices):
        homogeneous = np.concatenate([positions, np.ones((len(positions), 1))], axis=1)
        out = np.zeros((len(positions), 4))
        for slot in range(joints.shape[1]):
            out += weights[:, slot, None] * np.einsum("nij,nj->ni", matrices[joints[:, slot]], homogeneous)
        return out[:, :3]


def frames(clips, rng_max: int = MAX_CLIPS_PER_FILE):
    """(animation index, time) at start, middle, end of the first clips, plus one before / after the range."""
    out = [(None, None)]
    for clip in clips[:rng_max]:
        out += [(clip.index, clip.start), (clip.index, clip.start + 0.37 * clip.duration),
                (clip.index, clip.end), (clip.index, clip.start - 1.0), (clip.index, clip.end + 1.0)]
    return out


# ---------------------------------------------------------------------------------------------- parity

@pytest.mark.parametrize("relative", FILES)
def test_bone_matrices_match_independent_reference(relative):
    path = data_file(relative)
    asset = read_gltf(path)
    reference = Reference(path)
    poses = frames(asset.animations)
    by_mesh: dict[int, list] = {}
    for mesh_index, skin, positions, joints, weights in reference.skinned_primitives():
        by_mesh.setdefault(mesh_index, []).append((skin, positions, joints, weights))
    for mesh in asset.meshes:
        parts = by_mesh[mesh.mesh_index]
        positions = np.concatenate([p[1] for p in parts])
        width = max(p[2].shape[1] for p in parts)
        joints = np.concatenate([np.pad(p[2], ((0, 0), (0, width - p[2].shape[1]))) for p in parts])
        weights = np.concatenate([np.pad(p[3], ((0, 0), (0, width - p[3].shape[1]))) for p in parts])
        diagonal = np.linalg.norm(np.ptp(positions, axis=0))
        ours_all = skin_matrices(asset, mesh.skin_index, poses)
        # The same wedges as skinlod's welded data, except where welding merged differing weights.
        dense_ref = np.zeros((len(positions), len(asset.skeletons[mesh.skin_index].joint_nodes)))
        np.add.at(dense_ref, (np.repeat(np.arange(len(positions)), width), joints.ravel()), weights.ravel())
        dense_ours = np.zeros_like(dense_ref)
        vj, vw = mesh.joints[mesh.wedge_vertex], mesh.weights[mesh.wedge_vertex]
        np.add.at(dense_ours, (np.repeat(np.arange(len(positions)), vj.shape[1]), vj.ravel()), vw.ravel())
        consistent = np.abs(dense_ref - dense_ours).max(axis=1) < 1e-6
        assert consistent.mean() > 0.9
        for pose, ours in zip(poses, ours_all):
            expected = reference.deform(positions, joints, weights, reference.joint_matrices(mesh.skin_index, *pose))
            # 1) our bone matrices, the reference's per-stored-vertex weights
            got = reference.deform(positions, joints, weights, ours)
            assert np.abs(got - expected).max() <= 1e-5 * diagonal, (mesh.name, pose)
            # 2) our welded vertices / joints / weights / matrices, compared at every wedge
            welded = reference.deform(mesh.vertices, mesh.joints, mesh.weights, ours)[mesh.wedge_vertex]
            assert np.abs(welded - expected)[consistent].max() <= 1e-5 * diagonal, (mesh.name, pose)


def test_rest_pose_reproduces_bind_positions_up_to_rigid_motion():
    """Data README: skinning with the rest node transforms gives the stored positions back (Fox)."""
    asset = read_gltf(data_file("khronos/Fox.glb"))
    mesh = asset.meshes[0]
    rest = Reference.deform(mesh.vertices, mesh.joints, mesh.weights, bone_matrices(asset, 0))
    edges = mesh.faces[:, [0, 1]]
    ratio = np.linalg.norm(rest[edges[:, 0]] - rest[edges[:, 1]], axis=1) / \
        np.linalg.norm(mesh.vertices[edges[:, 0]] - mesh.vertices[edges[:, 1]], axis=1)
    np.testing.assert_allclose(ratio, 1.0, atol=1e-4)


# ---------------------------------------------------------------------------------------------- sampling

def _elbow_angle(matrices: np.ndarray) -> float:
    """Rotation angle about z of bone 1 (the elbow) in degrees, from its skinning matrix."""
    m = matrices[1]
    return math.degrees(math.atan2(m[1, 0], m[0, 0]))


def test_linear_rotation_is_slerp_on_the_shortest_path(tmp_path):
    asset = read_gltf(skinned_strip(tmp_path / "strip.glb"))
    # Keys 0, 90, 200 degrees at t = 0, 1, 2: 200 deg is the same as -160 deg, reached the short way
    # (from 90 deg through 180 deg) after q -> -q: the midpoint is 90 + 55 = 145 deg. (Keys are float32.)
    assert _elbow_angle(bone_matrices(asset, 0, "Bend", 0.5)) == pytest.approx(45.0, abs=1e-5)
    assert _elbow_angle(bone_matrices(asset, 0, "Bend", 1.5)) == pytest.approx(145.0, abs=1e-5)
    # Clamped outside the keys.
    assert _elbow_angle(bone_matrices(asset, 0, "Bend", -3.0)) == pytest.approx(0.0, abs=1e-5)
    assert _elbow_angle(bone_matrices(asset, 0, 0, 9.0)) == pytest.approx(-160.0, abs=1e-5)


def test_step_translation(tmp_path):
    asset = read_gltf(skinned_strip(tmp_path / "strip.glb"))
    for t, y in [(0.0, 0.0), (0.99, 0.0), (1.0, 1.0), (1.7, 1.0), (2.5, 2.0)]:
        root = bone_matrices(asset, 0, "Bend", t)[0]
        assert root[1, 3] == pytest.approx(y), t


def test_cubicspline_hermite(tmp_path):
    asset = read_gltf(skinned_strip(tmp_path / "strip.glb", interpolation="CUBICSPLINE"))
    # Translation keys y = 0, 1, 2 with in-tangent 0.1 and out-tangent -0.1 (per unit time) at every key:
    # p(u) = h00 p0 + h10 dt m0 + h01 p1 + h11 dt m1 with m0 = out(k) = -0.1, m1 = in(k+1) = 0.1.
    u = 0.25
    h00, h10, h01, h11 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u, -2 * u**3 + 3 * u**2, u**3 - u**2
    expected = h00 * 1.0 + h10 * (-0.1) + h01 * 2.0 + h11 * 0.1
    assert bone_matrices(asset, 0, "Bend", 1.25)[0][1, 3] == pytest.approx(expected, abs=1e-6)
    # Rotation stays a rotation (normalised after the spline).
    linear = bone_matrices(asset, 0, "Bend", 0.6)[1][:3, :3]
    np.testing.assert_allclose(linear @ linear.T, np.eye(3), atol=1e-6)


def test_rest_pose_and_vectorised_batches_agree(tmp_path):
    asset = read_gltf(skinned_strip(tmp_path / "strip.glb"))
    rest = bone_matrices(asset, 0)
    np.testing.assert_allclose(rest, np.tile(np.eye(4), (2, 1, 1)), atol=1e-12)
    poses = [("Bend", 0.3), (None, None), (0, 1.7), ("Bend", None)]
    batch = skin_matrices(asset, 0, poses)
    assert batch.shape == (4, 2, 4, 4)
    for pose, matrices in zip(poses, batch):
        np.testing.assert_allclose(matrices, bone_matrices(asset, 0, *pose), atol=1e-12)


def test_unknown_animation_and_skin_are_input_errors(tmp_path):
    from skinlod.errors import InputError

    asset = read_gltf(skinned_strip(tmp_path / "strip.glb"))
    with pytest.raises(InputError, match="no animation named 'Walk'.*'Bend'"):
        bone_matrices(asset, 0, "Walk", 0.0)
    with pytest.raises(InputError, match="animation 3 does not exist"):
        bone_matrices(asset, 0, 3, 0.0)
    with pytest.raises(InputError, match="skin 5"):
        bone_matrices(asset, 5)


def test_rigid_parts_move_with_the_joint_that_carries_them():
    """RobotExpressive's rigid parts, posed from their joint's skinning matrix, land where the
    reference's node hierarchy puts them, in every sampled frame; at rest they are at their rest place."""
    path = data_file("threejs/RobotExpressive.glb")
    asset = read_gltf(path)
    reference = Reference(path)
    poses = frames(asset.animations)
    assert len(asset.rigid_meshes) == 12
    for mesh in asset.rigid_meshes:
        node = int(mesh.node_indices[0])
        carrier = attached_joint(asset, node)
        assert carrier is not None, mesh.name
        skin, bone = carrier
        ours = rigid_pose_matrices(asset, node, skin_matrices(asset, skin, poses), skin, bone)
        homogeneous = np.concatenate([mesh.vertices, np.ones((len(mesh.vertices), 1))], axis=1)
        rest = rest_world_matrices(asset, [node])[0]
        scale = np.linalg.norm(np.ptp(homogeneous @ rest.T, axis=0)[:3])
        for pose, matrix in zip(poses, ours):
            expected = homogeneous @ reference.world_function(*pose)(node).T
            assert np.abs(homogeneous @ matrix.T - expected).max() <= 1e-6 * scale, (mesh.name, pose)
        at_rest = rigid_pose_matrices(asset, node, skin_matrices(asset, skin, [(None, None)]), skin, bone)[0]
        np.testing.assert_allclose(at_rest, rest, atol=1e-9 * np.abs(rest).max())

"""three.js as a real client of skinlod's output (tools/three_pose.mjs: GLTFLoader, AnimationMixer and
its CPU skinning, in Node): the LOD files animate in three.js exactly as skinlod poses them, they stay
close to the original as three.js draws it, and an MSFT_lod file shows level 0 only.

Distances are in % of the original's rest bounding-box diagonal; the surface error is the two-sided
RMS of skinlod.evaluate.surface_distance between triangle soups (corners at three.js's positions).
"""
from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from skinlod.io import posing
from conftest import data_file, require_node_package

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / "tools" / "three_pose.mjs"


@pytest.fixture(autouse=True, scope="module")
def _three():
    """node and three from tools/ (conftest's rule when missing)."""
    require_node_package("three")


def three_pose(path: Path, clip: int, time: float) -> dict[int, np.ndarray]:
    """glTF mesh index -> (stored vertices, 3) world positions as three.js skins them (primitives in order)."""
    proc = subprocess.run(["node", str(SCRIPT), str(path), str(clip), str(time)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    parts: dict[int, list] = {}
    for entry in sorted(json.loads(proc.stdout)["meshes"], key=lambda e: (e["mesh"], e["primitive"])):
        parts.setdefault(entry["mesh"], []).append(np.array(entry["positions"]).reshape(-1, 3))
    return {mesh: np.concatenate(p) for mesh, p in parts.items()}


def diagonal(mesh) -> float:
    used = mesh.vertices[np.unique(mesh.faces)]
    return float(np.linalg.norm(used.max(axis=0) - used.min(axis=0)))


def soup(positions: np.ndarray, mesh):
    corners = positions[mesh.face_wedges.ravel()]
    return corners, np.arange(len(corners)).reshape(-1, 3)


FRAMES = [(-1, 0.0), (0, 0.3), (0, 0.7)]  # rest, then fractions of clip 0's duration


@pytest.fixture(scope="module", params=[("khronos/CesiumMan.glb", "0.25", "float"),
                                        ("rocketbox/Male_Adult_08.glb", "0.25", "u8")],
                ids=["CesiumMan", "Male_Adult_08-u8"])
def lod_file(request, tmp_path_factory):
    from skinlod.cli import main

    source = data_file(request.param[0])
    folder = tmp_path_factory.mktemp("three")
    common = ["--ratios", request.param[1], "--weights-type", request.param[2], "-q"]
    assert main(["lod", str(source), "-o", str(folder / "lod.glb"), *common]) == 0
    # the rest-pose baseline at the same triangle count (the engines' rule: surviving vertices' weights)
    assert main(["lod", str(source), "-o", str(folder / "static.glb"), "--method", "static", *common]) == 0
    return source, folder / "lod_LOD1.glb", folder / "static_LOD1.glb"


# Measured (max over vertices, per frame): CesiumMan 0.6-1.3e-5 %, Male_Adult_08 (u8 weights) 0.2-0.8e-5 %.
def test_three_js_poses_the_lod_as_skinlod_does(lod_file):
    from skinlod.io import read_gltf
    from skinlod.render import posed_positions

    _, path, _ = lod_file
    asset = read_gltf(path)
    clip = asset.animations[0]
    for index, t in FRAMES:
        time = 0.0 if index < 0 else clip.start + t * clip.duration
        theirs = three_pose(path, index, time)
        for mesh in asset.meshes:
            matrices = posing.bone_matrices(asset, mesh.skin_index) if index < 0 else \
                posing.bone_matrices(asset, mesh.skin_index, index, time)
            ours = posed_positions(mesh, mesh.geometry(), matrices)[mesh.wedge_vertex]
            gap = 100 * np.abs(theirs[mesh.mesh_index] - ours).max() / diagonal(mesh)
            print(f"{path.name} {mesh.name} frame {index}:{t}: three.js - skinlod {gap:.2e} %")
            assert gap < 1e-4, (mesh.name, index, time, gap)


# Measured at 25 % (rest, 30 %, 70 % of clip 0), in %: skinlod / --method static (rest-pose QEM, same count)
#   CesiumMan      0.0245 / 0.0305, 0.0293 / 0.1341, 0.0288 / 0.1358
#   Male_Adult_08  0.0513 / 0.0520, 0.0450 / 0.0608, 0.0443 / 0.0592
# Bounds: 1.5x each measured value; in the posed frames at most halfway from the measured ratio to static
# (0.22 / 0.74) to 1.
THREE_MEASURED = {"CesiumMan": ([0.0245, 0.0293, 0.0288], 0.22), "Male_Adult_08": ([0.0513, 0.0450, 0.0443], 0.74)}


def test_lod_stays_close_to_the_original_as_three_js_draws_both(lod_file):
    from skinlod.evaluate import surface_distance
    from skinlod.io import read_gltf

    source, path, static_path = lod_file
    original, lod, static = read_gltf(source), read_gltf(path), read_gltf(static_path)
    measured, ratio = THREE_MEASURED[source.stem]
    clip = original.animations[0]
    for (index, t), bound in zip(FRAMES, measured, strict=True):
        time = 0.0 if index < 0 else clip.start + t * clip.duration
        a = three_pose(source, index, time)
        for name, level, level_path in (("skinlod", lod, path), ("static", static, static_path)):
            b = three_pose(level_path, index, time)
            for mesh, simplified in zip(original.meshes, level.meshes, strict=True):
                rms = surface_distance(soup(a[mesh.mesh_index], mesh), soup(b[simplified.mesh_index], simplified),
                                       samples=20000, rng=1)["rms"]
                percent = 100 * rms / diagonal(mesh)
                print(f"{source.name} {name} frame {index}:{t}: {percent:.4f} %")
                if name == "skinlod":
                    ours = percent
                    assert percent <= 1.5 * bound, (source.name, index, t, percent, bound)
                elif index >= 0:
                    assert ours <= (1 + ratio) / 2 * percent, (source.name, index, t, ours, percent)


def test_three_js_draws_level_0_of_an_msft_lod_file(tmp_path):
    """--layout single: three.js has no MSFT_lod, and the coarser levels are outside the scene graph,
    so it draws exactly the original's meshes (level 0), not every level on top of each other."""
    from skinlod.cli import main
    from skinlod.io import read_gltf

    source = data_file("khronos/Fox.glb")
    out = tmp_path / "fox_lods.glb"
    assert main(["lod", str(source), "-o", str(out), "--ratios", "0.5,0.2", "--layout", "single", "-q"]) == 0
    drawn = three_pose(out, 0, 0.5)
    lod = read_gltf(out)
    assert len(lod.meshes) == 3  # the file holds all three levels
    # One mesh drawn, level 0 (its vertex count). The skeleton's nodes are in both of the file's scenes
    # (the LOD scene needs them), and three.js loses the mesh index of such reused nodes: key -1.
    assert len(drawn) == 1
    assert len(next(iter(drawn.values()))) == len(read_gltf(source).meshes[0].wedge_vertex)


@pytest.fixture(scope="module")
def bone_lod_files(tmp_path_factory):
    """Bone LOD: Male_Adult_08 at 25 % / 10 % with 40 / 20 of its 80 joints, one file per level."""
    from skinlod.cli import main

    source = data_file("rocketbox/Male_Adult_08.glb")
    out = tmp_path_factory.mktemp("three_bones") / "male.glb"
    assert main(["lod", str(source), "-o", str(out), "--ratios", "0.25,0.1", "--max-joints", "40,20",
                 "--poses", "anim:8", "-q"]) == 0
    return source, [out.with_name(f"male_LOD{i}.glb") for i in (1, 2)]


# Measured (max over vertices, per frame): 0.2-0.8e-5 % at both levels.
def test_three_js_animates_every_level_with_its_reduced_skin(bone_lod_files):
    """Each level's skin lists only its joints; three.js skins it with those (fewer matrices) and lands
    where skinlod puts the level with the WHOLE skeleton (the level's joints mapped back by node)."""
    from skinlod.io import read_gltf
    from skinlod.render import posed_positions

    source, paths = bone_lod_files
    original = read_gltf(source)
    full = original.skeletons[original.meshes[0].skin_index]
    bone_of_node = {int(node): b for b, node in enumerate(full.joint_nodes)}
    clip = original.animations[0]
    for path, budget in zip(paths, (40, 20)):
        lod = read_gltf(path)
        mesh = lod.meshes[0]
        reduced = lod.skeletons[mesh.skin_index]
        assert reduced.bone_count == budget
        to_full = np.array([bone_of_node[int(n)] for n in reduced.joint_nodes])
        geometry = mesh.geometry()
        geometry.joints = to_full[mesh.joints]
        for index, t in FRAMES:
            time = 0.0 if index < 0 else clip.start + t * clip.duration
            theirs = three_pose(path, index, time)[mesh.mesh_index]
            matrices = posing.bone_matrices(original, full.skin_index) if index < 0 else \
                posing.bone_matrices(original, full.skin_index, index, time)
            ours = posed_positions(mesh, geometry, matrices)[mesh.wedge_vertex]
            gap = 100 * np.abs(theirs - ours).max() / diagonal(mesh)
            print(f"{path.name} ({budget} joints) frame {index}:{t}: three.js - skinlod {gap:.2e} %")
            assert gap < 1e-4, (path.name, index, time, gap)

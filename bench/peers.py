"""The peers of the defaults table, each simplifying EVERY mesh of the file (skinned and rigid) at a ratio.

    static_transfer_levels(asset, ratios)       # OpenMesh DecimaterT + ModQuadricT (skinlod._core.stock_decimate)
    meshopt_transfer_levels(asset, ratios)      # meshoptimizer's meshopt_simplify (PyPI meshoptimizer)
    gltfpack_levels(path, ratios, asset, scene) # gltfpack -si R (-sa where -si stops above the budget)

The first two are rest-pose simplifiers that know nothing of the skin: each skinned mesh's level gets
weights by closest-point transfer from the original surface, 4 influences
(skinlod.baselines.transfer_weights); a rigid mesh's level stays on its node. Each mesh is taken to
round(ratio x its triangles) (at least 1), on the welded positions skinlod's reader gives (UV and normal
seams welded: these peers see positions only). They return per ratio {("skinned" | "rigid", mesh index):
(vertices, faces, joints, weights)}, what scoring.asset_parts takes. gltfpack runs on the file as a whole
and merges and renames meshes; its levels come back as scene parts (scoring.Arrays) directly.
"""
from __future__ import annotations

import shutil
import subprocess
import tempfile
from importlib import metadata
from pathlib import Path

import numpy as np

import scoring
from common import REPO

GLTFPACK = REPO / "tools" / "node_modules" / "gltfpack" / "cli.js"
GLTFPACK_SLACK = 1.25  # a peer counts where it lands at most this far above the budget
# meshopt_simplify as a user calls it for a triangle budget: no option flag (no SIMPLIFY_LOCK_BORDER: open
# borders are kept by the library's own vertex classification, no more), and a target error of 1.0 (of
# the mesh's extent) so that the index count, not the error bound, decides where it stops.
MESHOPT_OPTIONS = {"options": 0, "target_error": 1.0}


def _target(ratio: float, faces: int) -> int:
    return max(1, int(round(ratio * faces)))


def _rest_levels(asset, ratios, simplify) -> list[dict]:
    """Per ratio the levels of every mesh by ``simplify(vertices, faces, target) -> (vertices, faces)``."""
    from skinlod.baselines import transfer_weights

    out = []
    for r in ratios:
        level = {}
        for m in asset.meshes:
            v, f = simplify(m.vertices, m.faces, _target(r, len(m.faces)))
            j, w = transfer_weights(m.vertices, m.faces, m.joints, m.weights, v, 4)
            level[("skinned", m.mesh_index)] = (v, f, j, w)
        for m in asset.rigid_meshes:
            if len(m.faces):
                level[("rigid", m.mesh_index)] = (*simplify(m.vertices, m.faces, _target(r, len(m.faces))), None, None)
        out.append(level)
    return out


def stock_decimate(vertices, faces, target: int):
    from skinlod import _core

    level = _core.stock_decimate(vertices, faces, target)
    return level["vertices"], level["faces"]


def meshopt_simplify(vertices, faces, target: int):
    """meshopt_simplify to ``target`` triangles (MESHOPT_OPTIONS); the kept vertices, compacted."""
    import meshoptimizer

    indices = np.ascontiguousarray(np.asarray(faces).ravel(), dtype=np.uint32)
    destination = np.zeros(len(indices), dtype=np.uint32)
    count = meshoptimizer.simplify(destination, indices, np.ascontiguousarray(vertices, dtype=np.float32),
                                   target_index_count=3 * target, **MESHOPT_OPTIONS)
    kept = destination[:count].astype(np.int64).reshape(-1, 3)
    used, compact = np.unique(kept, return_inverse=True)
    return np.asarray(vertices, dtype=np.float64)[used], compact.reshape(-1, 3)


def meshopt_version() -> str:
    try:
        return f"meshoptimizer {metadata.version('meshoptimizer')} (PyPI)"
    except metadata.PackageNotFoundError:
        return "not installed"


def static_transfer_levels(asset, ratios) -> list[dict]:
    """Rest-pose QEM (OpenMesh stock decimater) + closest-point weight transfer, 4 influences."""
    return _rest_levels(asset, ratios, stock_decimate)


def meshopt_transfer_levels(asset, ratios) -> list[dict]:
    """meshoptimizer's simplifier (rest pose, MESHOPT_OPTIONS) + closest-point weight transfer, 4 influences."""
    return _rest_levels(asset, ratios, meshopt_simplify)


def packed_parts(scene: scoring.Scene, asset, packed) -> list[scoring.Arrays]:
    """gltfpack's output in ``scene``'s channels: a skinned mesh on the skin with the same joint names (the
    same inverse binds where skins share joints), its bones mapped by name; a rigid mesh at each of its
    nodes, carried by the joint of the same name as its carrier in gltfpack's file."""
    node_by_name = {n.get("name"): i for i, n in enumerate(asset.gltf["nodes"]) if n.get("name")}
    packed_names = [n.get("name") for n in packed.gltf["nodes"]]
    parts = []
    for pm in packed.meshes:
        theirs = packed.skeletons[pm.skin_index]
        choices = [s for s, sk in sorted(asset.skeletons.items()) if set(sk.joint_names) == set(theirs.joint_names)]
        if not choices:
            raise ValueError(f"gltfpack's mesh {pm.name!r} is skinned to joints the original has not")

        def same_binds(s):
            ours = {n: k for k, n in enumerate(asset.skeletons[s].joint_names)}
            order = [ours[n] for n in theirs.joint_names]
            return np.allclose(asset.skeletons[s].inverse_bind[order], theirs.inverse_bind, atol=1e-6)

        skin = next((s for s in choices if same_binds(s)), choices[0])
        ours = {n: k for k, n in enumerate(asset.skeletons[skin].joint_names)}
        remap = np.array([ours[n] for n in theirs.joint_names]) + scene.skin_offset[skin]
        parts.append((pm.vertices, pm.faces, remap[pm.joints], pm.weights))
    for pm in packed.rigid_meshes:
        for node in pm.node_indices:
            parts.append(scoring.rigid_instance(scene, packed, node, pm.vertices, pm.faces,
                                                joint_node_of=lambda j: node_by_name.get(packed_names[j])))
    return parts


def gltfpack_levels(path: Path, ratios, asset, scene: scoring.Scene, triangles: int) -> dict | str:
    """ratio -> (scene parts, flags) of ``gltfpack -si R -noq`` on the file, or ``-si R -sa`` where -si alone
    stops above GLTFPACK_SLACK x the budget (it keeps UV seams and borders: the Fox stops at 418 of 576
    triangles at any ratio), so that the peer is at the same count; a message when gltfpack is missing."""
    from skinlod.io import read_gltf

    node = shutil.which("node")
    if node is None or not GLTFPACK.exists():
        return "node or tools/node_modules/gltfpack missing"
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for r in ratios:
            for flags in (["-si", str(r)], ["-si", str(r), "-sa"]):
                target = Path(tmp) / f"gp_{r}.glb"
                proc = subprocess.run([node, str(GLTFPACK), "-i", str(path), "-o", str(target), *flags, "-noq"],
                                      capture_output=True, text=True)
                if proc.returncode != 0:
                    return f"gltfpack failed: {proc.stderr.strip()[-300:]}"
                parts = packed_parts(scene, asset, read_gltf(target))
                if sum(len(p[1]) for p in parts) <= GLTFPACK_SLACK * r * triangles:
                    break
            out[r] = (parts, " ".join(f for f in flags if f.startswith("-")))
    return out

"""Issue 5: morph targets survive `skinlod lod` (RobotExpressive), and the materials of a
multi-primitive skinned mesh keep their primitives without cracks between them (Rocketbox male).

Surface errors are two-sided RMS distances (skinlod.evaluate.surface_distance) between triangle
soups, in % of the original mesh's bounding-box diagonal. A soup deformed by target t with weight 1
places every corner at its vertex plus the delta of the corner's wedge, as a glTF viewer does.
"""
from __future__ import annotations

import numpy as np
import pytest

from conftest import data_file, validator_report


def morphed_soup(mesh, target: int | None):
    corners = mesh.vertices[mesh.faces].reshape(-1, 3).copy()
    if target is not None:
        corners += np.nan_to_num(mesh.morph_targets[target]["POSITION"][mesh.face_wedges.ravel()])
    return corners, np.arange(len(corners)).reshape(-1, 3)


def rms_percent(a, b, diagonal: float) -> float:
    from skinlod.evaluate import surface_distance

    return 100.0 * surface_distance(a, b, samples=20000, rng=1)["rms"] / diagonal


@pytest.fixture(scope="module")
def robot_lods(tmp_path_factory):
    from skinlod.cli import main
    from skinlod.io import read_gltf

    source = data_file("threejs/RobotExpressive.glb")
    out = tmp_path_factory.mktemp("robot") / "robot.glb"
    assert main(["lod", str(source), "-o", str(out), "--ratios", "0.5,0.25", "-q"]) == 0
    paths = [out.with_name(f"robot_LOD{i}.glb") for i in range(3)]
    return read_gltf(source), paths


def test_robot_morph_targets_keep_count_order_and_validate(robot_lods):
    from skinlod.io import read_gltf
    original, paths = robot_lods
    with_targets = [i for i, m in enumerate(original.gltf["meshes"]) if any("targets" in p for p in m["primitives"])]
    assert with_targets
    for path in paths:
        lod = read_gltf(path)
        for index in with_targets:
            before, after = original.gltf["meshes"][index], lod.gltf["meshes"][index]
            want = {len(p["targets"]) for p in before["primitives"]}
            assert {len(p.get("targets", [])) for p in after["primitives"]} == want, path.name
            assert after.get("weights") == before.get("weights")
            assert (after.get("extras") or {}).get("targetNames") == (before.get("extras") or {}).get("targetNames")
            # each target keeps which attributes it moves, per primitive, in order
            names = [sorted(t) for p in after["primitives"] for t in p["targets"]]
            assert names == [sorted(t) for p in before["primitives"][:1] for t in p["targets"]] * len(after["primitives"])
        result = validator_report(path)
        assert result["errors"] == 0, [m for m in result["messages"] if m.startswith("error")][:5]


# Measured (Head, 810 triangles, 3 targets): morphed LOD vs morphed original / rest LOD vs rest original
#   LOD1 (406 triangles): 0.150, 0.182, 0.154 / 0.168;  unmorphed LOD vs morphed original 0.50, 1.53, 0.52
#   LOD2 (204 triangles): 0.763, 0.841, 0.763 / 0.812;  unmorphed LOD vs morphed original 0.82, 1.83, 0.85
def test_robot_morph_weight_one_deforms_the_lod_like_the_original(robot_lods):
    from skinlod.io import read_gltf

    original, paths = robot_lods
    head = next(m for m in original.all_meshes if m.morph_targets)
    diagonal = float(np.linalg.norm(np.ptp(head.vertices, axis=0)))
    for level, path in enumerate(paths[1:], start=1):
        lod = read_gltf(path).mesh(head.mesh_index)
        assert len(lod.morph_targets) == len(head.morph_targets)
        rest = rms_percent(morphed_soup(head, None), morphed_soup(lod, None), diagonal)
        for t in range(len(head.morph_targets)):
            morphed = rms_percent(morphed_soup(head, t), morphed_soup(lod, t), diagonal)
            ignored = rms_percent(morphed_soup(head, t), morphed_soup(lod, None), diagonal)
            print(f"LOD{level} target {t}: morphed {morphed:.3f} % (rest {rest:.3f} %, target ignored {ignored:.3f} %)")
            assert morphed <= 1.2 * rest + 0.02, (level, t, morphed, rest)
            if level == 1:  # where the simplification error is below the morph's own size
                assert morphed < 0.5 * ignored, (t, morphed, ignored)


# ------------------------------------------------------------------------------------------ materials

def material_interfaces(mesh) -> tuple[int, int]:
    """(edges where a material's region ends on vertices another material also uses, of those shared
    by a face of that other material). Unshared ones would be cracks between the materials."""
    f, fp, n = mesh.faces, mesh.face_primitive, len(mesh.vertices)
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    key, material = edges[:, 0] * n + edges[:, 1], np.tile(fp, 3)
    uses = {p: np.zeros(n, dtype=bool) for p in np.unique(fp)}
    for p in uses:
        uses[p][f[fp == p].ravel()] = True
    candidates = shared = 0
    for a in uses:
        keys, counts = np.unique(key[material == a], return_counts=True)
        border = keys[counts == 1]
        for b in uses:
            if b == a:
                continue
            on_b = border[uses[b][border // n] & uses[b][border % n]]
            candidates += len(on_b)
            shared += int(np.isin(on_b, key[material == b]).sum())
    return candidates, shared


@pytest.mark.parametrize("seams", [True, False], ids=["seams", "blind"])
def test_rocketbox_materials_keep_their_primitives_without_cracks(tmp_path, seams):
    from skinlod.io import read_gltf, write_gltf
    from skinlod.pipeline import simplify_asset

    asset = read_gltf(data_file("rocketbox/Male_Adult_08.glb"))
    mesh = asset.meshes[0]
    primitives = asset.gltf["meshes"][mesh.mesh_index]["primitives"]
    assert len(primitives) == 3
    candidates, shared = material_interfaces(mesh)
    assert candidates > 0 and shared == candidates
    run = simplify_asset(asset, [0.25, 0.1, 0.05], seams=seams)
    for level in range(3):
        path = tmp_path / f"male_{level}.glb"
        write_gltf(asset, path, {k: [v[level]] for k, v in run.replacements().items()})
        lod = read_gltf(path)
        written = lod.gltf["meshes"][mesh.mesh_index]["primitives"]
        assert [p.get("material") for p in written] == [p.get("material") for p in primitives]
        lod_mesh = lod.meshes[0]
        counts = np.bincount(lod_mesh.face_primitive, minlength=3)
        candidates, shared = material_interfaces(lod_mesh)
        print(f"{'seams' if seams else 'blind'} level {level}: faces per material {counts.tolist()}, "
              f"material interface edges {candidates}, shared {shared}")
        assert (counts > 0).all()
        assert candidates > 0 and shared == candidates

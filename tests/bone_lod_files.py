"""Bone-LOD glTF files for the client tests (writer, three.js, Blender): Male_Adult_08 at 25 % and 10 %
of its triangles with 40 and 20 of its 80 joints, one file per level and one MSFT_lod file."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

RATIOS = [0.25, 0.1]
BUDGETS = [40, 20]


@dataclass
class BoneLods:
    source: Path
    levels: list            # skinlod.Level, kept_joints set
    geometries: list        # MeshGeometry per level, bone indices of the ORIGINAL skin
    per_level: list[Path]   # one file per level (layout "replace"), each bound to its own skin
    single: Path            # all levels in one file (MSFT_lod)


def write_bone_lods(source: Path, folder: Path) -> BoneLods:
    from skinlod import simplify
    from skinlod.io import read_gltf, write_gltf
    from skinlod.pipeline import corner_groups, level_geometry, uv_charts
    from skinlod.poses import animation_frames
    from skinlod.skeleton import joint_parents

    asset = read_gltf(source)
    mesh = asset.meshes[0]
    groups = corner_groups(mesh)
    result = simplify(mesh.vertices, mesh.faces, mesh.joints, mesh.weights,
                      animation_frames(asset, mesh.skin_index, 8).matrices, levels=RATIOS, corner_groups=groups,
                      joint_parents=joint_parents(asset, mesh.skin_index), joint_budgets=BUDGETS)
    charts = uv_charts(mesh, groups)
    geometries = [level_geometry(mesh, level, charts, groups, attributes="copy") for level in result.levels]
    kept = [level.kept_joints for level in result.levels]
    per_level = []
    for i, (geometry, joints) in enumerate(zip(geometries, kept), start=1):
        path = folder / f"male_LOD{i}.glb"
        write_gltf(asset, path, {mesh.mesh_index: geometry}, level_joints={mesh.mesh_index: [joints]})
        per_level.append(path)
    single = folder / "male_lods.glb"
    write_gltf(asset, single, {mesh.mesh_index: [mesh.geometry(), *geometries]}, layout="lod_siblings",
               level_joints={mesh.mesh_index: [None, *kept]})
    return BoneLods(source, list(result.levels), geometries, per_level, single)


def skinned(geometry, matrices: np.ndarray) -> np.ndarray:
    """(n, 3) the geometry's vertices skinned by (B, 4, 4) matrices."""
    from skinlod.evaluate import skin

    return skin(geometry.vertices, geometry.joints, geometry.weights, np.asarray(matrices)[None])[0]

"""``inspect``: the per-file numbers of the data README's table (counts, influences, topology, clips)."""
from __future__ import annotations

import numpy as np

from .model import Asset, SkinnedMesh
from .reader import TRIANGLE_MODES


def edge_topology(faces: np.ndarray) -> tuple[int, int]:
    """(boundary edges, non-manifold edges) of (m,3) faces: edges used by one / by more than two faces.

    Degenerate faces (a repeated vertex) are left out: they have no area and no proper edges.
    """
    faces = np.asarray(faces, dtype=np.int64)
    proper = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    faces = faces[proper]
    if len(faces) == 0:
        return 0, 0
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    keys = edges[:, 0] * (int(faces.max()) + 1) + edges[:, 1]
    _, uses = np.unique(keys, return_counts=True)
    return int(np.sum(uses == 1)), int(np.sum(uses > 2))


def mesh_summary(mesh: SkinnedMesh) -> dict:
    """Numbers of one skinned mesh; influences and weight sums are per stored vertex, as stored."""
    influences = mesh.wedge_influences
    histogram = np.bincount(influences, minlength=mesh.max_influences + 1)[1:]
    boundary, non_manifold = edge_topology(mesh.faces)
    return {
        "mesh_index": mesh.mesh_index,
        "name": mesh.name,
        "skin_index": mesh.skin_index,
        "primitives": len(mesh.primitive_attributes),
        "triangles": int(len(mesh.faces)),
        "vertices_stored": int(len(mesh.wedge_vertex)),
        "vertices_welded": int(len(mesh.vertices)),
        "max_influences": int(influences.max(initial=0)),
        "influence_histogram": [int(c) for c in histogram],
        "weight_sum_min": float(mesh.stored_weight_sums.min()),
        "weight_sum_max": float(mesh.stored_weight_sums.max()),
        "boundary_edges": boundary,
        "non_manifold_edges": non_manifold,
        "closed_manifold": boundary == 0 and non_manifold == 0,
        "morph_targets": len(mesh.morph_targets),
        "report": list(mesh.report),
    }


def _all_triangles(gltf: dict) -> int:
    """Triangles of every triangle primitive of every mesh, from accessor counts (nothing decoded)."""
    accessors = gltf.get("accessors", [])
    total = 0
    for mesh in gltf.get("meshes", []):
        for prim in mesh.get("primitives", []):
            mode = prim.get("mode", 4)
            if mode not in TRIANGLE_MODES:
                continue
            ref = prim.get("indices", (prim.get("attributes") or {}).get("POSITION"))
            n = accessors[ref].get("count", 0) if isinstance(ref, int) and 0 <= ref < len(accessors) else 0
            total += n // 3 if mode == 4 else max(n - 2, 0)
    return total


def inspect(asset: Asset) -> dict:
    """Summary of a read file: the fields of ``/work/shared/data/README.md``'s table, plus per-mesh detail.

    Totals over skinned meshes: ``triangles`` (skinned), ``vertices_stored`` / ``vertices_welded``,
    ``max_influences``, ``influence_histogram`` (stored vertices with 1, 2, ... non-zero weights),
    ``weight_sum_min`` / ``max`` (as stored), ``boundary_edges`` / ``non_manifold_edges`` (after welding),
    ``morph_targets``; file-wide: ``meshes``, ``primitives``, ``all_triangles``, ``joints`` (distinct joint
    nodes of the skins in use), ``bones_per_skin``, ``skins``, ``animations`` (name, keys, duration, start, end).
    """
    meshes = [mesh_summary(m) for m in asset.meshes]
    width = max(len(m["influence_histogram"]) for m in meshes)
    histogram = np.zeros(width, dtype=np.int64)
    for m in meshes:
        histogram[:len(m["influence_histogram"])] += m["influence_histogram"]
    gltf = asset.gltf
    return {
        "file": asset.path.name,
        "bytes": asset.path.stat().st_size if asset.path.exists() else None,
        "meshes": len(gltf.get("meshes", [])),
        "primitives": sum(len(m.get("primitives", [])) for m in gltf.get("meshes", [])),
        "all_triangles": _all_triangles(gltf),
        "triangles": sum(m["triangles"] for m in meshes),
        "vertices_stored": sum(m["vertices_stored"] for m in meshes),
        "vertices_welded": sum(m["vertices_welded"] for m in meshes),
        "skins": len(asset.skeletons),
        "joints": len({int(j) for s in asset.skeletons.values() for j in s.joint_nodes}),
        "bones_per_skin": {k: s.bone_count for k, s in sorted(asset.skeletons.items())},
        "max_influences": max(m["max_influences"] for m in meshes),
        "influence_histogram": [int(c) for c in histogram],
        "weight_sum_min": min(m["weight_sum_min"] for m in meshes),
        "weight_sum_max": max(m["weight_sum_max"] for m in meshes),
        "boundary_edges": sum(m["boundary_edges"] for m in meshes),
        "non_manifold_edges": sum(m["non_manifold_edges"] for m in meshes),
        "morph_targets": max(m["morph_targets"] for m in meshes),
        "animations": [{"name": c.name, "index": c.index, "keys": c.key_count, "duration": c.duration,
                        "start": c.start, "end": c.end} for c in asset.animations],
        "skinned_meshes": meshes,
        "report": list(asset.report),
    }

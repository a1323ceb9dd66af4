"""``inspect``: the per-file numbers of the data README's table (counts, influences, topology, clips)."""
from __future__ import annotations

import numpy as np

from skinlod.notes import essential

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
    return _geometry_summary(mesh, {
        "skin_index": mesh.skin_index,
        "joints_used": int(np.unique(mesh.joints[mesh.weights > 0]).size),
        "max_influences": int(influences.max(initial=0)),
        "influence_histogram": [int(c) for c in histogram],
        "weight_sum_min": float(mesh.stored_weight_sums.min()),
        "weight_sum_max": float(mesh.stored_weight_sums.max()),
    })


def rigid_summary(mesh: SkinnedMesh) -> dict:
    """Numbers of one rigid (unskinned) mesh: geometry and topology only."""
    return _geometry_summary(mesh, {"nodes": list(mesh.node_indices)})


def _geometry_summary(mesh: SkinnedMesh, specific: dict) -> dict:
    """What skinned and rigid meshes report alike (counts, topology, morph targets), with ``specific``
    after the mesh's name."""
    boundary, non_manifold = edge_topology(mesh.faces)
    return {
        "mesh_index": mesh.mesh_index,
        "name": mesh.name,
        **specific,
        "primitives": len(mesh.primitive_attributes),
        "triangles": int(len(mesh.faces)),
        "vertices_stored": int(len(mesh.wedge_vertex)),
        "vertices_welded": int(len(mesh.vertices)),
        "boundary_edges": boundary,
        "non_manifold_edges": non_manifold,
        "closed_manifold": boundary == 0 and non_manifold == 0,
        "morph_targets": len(mesh.morph_targets),
        "report": list(mesh.report),
    }


def all_triangles(gltf: dict) -> int:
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
    Rigid (unskinned) meshes, when the asset was read with them: ``rigid_triangles``, ``rigid_meshes``
    (per mesh), and over skinned + rigid meshes ``all_vertices_stored`` / ``all_vertices_welded`` /
    ``all_boundary_edges`` / ``all_non_manifold_edges`` (each mesh welded on its own).
    """
    gltf = asset.gltf
    all_meshes = [mesh_summary(m) for m in asset.meshes] + [rigid_summary(m) for m in asset.rigid_meshes]
    for summary in all_meshes:
        summary["morph_target_names"] = morph_target_names(gltf, summary["mesh_index"], summary["morph_targets"])
    chains = lod_chains(gltf, all_meshes)
    # Coarser MSFT_lod levels are listed with their chain, not added to the file's totals.
    coarser = {level["mesh_index"] for chain in chains for level in chain["levels"][1:]}
    meshes = [m for m in all_meshes if "skin_index" in m and m["mesh_index"] not in coarser]
    rigid = [m for m in all_meshes if "skin_index" not in m and m["mesh_index"] not in coarser]
    every = meshes + rigid
    width = max(len(m["influence_histogram"]) for m in meshes)
    histogram = np.zeros(width, dtype=np.int64)
    for m in meshes:
        histogram[:len(m["influence_histogram"])] += m["influence_histogram"]
    lod_triangles = sum(m["triangles"] for m in all_meshes if m["mesh_index"] in coarser)
    return {
        "file": asset.path.name,
        "bytes": asset.path.stat().st_size if asset.path.exists() else None,
        "meshes": len(gltf.get("meshes", [])),
        "primitives": sum(len(m.get("primitives", [])) for m in gltf.get("meshes", [])),
        "all_triangles": all_triangles(gltf) - lod_triangles,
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
        "rigid_triangles": sum(m["triangles"] for m in rigid),
        "all_vertices_stored": sum(m["vertices_stored"] for m in every),
        "all_vertices_welded": sum(m["vertices_welded"] for m in every),
        "all_boundary_edges": sum(m["boundary_edges"] for m in every),
        "all_non_manifold_edges": sum(m["non_manifold_edges"] for m in every),
        "skinned_meshes": meshes,
        "rigid_meshes": rigid,
        "lod_chains": chains,
        "lod_triangles": lod_triangles,
        "report": list(asset.report),
    }


def morph_target_names(gltf: dict, mesh_index: int, count: int) -> list[str]:
    """The names of a mesh's morph targets: ``extras.targetNames`` (the common convention) where it
    names them all, else ``target0``, ``target1``, ..."""
    meshes = gltf.get("meshes") or []
    extras = (meshes[mesh_index].get("extras") if 0 <= mesh_index < len(meshes) else None) or {}
    names = extras.get("targetNames") if isinstance(extras, dict) else None
    if isinstance(names, list) and len(names) == count and all(isinstance(n, str) for n in names):
        return list(names)
    return [f"target{i}" for i in range(count)]


def lod_chains(gltf: dict, summaries: list[dict]) -> list[dict]:
    """Every ``MSFT_lod`` chain of the file: the node that carries it and its levels (that node, then
    ``ids``), each with its mesh's numbers, and the ``MSFT_screencoverage`` thresholds when given."""
    nodes = gltf.get("nodes") or []
    by_mesh = {m["mesh_index"]: m for m in summaries}
    chains = []
    for index, node in enumerate(nodes):
        lod = (node.get("extensions") or {}).get("MSFT_lod")
        if not isinstance(lod, dict) or not isinstance(lod.get("ids"), list):
            continue
        levels = []
        for level_node in [index, *lod["ids"]]:
            if not (isinstance(level_node, int) and 0 <= level_node < len(nodes)):
                continue
            mesh = by_mesh.get(nodes[level_node].get("mesh"))
            if mesh is None:
                continue
            levels.append({"node": level_node, "node_name": nodes[level_node].get("name", f"node{level_node}"),
                           "mesh_index": mesh["mesh_index"], "mesh": mesh["name"], "triangles": mesh["triangles"],
                           "vertices": mesh["vertices_stored"], "joints": mesh.get("joints_used"),
                           "max_influences": mesh.get("max_influences"), "morph_targets": mesh["morph_targets"]})
        coverage = (node.get("extras") or {}).get("MSFT_screencoverage") if isinstance(node.get("extras"), dict) \
            else None
        chains.append({"node": index, "name": node.get("name", f"node{index}"), "levels": levels,
                       "screen_coverage": coverage if isinstance(coverage, list) else None})
    return chains


def _topology(boundary: int, non_manifold: int) -> str:
    if boundary == 0 and non_manifold == 0:
        return "closed 2-manifold"
    return f"open: {boundary} boundary / {non_manifold} non-manifold edges"


def _morphs(mesh: dict) -> str:
    names = mesh.get("morph_target_names") or []
    if not names:
        return ""
    shown = ", ".join(names[:8]) + (f", ... ({len(names) - 8} more)" if len(names) > 8 else "")
    return f", {len(names)} morph target{'s' if len(names) != 1 else ''} ({shown})"


def format_inspect(info: dict) -> str:
    """The :func:`inspect` summary as text, in the order of the data README's table."""
    lines = []
    size = f" ({info['bytes']:,} bytes)" if info.get("bytes") is not None else ""
    meshes, primitives = info["meshes"], info["primitives"]
    lines.append(f"{info['file']}{size}: {meshes} mesh{'es' if meshes != 1 else ''} / {primitives} "
                 f"primitive{'s' if primitives != 1 else ''} in the file")
    rigid_meshes = info.get("rigid_meshes", [])
    rigid = (f", {info['rigid_triangles']} rigid in {len(rigid_meshes)} unskinned meshes" if rigid_meshes else "")
    lines.append(f"triangles:        {info['all_triangles']} ({info['triangles']} skinned{rigid})")
    vertices = f"vertices:         {info['vertices_stored']} stored / {info['vertices_welded']} welded (skinned)"
    if rigid_meshes:
        vertices += f"; {info['all_vertices_stored']} / {info['all_vertices_welded']} over all meshes"
    lines.append(vertices)
    bones = ", ".join(f"skin {k}: {v}" for k, v in info["bones_per_skin"].items())
    lines.append(f"joints:           {info['joints']} ({info['skins']} skin{'s' if info['skins'] != 1 else ''}; {bones})")
    lines.append(f"max influences:   {info['max_influences']}")
    lines.append("influences:       " + "/".join(str(c) for c in info["influence_histogram"])
                 + " vertices with 1/2/... non-zero weights")
    lines.append(f"weight sums:      {info['weight_sum_min']:.3f}-{info['weight_sum_max']:.3f} (as stored)")
    clips = info["animations"]
    if clips:
        lines.append(f"animations:       {len(clips)} clip{'s' if len(clips) != 1 else ''}: " + "; ".join(
            f"{c['name']} {c['keys']} keys {c['duration']:.2f} s" for c in clips))
    else:
        lines.append("animations:       none")
    topology = f"topology:         {_topology(info['boundary_edges'], info['non_manifold_edges'])} (skinned, welded)"
    if rigid_meshes:
        topology += (f"; all meshes: {_topology(info['all_boundary_edges'], info['all_non_manifold_edges'])}")
    lines.append(topology)
    if info.get("morph_targets"):
        lines.append(f"morph targets:    {info['morph_targets']} (skinned meshes)")
    lines.append("meshes:")
    for m in info["skinned_meshes"]:
        lines.append(f"  {m['name']} (mesh {m['mesh_index']}, skin {m['skin_index']}, {m['primitives']} primitives): "
                     f"{m['triangles']} triangles, {m['vertices_stored']} / {m['vertices_welded']} vertices, "
                     f"{m['joints_used']} joints, max {m['max_influences']} influences, "
                     f"{_topology(m['boundary_edges'], m['non_manifold_edges'])}{_morphs(m)}")
    for m in rigid_meshes:
        lines.append(f"  {m['name']} (mesh {m['mesh_index']}, rigid, {m['primitives']} primitives): "
                     f"{m['triangles']} triangles, {m['vertices_stored']} / {m['vertices_welded']} vertices, "
                     f"{_topology(m['boundary_edges'], m['non_manifold_edges'])}{_morphs(m)}")
    chains = info.get("lod_chains") or []
    if chains:
        lines.append(f"LOD chains (MSFT_lod): {len(chains)}, levels 1.. hold {info['lod_triangles']} more triangles "
                     "(not in the totals above)")
    for chain in chains:
        coverage = f", screen coverage {chain['screen_coverage']}" if chain["screen_coverage"] else ""
        lines.append(f"  {chain['name']} (node {chain['node']}): {len(chain['levels'])} levels{coverage}")
        for i, level in enumerate(chain["levels"]):
            skin = (f", {level['joints']} joints, max {level['max_influences']} influences"
                    if level["joints"] is not None else ", rigid")
            morphs = f", {level['morph_targets']} morph targets" if level["morph_targets"] else ""
            lines.append(f"    level {i}: {level['node_name']} (mesh {level['mesh_index']}): {level['triangles']} "
                         f"triangles, {level['vertices']} vertices{skin}{morphs}")
    # Routine notes (welding stored vertices: the vertex counts above say it) are in --json only.
    notes = list(info.get("report", [])) + [f"{m['name']}: {line}" for m in info["skinned_meshes"] + rigid_meshes
                                            for line in essential(m.get("report", []))]
    for line in notes:
        lines.append(f"note: {line}")
    return "\n".join(lines)

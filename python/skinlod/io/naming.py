"""Engine naming conventions for LOD outputs, and MSFT_screencoverage for the one-file layout.

==========  ======================================  ==============================================
scheme      level 0 node / mesh                     levels 1..n
==========  ======================================  ==============================================
plain       original names                          ``<name>_LOD<i>`` (one file), original (files)
unity       ``<name>_LOD0``                         ``<name>_LOD<i>``; one file: siblings in the scene
unreal      original names (the base LOD0)          ``<name>_LOD<i>`` in both layouts
godot       ``<name>_LOD0``                         ``<name>_LOD<i>``; one file: siblings in the scene
==========  ======================================  ==============================================

Unity's model importer makes an LOD Group of a parent's children named ``_LOD0`` .. ``_LODn``; Godot
keeps every node of the scene (its import script turns MSFT_screencoverage, kept as node metadata,
into visibility ranges). Both need every level in the scene graph, so with these schemes the levels
are children of the level-0 node's parent (at its place: a rigid part's levels stay on its bone).
With plain and unreal the coarser levels stay out of the scene, listed by MSFT_lod only.
"""
from __future__ import annotations

import math
from typing import Sequence

from skinlod.errors import InputError

NAMINGS = ("plain", "unity", "unreal", "godot")
IN_SCENE = ("unity", "godot")


def level_name(base: str, level: int, scheme: str, single: bool) -> str:
    """The name of ``base``'s node or mesh at ``level``."""
    if scheme in IN_SCENE:
        return f"{base}_LOD{level}"
    if level == 0 or (scheme == "plain" and not single):
        return base
    return f"{base}_LOD{level}"


def rename_level(doc: dict, mesh_index: int, node_indices: Sequence[int], level: int, scheme: str) -> None:
    """Files layout: the names of one simplified mesh and its nodes in the file of ``level``."""
    mesh = doc["meshes"][mesh_index]
    mesh["name"] = level_name(mesh.get("name") or f"mesh{mesh_index}", level, scheme, single=False)
    for n in node_indices:
        node = doc["nodes"][n]
        node["name"] = level_name(node.get("name") or f"node{n}", level, scheme, single=False)


def default_coverage(face_counts: Sequence[int]) -> list[float]:
    """Screen coverage (fraction of the screen height) below which each level hands over to the next.

    A level with r times the triangles of level 0 serves an on-screen size sqrt(r) times smaller at the
    same triangle density: level i is drawn down to 0.5 x sqrt(faces[i+1] / faces[0]) of the screen
    height, and the coarsest down to half of its own value (then culled)."""
    total = max(int(face_counts[0]), 1)
    values = [0.5 * math.sqrt(max(int(f), 1) / total) for f in face_counts[1:]]
    values.append(0.5 * (values[-1] if values else 1.0))
    return [round(v, 4) for v in values]


def arrange_single(doc: dict, chains: dict[int, list[int]], face_counts: dict[int, list[int]], scheme: str,
                   coverage: Sequence[float] | None, level0_meshes: Sequence[int]) -> None:
    """One-file layout: names, MSFT_screencoverage on every node with MSFT_lod, and (unity, godot) the
    levels placed as siblings of their level-0 node. ``chains``: level-0 node -> its LOD nodes, finest
    first; ``face_counts``: level-0 node -> triangles of every level."""
    parents = {c: p for p, node in enumerate(doc.get("nodes", [])) for c in node.get("children", [])}
    for node_index, lods in chains.items():
        node = doc["nodes"][node_index]
        if scheme in IN_SCENE:
            base = node.get("name") or f"node{node_index}"
            node["name"] = level_name(base, 0, scheme, single=True)
            for level, lod in enumerate(lods, 1):
                doc["nodes"][lod]["name"] = level_name(base, level, scheme, single=True)
        values = list(coverage) if coverage is not None else default_coverage(face_counts[node_index])
        if len(values) not in (len(lods), len(lods) + 1):
            raise InputError(f"screen coverage: {len(values)} values for {len(lods) + 1} levels (give one per level, "
                             "or one per level but the last)")
        if len(values) == len(lods):  # one per level down to the next-to-last: the last culls at half
            values.append(round(0.5 * values[-1], 6))
        extras = node.get("extras") if isinstance(node.get("extras"), dict) else {}
        node["extras"] = {**extras, "MSFT_screencoverage": values}
        if scheme not in IN_SCENE:
            continue
        parent = parents.get(node_index)
        if parent is not None:
            doc["nodes"][parent].setdefault("children", []).extend(lods)
        else:
            for scene in doc.get("scenes", []):
                if node_index in scene.get("nodes", []):
                    scene["nodes"].extend(lods)
    for mesh_index in level0_meshes if scheme in IN_SCENE else []:
        mesh = doc["meshes"][mesh_index]
        mesh["name"] = level_name(mesh.get("name") or f"mesh{mesh_index}", 0, scheme, single=True)

"""File-level simplification: a read glTF asset -> LOD geometry for every mesh, timed.

This is the glue the CLI and the benchmarks share: pose sampling per skin, one decimation run per
mesh for all levels, the file's triangle budget split over its meshes, and the mapping of every output
corner to the input wedge (glTF vertex) whose attributes it carries (UVs, colours, morph deltas), so
that the writer can emit real primitives.

Attributes (``simplify_asset(attributes=)``): every output corner's UVs, colours and morph-target
deltas are INTERPOLATED (:func:`interpolate_corner_attributes`): the value of the input at the closest
point of the original rest surface, restricted to the corner's own chart, barycentric over that input
face's wedges. By default (``"auto"`` with seams = ``"solved"``) the UVs and colours are also in the
collapse cost and then take each wedge's solved value (the attribute quadric's optimum) where it has
one; ``attributes="copy"`` keeps the oldest behaviour, the values of the one input wedge the corner
maps to. Normals are recomputed by the writer, tangents rebuilt from them.

Rigid meshes (``asset.rigid_meshes``: unskinned parts, e.g. parented to joint nodes) are simplified too,
as one-bone meshes in their rest pose: their motion is rigid, so their rest-space error is their error
in every pose. The skinlod methods that solve positions use ``static-optimal`` for them, the endpoint
methods ``static``.

Budget: level i of the file should have ``ratio_i * (triangles of the simplified meshes)`` triangles.
Each mesh gets its proportional share; a mesh can stop short of its share (every remaining collapse is
illegal, e.g. a closed part of a few triangles), so what it could not remove is given to the meshes
that reached theirs and those are decimated again (a few passes at most).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from skinlod.api import METHODS, Level, SimplifyResult, bounding_diagonal, simplify
from skinlod.errors import InputError
from skinlod.io import Asset, MeshGeometry, SkinnedMesh
from skinlod.rows import unique_rows

__all__ = ["MeshLods", "LodRun", "simplify_asset", "corner_wedges", "corner_groups", "uv_charts", "split_budget",
           "rigid_method", "joint_weight", "joint_importance", "color_importance", "parse_color_mask",
           "interpolate_corner_attributes", "interpolated_attribute_names", "ATTRIBUTE_MODES",
           "attribute_cost_inputs", "ATTRIBUTE_COST_WEIGHTS", "DEFAULT_COST_BY_MODE"]

# Wedge attributes that do not make seams by default: the writer recomputes normals (and rebuilds
# tangents) from the simplified geometry, so their splits need not survive; see corner_groups.
SHADING_ATTRIBUTES = ("NORMAL", "TANGENT")

# How output corners get their attribute values: interpolated on the input surface, copied from a wedge,
# or (the attributes in the collapse cost) solved: each wedge's optimal values from its attribute quadric.
ATTRIBUTE_MODES = ("interpolate", "copy", "solved")
# Vertex attributes that are interpolated (besides every morph-target delta); others (NORMAL: recomputed,
# TANGENT: rebuilt, custom "_NAME" attributes, which may be ids) are copied from the corner's wedge.
INTERPOLATED_PREFIXES = ("TEXCOORD_", "COLOR_")
# A corner's sector's closest point is preferred to its chart's unless farther by more than this x the
# bounding-box diagonal (see interpolate_corner_attributes); uv_distortion's tolerance.
SIDE_TOLERANCE = 0.0025

# The attributes whose error the collapse cost can include (seams on), and their weights when it does
# (skinlod.simplify's attribute_weights, per channel: w x a shift of one UV / colour unit weighs like a
# move of w bounding-box diagonals, see skinlod.api.attribute_scales). Chosen by measurement on
# CesiumMan and the Fox (bench/attributes.py); COLOR_0 takes the UVs' weight (no test file has painted
# vertex colours to measure).
# MORPH: the POSITION deltas of every morph target, as extra example deformations: each target at
# weight 1 costs what one more example pose costs (in length units, not range-relative).
ATTRIBUTE_COST_WEIGHTS = {"TEXCOORD_0": 0.1, "COLOR_0": 0.1, "MORPH": 1.0}
# The attribute cost when simplify_asset(attribute_weights=None): per attribute mode, overrides of
# ATTRIBUTE_COST_WEIGHTS. Measured (bench/attributes.py): with interpolated (or copied) values the UV
# cost alone does not improve the renders, so it is off there; solved values come from the attribute
# quadrics, so they take ATTRIBUTE_COST_WEIGHTS. MORPH is off by default: on RobotExpressive (the only
# file with morph targets) it moved collapses away from the face without lowering the morphed error
# (50 %: 0.157 -> 0.185 % RMS at weight 1; 25 %: 0.788 -> 0.788), the interpolated deltas already
# follow the targets as closely as the rest shape.
DEFAULT_COST_BY_MODE = {"interpolate": {"TEXCOORD_0": 0.0, "COLOR_0": 0.0, "MORPH": 0.0},
                        "copy": {"TEXCOORD_0": 0.0, "COLOR_0": 0.0, "MORPH": 0.0}, "solved": {"MORPH": 0.0}}

# Decimation passes at most: the first, then re-runs of the meshes that take over another mesh's shortfall.
MAX_PASSES = 4


@dataclass
class MeshLods:
    mesh: SkinnedMesh
    result: SimplifyResult
    geometries: list[MeshGeometry]  # one per level, largest first
    targets: list[int] = field(default_factory=list)  # face budget of each level given to this mesh (final)
    runs: int = 1  # decimation runs this mesh took (> 1: it absorbed another mesh's shortfall)

    @property
    def reached(self) -> list[int]:
        return [len(g.faces) for g in self.geometries]

    @property
    def stalled(self) -> list[bool]:
        """Per level: the decimater stopped above this mesh's target (no legal collapse was left)."""
        return [r > t for r, t in zip(self.reached, self.targets)]

    def summary(self) -> dict:
        return {"mesh_index": self.mesh.mesh_index, "name": self.mesh.name,
                "kind": "skinned" if self.mesh.is_skinned else "rigid", "method": self.result.method,
                "input_triangles": int(len(self.mesh.faces)), "targets": list(self.targets),
                "reached": self.reached, "stalled": self.stalled, "runs": self.runs}


@dataclass
class LodRun:
    meshes: list[MeshLods]
    ratios: list[float]
    pose_labels: dict[int, list[str]]  # skin index -> labels of the example poses used
    seconds: dict[str, float] = field(default_factory=dict)  # poses, decimate
    report: list[str] = field(default_factory=list)
    budgets: list[int] = field(default_factory=list)  # triangles wanted per level over the simplified meshes
    untouched_triangles: int = 0  # triangles of the file's meshes not simplified (kept as they are)
    passes: int = 1  # decimation passes the budget allocation took

    def replacements(self) -> dict[int, list[MeshGeometry]]:
        """What :func:`skinlod.io.write_gltf` takes: mesh index -> levels."""
        return {m.mesh.mesh_index: m.geometries for m in self.meshes}

    def triangle_counts(self) -> list[int]:
        """Triangles of each level summed over the simplified meshes."""
        return [sum(len(m.geometries[i].faces) for m in self.meshes) for i in range(len(self.ratios))]

    def file_triangle_counts(self) -> list[int]:
        """Triangles of each level's whole file: simplified meshes plus the untouched ones."""
        return [n + self.untouched_triangles for n in self.triangle_counts()]

    def mesh_table(self) -> list[dict]:
        """Per mesh: input triangles, target and reached triangles of every level, stalls, runs."""
        return [m.summary() for m in self.meshes]


def rigid_method(method: str) -> str:
    """The rest-pose method for rigid meshes matching ``method``'s placement."""
    return "static-optimal" if METHODS[method]["placement"] == "optimal" else "static"


def split_budget(total: int, weights: Sequence[float], low: Sequence[int], high: Sequence[int]) -> np.ndarray:
    """Integers x with low <= x <= high, summing to ``total`` when the bounds allow, proportional to
    ``weights`` (largest remainder; what a clamped share cannot take goes to the others)."""
    weights = np.asarray(weights, dtype=np.float64)
    low = np.asarray(low, dtype=np.int64)
    high = np.maximum(np.asarray(high, dtype=np.int64), low)
    total = int(np.clip(total, low.sum(), high.sum()))
    fixed = np.zeros(len(weights), dtype=bool)
    x = low.copy()
    for _ in range(len(weights) + 1):
        free = ~fixed
        rest = total - x[fixed].sum()
        w = np.where(free, np.maximum(weights, 0.0), 0.0)
        if w.sum() <= 0:
            w = free.astype(np.float64)
        exact = rest * w / w.sum()
        share = np.floor(exact).astype(np.int64)
        leftover = int(rest - share[free].sum())
        order = [i for i in np.argsort(-(exact - share), kind="stable") if free[i]]
        for i in order[:max(leftover, 0)]:
            share[i] += 1
        x = np.where(free, np.clip(share, low, high), x)
        clamped = free & ((share < low) | (share > high))
        if not clamped.any():
            break
        fixed |= clamped
    return x


def corner_groups(mesh: SkinnedMesh, normal_crease_deg: float | None = None) -> np.ndarray:
    """(m, 3) int64 label per face corner: its wedge up to duplicates, what ``simplify(corner_groups=)`` takes.

    Two wedges (glTF vertices) of one welded vertex get the same label when they are in the same
    primitive (material) and carry the same values of every attribute that matters: UVs, colours and
    other custom attributes, and the deltas of every morph target. Exporters store duplicates (the Fox
    stores every corner as its own vertex), which would otherwise make every edge a seam. Normals and
    tangents are left out (the writer recomputes them), unless ``normal_crease_deg`` is given: then
    wedges whose normals differ by more than that angle are kept apart too (hard edges stay seams).
    """
    columns = [mesh.wedge_vertex[:, None].astype(np.float64), mesh.wedge_primitive[:, None].astype(np.float64)]
    for name in sorted(mesh.wedge_attributes):
        if name in SHADING_ATTRIBUTES:
            continue
        columns.append(np.nan_to_num(mesh.wedge_attributes[name], nan=np.inf))
    for target in mesh.morph_targets:
        for name in sorted(target):
            if name not in SHADING_ATTRIBUTES:
                columns.append(np.asarray(target[name], dtype=np.float64))
    keys = np.concatenate(columns, axis=1)
    _, label = unique_rows(keys, return_inverse=True)
    label = label.ravel().astype(np.int64)
    normals = mesh.wedge_attributes.get("NORMAL")
    if normal_crease_deg is not None and normals is not None:
        label = _split_by_normal(label, normals, float(normal_crease_deg))
    return label[mesh.face_wedges]


def _split_by_normal(label: np.ndarray, normals: np.ndarray, crease_deg: float) -> np.ndarray:
    """Labels split further where a group's normals differ by more than the crease angle (greedy)."""
    cos_limit = np.cos(np.radians(crease_deg))
    unit = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-30)
    unit = np.nan_to_num(unit)
    out = label.copy()
    next_label = int(label.max()) + 1 if len(label) else 0
    order = np.argsort(label, kind="stable")
    starts = np.flatnonzero(np.r_[True, label[order][1:] != label[order][:-1]])
    for start, end in zip(starts, np.r_[starts[1:], len(order)]):
        members = order[start:end]
        if len(members) < 2:
            continue
        representatives: list[tuple[np.ndarray, int]] = [(unit[members[0]], int(label[members[0]]))]
        for w in members[1:]:
            for normal, lab in representatives:
                if normal @ unit[w] >= cos_limit:
                    out[w] = lab
                    break
            else:
                representatives.append((unit[w], next_label))
                out[w] = next_label
                next_label += 1
    return out


def attribute_cost_inputs(mesh: SkinnedMesh, weights: float | dict[str, float] | None = None, poses: int = 1
                          ) -> tuple[np.ndarray, np.ndarray, list[tuple[str, int]]] | None:
    """What :func:`skinlod.simplify` takes as ``corner_attributes`` / ``attribute_weights`` for ``mesh``:
    ``(values (m, 3, c), weights (c,), layout)``, or None when nothing would be weighted; ``layout``
    lists (attribute name, channels) in the order of the c channels.

    The attributes are those of :data:`ATTRIBUTE_COST_WEIGHTS` the mesh has (TEXCOORD_0, COLOR_0 when
    present, MORPH: the position deltas of all morph targets, 3 channels per target), each corner's
    wedge's values (NaN where a primitive lacks the attribute). ``weights``: None for
    :data:`ATTRIBUTE_COST_WEIGHTS`, a number for every attribute, or attribute name -> weight (names not
    given keep their default; 0 leaves an attribute out). ``poses``: the number of example poses of the
    run, which a MORPH weight is relative to (weight 1: every target costs like one more pose).
    """
    if weights is None or isinstance(weights, dict):
        table = dict(ATTRIBUTE_COST_WEIGHTS)
        for name, w in (weights or {}).items():
            if name not in ATTRIBUTE_COST_WEIGHTS:
                raise InputError(f"attribute_weights: {name!r} is not one of {', '.join(ATTRIBUTE_COST_WEIGHTS)}")
            table[name] = w
    else:  # a number weighs the UVs and colours; morph targets are another unit, weighed by name only
        table = {name: (weights if name != "MORPH" else 0.0) for name in ATTRIBUTE_COST_WEIGHTS}
    columns, channel_weights, layout = [], [], []
    for name, w in table.items():
        try:
            w = float(w)
        except (TypeError, ValueError):
            raise InputError(f"attribute weight of {name} must be a number, got {w!r}") from None
        if not (np.isfinite(w) and w >= 0):
            raise InputError(f"attribute weight of {name} must be a finite number >= 0, got {w!r}")
        values = _morph_positions(mesh) if name == "MORPH" else mesh.wedge_attributes.get(name)
        if values is None or w == 0:
            continue
        corner_values = values[mesh.face_wedges]
        if name == "MORPH":
            # Deltas are lengths already and the core counts a wedge's attribute error once per pose
            # (see attribute_scales: scale = weight x diagonal): a scale of sqrt(w / poses) makes each
            # target weigh like w example poses.
            diagonal = bounding_diagonal(mesh.vertices, mesh.faces)
            scale = np.sqrt(w / max(int(poses), 1)) / diagonal if diagonal > 0 else 0.0
            channel_weights += [scale] * values.shape[1]
        else:
            channel_weights += [w] * values.shape[1]
        columns.append(corner_values)
        layout.append((name, int(values.shape[1])))
    if not columns:
        return None
    return np.concatenate(columns, axis=2), np.array(channel_weights), layout


def _morph_positions(mesh: SkinnedMesh) -> np.ndarray | None:
    """(wedges, 3 x targets) the POSITION deltas of every morph target that moves the mesh, or None."""
    deltas = [np.asarray(t["POSITION"], dtype=np.float64) for t in mesh.morph_targets if "POSITION" in t]
    deltas = [d for d in deltas if np.nan_to_num(d).any()]
    return np.concatenate(deltas, axis=1) if deltas else None


def _joint_bones(asset: Asset, mesh: SkinnedMesh, names: Sequence[str], descendants: bool) -> np.ndarray:
    """Bone indices of the skin's joints named in ``names`` (and the joints below them)."""
    skeleton = asset.skeletons[mesh.skin_index]
    known = {name: b for b, name in enumerate(skeleton.joint_names)}
    missing = [n for n in names if n not in known]
    if missing:
        raise InputError(f"{asset.path.name}: mesh {mesh.name!r} has no joint named {', '.join(map(repr, missing))} "
                         f"(joints: {', '.join(skeleton.joint_names[:12])}{', ...' if len(known) > 12 else ''})")
    bones = {known[n] for n in names}
    if descendants:
        parent = asset.node_graph.parent
        bone_of_node = {int(node): b for b, node in enumerate(skeleton.joint_nodes)}
        for node, b in bone_of_node.items():
            walk = node
            while walk >= 0:
                if bone_of_node.get(walk) in bones:
                    bones.add(b)
                    break
                walk = int(parent[walk])
    return np.array(sorted(bones), dtype=np.int64)


def joint_weight(asset: Asset, mesh: SkinnedMesh, names: Sequence[str], descendants: bool = True) -> np.ndarray:
    """(n,) the skin weight every vertex of ``mesh`` gives to the named joints (and, by default, every
    joint below them: "Head" takes the jaw and the eyes too). A vertex group from the skeleton."""
    if not mesh.is_skinned:
        raise InputError(f"mesh {mesh.name!r} is rigid: it has no joints to weight")
    bones = _joint_bones(asset, mesh, names, descendants)
    return np.where(np.isin(mesh.joints, bones), mesh.weights, 0.0).sum(axis=1)


def joint_importance(asset: Asset, mesh: SkinnedMesh, factors: dict[str, float], descendants: bool = True) -> np.ndarray:
    """(n,) ``vertex_importance`` for :func:`skinlod.simplify` from joints: 1 everywhere, blending to
    ``factor`` with the vertex's weight on that joint, e.g. ``{"Head": 8, "LeftHand": 4, "RightHand": 4}``."""
    importance = np.ones(len(mesh.vertices))
    for name, factor in factors.items():
        if not (np.isfinite(factor) and factor >= 0):
            raise InputError(f"importance of joint {name!r} must be a number >= 0, got {factor!r}")
        importance += (float(factor) - 1.0) * joint_weight(asset, mesh, [name], descendants)
    return np.maximum(importance, 0.0)


def color_importance(mesh: SkinnedMesh, attribute: str = "COLOR_0", channel: int = 0, scale: float = 9.0) -> np.ndarray:
    """(n,) ``vertex_importance`` from a vertex colour channel painted by the artist: 1 + scale x value
    (values in [0, 1]; a welded vertex takes the largest value of its wedges)."""
    table = mesh.wedge_attributes.get(attribute)
    if table is None:
        raise InputError(f"mesh {mesh.name!r} has no {attribute} attribute")
    if not 0 <= channel < table.shape[1]:
        raise InputError(f"{attribute} has {table.shape[1]} channels, not channel {channel}")
    value = np.zeros(len(mesh.vertices))
    np.maximum.at(value, mesh.wedge_vertex, np.nan_to_num(table[:, channel]))
    return 1.0 + float(scale) * np.clip(value, 0.0, 1.0)


COLOR_CHANNELS = {"r": 0, "g": 1, "b": 2, "a": 3}


def parse_color_mask(text: str) -> tuple[str, int, float]:
    """``"ATTR[:CHANNEL][=FACTOR]"`` -> (attribute, channel, scale) for :func:`color_importance`: channel
    r/g/b/a or 0-3 (default r), FACTOR > 0 the importance at full paint (default 10, scale FACTOR - 1;
    below 1 the painted region goes first)."""
    head, sep, factor_text = text.partition("=")
    name, _, channel_text = head.partition(":")
    if not name.startswith("COLOR_"):
        raise InputError(f"importance colour: expected ATTR[:CHANNEL][=FACTOR] with ATTR a COLOR_n attribute, got {text!r}")
    channel_text = channel_text.strip().lower() or "r"
    channel = COLOR_CHANNELS.get(channel_text)
    if channel is None and channel_text.isdigit() and int(channel_text) < 4:
        channel = int(channel_text)
    if channel is None:
        raise InputError(f"importance colour: channel must be r, g, b, a or 0-3, got {channel_text!r}")
    try:
        factor = float(factor_text) if sep else 10.0
    except ValueError:
        factor = float("nan")
    if not (np.isfinite(factor) and factor > 0.0):
        raise InputError(f"importance colour: FACTOR must be a number > 0, got {factor_text!r}")
    return name, channel, factor - 1.0


def uv_charts(mesh: SkinnedMesh, groups: np.ndarray | None = None) -> np.ndarray:
    """(m,) chart id per face: faces joined across edges where both corners share their wedges.

    A chart is a region whose glTF vertices are shared, i.e. bounded by UV seams and by material
    borders. ``groups`` are the corner labels that decide "shared" (default :func:`corner_groups`,
    so that duplicated glTF vertices do not split charts). Returned ids are 0..n_charts-1.
    """
    faces = mesh.faces
    wedges = corner_groups(mesh) if groups is None else groups
    m = len(faces)
    k0, k1 = np.array([0, 1, 2]), np.array([1, 2, 0])
    a, b = faces[:, k0].ravel(), faces[:, k1].ravel()
    wa, wb = wedges[:, k0].ravel(), wedges[:, k1].ravel()
    swap = a > b
    lo_w = np.where(swap, wb, wa)
    hi_w = np.where(swap, wa, wb)
    # Faces meeting at an edge with the same wedge pair are in one chart (wedges imply the vertices).
    keys = np.stack([lo_w, hi_w], axis=1)
    _, group = unique_rows(keys, return_inverse=True)
    face_of = np.repeat(np.arange(m), 3)
    order = np.argsort(group, kind="stable")
    g_sorted, f_sorted = group.ravel()[order], face_of[order]
    same = g_sorted[1:] == g_sorted[:-1]
    pairs = np.stack([f_sorted[:-1][same], f_sorted[1:][same]], axis=1)
    parent = np.arange(m)

    def find(x: int) -> int:
        root = x
        while parent[root] != root:
            root = parent[root]
        while parent[x] != root:
            parent[x], x = root, parent[x]
        return root

    for f, g in pairs.tolist():
        rf, rg = find(f), find(g)
        if rf != rg:
            parent[max(rf, rg)] = min(rf, rg)
    roots = np.array([find(f) for f in range(m)], dtype=np.int64)
    return np.unique(roots, return_inverse=True)[1].ravel()


def corner_wedges(mesh: SkinnedMesh, level: Level, charts: np.ndarray | None = None) -> np.ndarray:
    """(m', 3) input wedge for every corner of the level's faces.

    An output face is an input face whose corners moved to the surviving vertices. Each output vertex
    stands for the input vertices merged into it (``level.vertex_map``); a corner takes, among those
    that have a wedge in the face's chart, the wedge of the one NEAREST to the output vertex's (new)
    position. So UVs stay continuous inside a chart (one wedge per output vertex and chart), seams
    stay seams, and a vertex that optimal placement moved onto where another input vertex was takes
    that vertex's UV rather than the UV of the vertex it grew from. Where no merged vertex has a wedge
    in the chart (only after non-manifold splits), the survivor's wedge in the chart, else the face's
    own original corner wedge.
    """
    if charts is None:
        charts = uv_charts(mesh)
    n_charts = int(charts.max()) + 1 if len(charts) else 1
    corner_vertex = mesh.faces.ravel()
    corner_chart = np.repeat(charts, 3)
    corner_wedge = mesh.face_wedges.ravel()
    src_face = level.source_face
    want = level.faces * n_charts + charts[src_face][:, None]

    # (output vertex, chart) -> wedge of the nearest merged input vertex with a corner in that chart.
    out_vertex = level.vertex_map[corner_vertex]
    merged = out_vertex >= 0
    distance = np.linalg.norm(mesh.vertices[corner_vertex[merged]] - level.vertices[out_vertex[merged]], axis=1)
    key = out_vertex[merged] * n_charts + corner_chart[merged]
    order = np.lexsort((distance, key))
    key_sorted = key[order]
    first = np.concatenate([[True], key_sorted[1:] != key_sorted[:-1]]) if len(key_sorted) else np.zeros(0, bool)
    near_keys, near_wedge = key_sorted[first], corner_wedge[merged][order][first]

    # Fallback: (input vertex, chart) -> a wedge of that vertex in that chart, for the survivor.
    input_key = corner_vertex * n_charts + corner_chart
    keys, first_corner = np.unique(input_key, return_index=True)
    key_wedge = corner_wedge[first_corner]
    survivor_want = level.source_vertex[level.faces] * n_charts + charts[src_face][:, None]
    pos = np.clip(np.searchsorted(keys, survivor_want), 0, len(keys) - 1)
    fallback = np.where(keys[pos] == survivor_want, key_wedge[pos], mesh.face_wedges[src_face])

    if len(near_keys) == 0:
        return fallback
    pos = np.clip(np.searchsorted(near_keys, want), 0, len(near_keys) - 1)
    return np.where(near_keys[pos] == want, near_wedge[pos], fallback)


def interpolated_attribute_names(mesh: SkinnedMesh) -> list[str]:
    """The vertex attributes of ``mesh`` that :func:`interpolate_corner_attributes` interpolates."""
    return sorted(n for n in mesh.wedge_attributes if n.startswith(INTERPOLATED_PREFIXES))


def interpolate_corner_attributes(mesh: SkinnedMesh, vertices: np.ndarray, faces: np.ndarray,
                                  source_face: np.ndarray, face_wedges: np.ndarray, charts: np.ndarray,
                                  groups: np.ndarray, vertex_map: np.ndarray | None = None
                                  ) -> tuple[dict[str, np.ndarray], list[dict[str, np.ndarray]] | None]:
    """Per-corner attribute values of a level, interpolated on the input surface.

    ``vertices`` / ``faces`` are the level's, ``source_face`` its input face per output face,
    ``face_wedges`` the input wedge each output corner maps to (its seam sector), ``charts`` /
    ``groups`` the input's :func:`uv_charts` and :func:`corner_groups` (the same labels), ``vertex_map``
    the output vertex each input vertex merged into (``Level.vertex_map``).

    Each output corner takes the input's value at the CLOSEST POINT of the original rest surface to
    its vertex, among the faces of its own chart (the chart of its face: same primitive, same UV
    island), barycentric over that input face's corner wedges: UVs (``TEXCOORD_n``), colours
    (``COLOR_n``) and the deltas of every morph target (POSITION / NORMAL / TANGENT). The question is
    asked once per (output vertex, chart, wedge group of the corner), so the corners of one vertex in
    one seam sector get identical values and seams stay closed.

    The side of a seam. A chart can meet itself along a seam (a sleeve cut open: CesiumMan has 132 such
    edges), where one surface point has a UV on each side, and a vertex on or a hair across such a
    seam would be given the other side's UV by the closest point alone. So the corner's SECTOR decides
    first: the input corners merged into its output vertex with its group, joined through the input
    faces that two merged corners share (the faces along a seam on one side; both sides never share
    a face), and the input faces touching them. The closest point among those faces is taken, unless
    the chart has a point nearer by more than ``SIDE_TOLERANCE`` x the bounding-box diagonal (the vertex
    moved beyond the faces it was made of): then the chart's.

    All charts are answered by ONE closest-point tree (``skinlod._core.closest_points``): each chart's
    faces and queries are translated by their own offset, more than twice the scene's extent apart, so
    no query can reach another chart. Returns ``(corner_attributes, corner_morph_deltas)`` for
    :class:`skinlod.io.MeshGeometry` (name -> (m', 3, c), and per target name -> (m', 3, 3)); ``{}`` and
    None when the mesh has nothing to interpolate.
    """
    from skinlod import _core

    names = interpolated_attribute_names(mesh)
    columns: list[np.ndarray] = [mesh.wedge_attributes[n] for n in names]
    morph_names = [sorted(target) for target in mesh.morph_targets]
    columns += [np.asarray(target[n], dtype=np.float64) for target, ns in zip(mesh.morph_targets, morph_names)
                for n in ns]
    if not columns:
        return {}, None
    table = np.concatenate(columns, axis=1)
    faces = np.asarray(faces, dtype=np.int64)
    vertices = np.asarray(vertices, dtype=np.float64)
    charts = np.asarray(charts, dtype=np.int64)
    groups = np.asarray(groups, dtype=np.int64)
    m_out = len(faces)

    wedge_group = np.full(len(mesh.wedge_vertex), -1, dtype=np.int64)
    wedge_group[mesh.face_wedges.ravel()] = groups.ravel()
    corner_rows = np.stack([faces.ravel(), np.repeat(charts[source_face], 3),
                            wedge_group[np.asarray(face_wedges).ravel()]], axis=1)
    key_rows, key_of_corner = unique_rows(corner_rows, return_inverse=True)
    key_of_corner = key_of_corner.ravel()
    points = vertices[key_rows[:, 0]]

    # The chart's closest point. One tree for all charts: chart k's faces and queries moved k * spacing along x.
    tri = mesh.vertices[mesh.faces]  # (m, 3, 3)
    lo = np.minimum(tri.reshape(-1, 3).min(axis=0), points.min(axis=0))
    hi = np.maximum(tri.reshape(-1, 3).max(axis=0), points.max(axis=0))
    extent = float(np.linalg.norm(hi - lo))
    spacing = 3.0 * extent if extent > 0 else 1.0
    soup = tri - lo
    soup[:, :, 0] += (charts * spacing)[:, None]
    query = points - lo
    query[:, 0] += key_rows[:, 1] * spacing
    sq, face, bary = _core.closest_points(soup.reshape(-1, 3), np.arange(3 * len(tri), dtype=np.int64).reshape(-1, 3),
                                          query)

    # The sector's closest point, where it is not much farther than the chart's.
    if vertex_map is not None:
        # The output vertex of every input corner: its vertex's, or where its face survived, that face's
        # corner (a vertex duplicated to keep non-manifold faces has several).
        corner_out = np.asarray(vertex_map, dtype=np.int64)[mesh.faces.ravel()]
        corner_out.reshape(-1, 3)[np.asarray(source_face)] = faces
        sector_sq, sector_face, sector_bary = _sector_closest(mesh, tri, points, key_rows, charts, groups,
                                                              corner_out)
        diagonal = float(np.linalg.norm(np.ptp(mesh.vertices, axis=0)))
        use = np.sqrt(sector_sq) <= np.sqrt(sq) + SIDE_TOLERANCE * diagonal  # False where no sector face (inf)
        face = np.where(use, sector_face, face)
        bary = np.where(use[:, None], sector_bary, bary)

    values = np.einsum("kj,kjc->kc", bary, table[mesh.face_wedges[face]])[key_of_corner].reshape(m_out, 3, -1)
    corner_attributes: dict[str, np.ndarray] = {}
    start = 0
    for name, column in zip(names, columns):
        corner_attributes[name] = values[:, :, start:start + column.shape[1]]
        start += column.shape[1]
    corner_morph: list[dict[str, np.ndarray]] | None = [] if mesh.morph_targets else None
    for ns in morph_names:
        deltas = {}
        for name in ns:
            deltas[name] = values[:, :, start:start + 3]
            start += 3
        corner_morph.append(deltas)
    return corner_attributes, corner_morph


def _components(n: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Connected-component label (the smallest member) of n nodes joined by the edges (a, b)."""
    label = np.arange(n)
    while True:
        low = np.minimum(label[a], label[b])
        new = label.copy()
        for ends in (a, b, label[a], label[b]):
            np.minimum.at(new, ends, low)
        while True:
            jumped = new[new]
            if np.array_equal(jumped, new):
                break
            new = jumped
        if np.array_equal(new, label):
            return label
        label = new


def _chart_neighbours(mesh: SkinnedMesh, groups: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Directed pairs (a, b) of input faces sharing an edge whose two ends have the same corner groups
    on both faces (the adjacency :func:`uv_charts` joins; seam edges excluded), both directions."""
    m = len(mesh.faces)
    k0, k1 = np.array([0, 1, 2]), np.array([1, 2, 0])
    ga, gb = groups[:, k0].ravel(), groups[:, k1].ravel()
    keys = np.stack([np.minimum(ga, gb), np.maximum(ga, gb)], axis=1)
    _, edge = unique_rows(keys, return_inverse=True)
    edge = edge.ravel()
    face_of = np.repeat(np.arange(m), 3)
    order = np.argsort(edge, kind="stable")
    e_sorted, f_sorted = edge[order], face_of[order]
    same = (e_sorted[1:] == e_sorted[:-1]) & (f_sorted[1:] != f_sorted[:-1])
    a, b = f_sorted[:-1][same], f_sorted[1:][same]
    return np.concatenate([a, b]), np.concatenate([b, a])


def _sector_closest(mesh: SkinnedMesh, tri: np.ndarray, points: np.ndarray, key_rows: np.ndarray,
                    charts: np.ndarray, groups: np.ndarray, corner_out: np.ndarray):
    """Per key (output vertex, chart, group): the closest point among the input faces of its sector
    (see :func:`interpolate_corner_attributes`); ``corner_out`` is the output vertex of every input
    corner (-1: none). Returns (squared distance (k,), inf where the sector has no face; face (k,);
    barycentric (k, 3))."""
    from skinlod.attributes import _closest_on_triangles

    count = len(key_rows)
    out_sq = np.full(count, np.inf)
    out_face = np.zeros(count, dtype=np.int64)
    out_bary = np.zeros((count, 3))
    in_v = corner_out
    selected = np.nonzero(in_v >= 0)[0]
    if selected.size == 0:
        return out_sq, out_face, out_bary
    in_rows = np.stack([in_v[selected], charts[selected // 3], groups.ravel()[selected]], axis=1)
    nodes, inverse = unique_rows(np.concatenate([in_rows, key_rows]), return_inverse=True)
    inverse = inverse.ravel()
    node_in, node_key = inverse[:len(selected)], inverse[len(selected):]
    # Two corners of one input face merged into the same output vertex: the same sector.
    position = np.full(3 * len(mesh.faces), -1)
    position[selected] = np.arange(len(selected))
    per_face = position.reshape(-1, 3)
    a_parts, b_parts = [], []
    for i, j in ((0, 1), (1, 2), (2, 0)):
        both = (per_face[:, i] >= 0) & (per_face[:, j] >= 0)
        pa, pb = per_face[both, i], per_face[both, j]
        same = in_v[selected[pa]] == in_v[selected[pb]]
        a_parts.append(node_in[pa[same]])
        b_parts.append(node_in[pb[same]])
    label = _components(len(nodes), np.concatenate(a_parts), np.concatenate(b_parts))
    # (sector, input face) pairs, grown by one ring of faces across edges that are not seams (so never
    # onto the other side of a seam), then each key's candidates.
    pairs = unique_rows(np.stack([label[node_in], selected // 3], axis=1))
    f_a, f_b = _chart_neighbours(mesh, groups)
    order = np.argsort(f_a, kind="stable")
    f_a, f_b = f_a[order], f_b[order]
    lo_n, hi_n = np.searchsorted(f_a, pairs[:, 1], side="left"), np.searchsorted(f_a, pairs[:, 1], side="right")
    grow = np.repeat(np.arange(len(pairs)), hi_n - lo_n)
    step = np.arange(grow.size) - np.repeat(np.cumsum(hi_n - lo_n) - (hi_n - lo_n), hi_n - lo_n)
    grown = np.stack([pairs[grow, 0], f_b[lo_n[grow] + step]], axis=1)
    pairs = unique_rows(np.concatenate([pairs, grown]))
    want = label[node_key]
    starts = np.searchsorted(pairs[:, 0], want, side="left")
    counts = np.searchsorted(pairs[:, 0], want, side="right") - starts
    owner = np.repeat(np.arange(count), counts)
    if owner.size == 0:
        return out_sq, out_face, out_bary
    offsets = np.arange(owner.size) - np.repeat(np.cumsum(counts) - counts, counts)
    candidate = pairs[starts[owner] + offsets, 1]
    d2, bary = _closest_on_triangles(points[owner], tri[candidate, 0], tri[candidate, 1], tri[candidate, 2])
    order = np.lexsort((d2, owner))
    keep = order[np.r_[True, owner[order][1:] != owner[order][:-1]]]
    out_sq[owner[keep]] = d2[keep]
    out_face[owner[keep]] = candidate[keep]
    out_bary[owner[keep]] = bary[keep]
    return out_sq, out_face, out_bary


def is_full_detail(mesh: SkinnedMesh, level: Level) -> bool:
    """The level asked for no decimation (its target is the mesh's whole face count)."""
    return level.target_faces >= len(mesh.faces)


def level_geometry(mesh: SkinnedMesh, level: Level, charts: np.ndarray, groups: np.ndarray | None = None,
                   attributes: str = "interpolate", layout: Sequence[tuple[str, int]] | None = None) -> MeshGeometry:
    """The writer's geometry of one level.

    When the level was simplified with corner groups it says itself which input corner's wedge each
    output corner carries (``level.corner_source``: same seam sector of the same merged vertex, the
    wedge of the merged input vertex nearest to where the vertex went); else :func:`corner_wedges`.
    ``attributes="interpolate"`` adds the corners' interpolated values
    (:func:`interpolate_corner_attributes`; ``groups`` are the :func:`corner_groups` the ``charts``
    were made from, default ``corner_groups(mesh)``); ``"copy"`` leaves every corner its wedge's values;
    ``"solved"`` interpolates too, then gives the attributes of the collapse cost (``layout``, see
    :func:`attribute_cost_inputs`) the solved values of ``level.corner_attributes`` (each wedge's
    attribute-quadric optimum at its vertex, clipped to the input's range of each channel) wherever
    those are defined; wedges of vertices that a
    relaxed seam rule let move or merge (a seam corner slid, a seam crossed: off their own chart, or
    across a discontinuity) have none and keep their interpolated values.

    A full-detail level (ratio 1) is the input's own faces, vertices and wedges, with the level's
    (capped) weights: the decimater drops degenerate and duplicate faces (e.g. the back faces of
    double-sided cards) from the meshes it builds, which a level that asked for no decimation keeps.
    """
    if is_full_detail(mesh, level):
        joints, weights = _input_weights_as_level(mesh, level)
        return MeshGeometry(vertices=mesh.vertices, faces=mesh.faces, joints=joints, weights=weights,
                            face_primitive=mesh.face_primitive, face_wedges=mesh.face_wedges)
    if attributes not in ATTRIBUTE_MODES:
        raise InputError(f"attributes must be one of {', '.join(ATTRIBUTE_MODES)}; got {attributes!r}")
    face_wedges = corner_wedges(mesh, level, charts) if level.corner_source is None \
        else mesh.face_wedges.ravel()[level.corner_source]
    geometry = MeshGeometry(
        vertices=level.vertices,
        faces=level.faces,
        joints=level.joints,
        weights=level.weights,
        face_primitive=mesh.face_primitive[level.source_face],
        face_wedges=face_wedges,
    )
    if attributes in ("interpolate", "solved"):
        values, morph = interpolate_corner_attributes(
            mesh, level.vertices, level.faces, level.source_face, face_wedges, charts,
            corner_groups(mesh) if groups is None else groups, level.vertex_map)
        if attributes == "solved" and level.corner_attributes is not None and layout:
            start = 0
            for name, width in layout:
                solved = level.corner_attributes[:, :, start:start + width]
                start += width
                if name in values:
                    # An optimum is a linear extrapolation: kept inside the input's range of each channel
                    # (colours stay in 0..1 as glTF requires, UVs on the atlas).
                    table = mesh.wedge_attributes[name][:, :width]
                    solved = np.clip(solved, np.nanmin(table, axis=0), np.nanmax(table, axis=0))
                    values[name] = np.where(np.isfinite(solved), solved, values[name])
        geometry.corner_attributes = values or None
        geometry.corner_morph_deltas = morph
    return geometry


def _input_weights_as_level(mesh: SkinnedMesh, level: Level) -> tuple[np.ndarray, np.ndarray]:
    """(n, q) joints / weights of every input vertex: the level's (capped) influences where the level
    has the vertex, else the input's strongest q renormalised (vertices only degenerate faces used)."""
    q = level.joints.shape[1]
    n = len(mesh.vertices)
    k = min(q, mesh.joints.shape[1])
    joints = np.zeros((n, q), dtype=np.int64)
    weights = np.zeros((n, q))
    joints[:, :k] = mesh.joints[:, :k]
    weights[:, :k] = mesh.weights[:, :k]  # sorted by decreasing weight
    weights /= weights.sum(axis=1, keepdims=True)
    mapped = level.vertex_map >= 0
    joints[mapped] = level.joints[level.vertex_map[mapped]]
    weights[mapped] = level.weights[level.vertex_map[mapped]]
    return joints, weights


def _reached(mesh: SkinnedMesh, result: SimplifyResult) -> list[int]:
    return [len(mesh.faces) if is_full_detail(mesh, lv) else lv.n_faces for lv in result.levels]


def _budgets(total_faces: int, levels: Sequence[float | int]) -> tuple[list[float], list[int]]:
    """(ratios, triangle totals) of the levels; floats are ratios in (0, 1], integers face counts."""
    ratios, totals = [], []
    for item in levels:
        if isinstance(item, (bool, np.bool_)):
            raise InputError(f"a level must be a ratio in (0, 1] or a face count, got {item!r}")
        if isinstance(item, (int, np.integer)):
            if item < 1:
                raise InputError(f"a target face count must be at least 1, got {item}")
            count = min(int(item), total_faces)
        else:
            if not 0.0 < float(item) <= 1.0:
                raise InputError(f"ratio must be in (0, 1], got {item}")
            count = max(1, int(round(float(item) * total_faces)))
        totals.append(count)
        ratios.append(count / total_faces if isinstance(item, (int, np.integer)) else float(item))
    return ratios, totals


def _initial_targets(face_counts: np.ndarray, totals: list[int]) -> np.ndarray:
    """(meshes, levels) proportional shares, at least 1 face each, non-increasing along the levels."""
    targets = np.zeros((len(face_counts), len(totals)), dtype=np.int64)
    for i, total in enumerate(totals):
        targets[:, i] = split_budget(total, face_counts, np.ones_like(face_counts), face_counts)
    return np.minimum.accumulate(targets, axis=1)


def _rebalance(targets: np.ndarray, reached: np.ndarray, totals: list[int], face_counts: np.ndarray,
               first: bool) -> np.ndarray:
    """New targets moving each level's miss (reached total - budget) onto the meshes able to take it."""
    new = targets.copy()
    levels = targets.shape[1]
    for i in range(levels):
        miss = int(reached[:, i].sum()) - totals[i]
        if abs(miss) <= max(1, totals[i] // 500):
            continue
        if miss > 0:  # meshes that reached their target can go lower (not below 1 or the next level's target)
            able = reached[:, i] <= targets[:, i]
            room = np.where(able, new[:, i] - 1, 0)
        else:  # meshes below their share can go higher (not above the previous level or their faces)
            ceiling = face_counts if i == 0 else new[:, i - 1]
            room = np.maximum(np.minimum(ceiling, face_counts) - new[:, i], 0)
            room = np.where(reached[:, i] <= targets[:, i], room, 0)
        if room.sum() == 0:
            continue
        need = min(abs(miss), int(room.sum()))
        if first:  # proportional to the shares, so that no mesh is decimated much more than the others
            weights = np.where(room > 0, new[:, i], 0)
        else:  # small residuals: to the largest able mesh, so that only one mesh is decimated again
            weights = np.zeros(len(room))
            weights[int(np.argmax(np.where(room > 0, new[:, i], -1)))] = 1.0
        delta = split_budget(need, weights, np.zeros_like(room), room)
        new[:, i] += -delta if miss > 0 else delta
    # One decimation run per mesh needs non-increasing targets along the levels.
    return np.minimum.accumulate(new, axis=1)


def simplify_asset(
    asset: Asset,
    ratios: Sequence[float | int],
    *,
    poses: str = "auto",
    method: str = "skinlod",
    max_influences: int | None = 4,
    skinned_only: bool = False,
    seams: bool = True,
    normal_crease_deg: float | None = None,
    importance: dict[str, float] | None = None,
    lock_joints: Sequence[str] | None = None,
    importance_color: str | None = None,
    attributes: str = "auto",
    attribute_weights: float | dict[str, float] | None = None,
    progress: Callable[[str, int, int], None] | None = None,
    **options,
) -> LodRun:
    """Simplify every mesh of ``asset`` (skinned, and rigid unless ``skinned_only``) to each level.

    ``ratios``: per level, a ratio in (0, 1] of the simplified meshes' triangles, or an integer triangle
    count. The file's budget of each level is split over the meshes in proportion to their triangles,
    and what a mesh cannot remove is passed to the others (see the module docstring); every mesh takes
    ONE decimation run for all levels per pass. ``poses`` is a pose spec (see
    :func:`skinlod.poses.parse_pose_spec`); "auto" takes 16 frames of the file's animations, or 16 seeded
    random poses (45 degrees) when it has none. Rigid meshes use :func:`rigid_method` of ``method`` in
    their rest pose. ``progress(mesh_name, done, expected)`` is forwarded from the decimater.

    ``seams`` (default): every mesh is simplified with its :func:`corner_groups` (UV, colour, morph and
    material seams stay seams, and every output corner carries a wedge of its own sector);
    ``normal_crease_deg`` makes hard normal edges seams too. ``seams=False`` is the attribute-blind
    run (corners mapped afterwards by :func:`corner_wedges`). Open borders are kept unless
    ``keep_borders=False`` is passed (an option of :func:`skinlod.simplify`).

    ``importance`` (joint name -> factor, see :func:`joint_importance`) scales the cost around those
    joints on every skinned mesh; ``lock_joints``: vertices weighted at least half to these joints (and
    the joints below them) never move. Both are for skinned meshes (rigid ones are left as they are).
    ``importance_color``: a painted mask, ``"ATTR[:CHANNEL][=FACTOR]"`` (e.g. ``"COLOR_0:r=10"``; channel
    r/g/b/a or 0-3, default r; factor at full paint, default 10): every mesh with that attribute takes
    :func:`color_importance` (multiplied with the joints' importance); an error if no mesh has it.

    ``attributes``: "auto" (default) is "solved" with ``seams``, else "interpolate" (measured in
    bench/attributes.py: solved UVs render CesiumMan 21-29 % and the Fox at 10 % 19 % closer to the
    original for 0-10 % more geometric error). "interpolate" gives every output corner the UVs, colours
    and morph deltas of the input surface at its place (:func:`interpolate_corner_attributes`); "copy"
    the values of the one input wedge it maps to (the behaviour before interpolation).

    ``attributes="solved"``: the UVs and colours in the collapse cost take each wedge's solved
    values (the attribute quadric's optimum at the vertex: a least-squares fit over the merged region,
    rather than exact at the corner) and the rest is interpolated; see :func:`level_geometry`.

    ``attribute_weights`` (with ``seams``): the collapse cost includes the error of TEXCOORD_0 and
    COLOR_0 (attribute quadrics, see :func:`skinlod.simplify`), weighted per attribute: a number weights
    every attribute alike, a dict names them (others take :data:`ATTRIBUTE_COST_WEIGHTS`), 0 is the
    geometric cost alone (bit-identical to a run without attributes); None takes
    :data:`DEFAULT_COST_BY_MODE` of ``attributes`` (off for "interpolate" and "copy",
    :data:`ATTRIBUTE_COST_WEIGHTS` for "solved", MORPH off), and a dict's names override that default.
    MORPH weighs the morph targets' position deltas as extra example deformations (each target like
    that many example poses). See :func:`attribute_cost_inputs`.
    """
    if attributes == "auto":
        attributes = "solved" if seams else "interpolate"
    if attributes not in ATTRIBUTE_MODES:
        raise InputError(f"attributes must be auto or one of {', '.join(ATTRIBUTE_MODES)}; got {attributes!r}")
    if method not in METHODS:
        raise InputError(f"method must be one of {', '.join(METHODS)}; got {method!r}")
    user_weights = attribute_weights
    mode_default = DEFAULT_COST_BY_MODE[attributes]
    if attribute_weights is None:
        attribute_weights = mode_default
    elif isinstance(attribute_weights, dict):  # the names given, over the mode's default
        attribute_weights = {**(mode_default or {}), **attribute_weights}
    if not seams and _any_weight(attribute_weights):
        raise InputError("attribute_weights need seams (the attribute quadrics live on the seam-aware wedges); "
                         "drop them or keep the seams")
    if attributes == "solved" and not seams:
        raise InputError("attributes='solved' needs seams (the attribute quadrics live on the seam-aware wedges)")
    from skinlod.poses import parse_pose_spec

    from .io.summary import all_triangles

    t0 = time.perf_counter()
    spec = poses
    if spec == "auto":
        spec = "anim:16" if asset.animations else "random:16:45"
    pose_sets, pose_labels = {}, {}
    for mesh in asset.meshes:
        if mesh.skin_index not in pose_sets:
            pose_sets[mesh.skin_index] = parse_pose_spec(spec, asset, mesh.skin_index)
            pose_labels[mesh.skin_index] = list(pose_sets[mesh.skin_index].labels)
    pose_seconds = time.perf_counter() - t0

    t0 = time.perf_counter()
    notes: list[str] = []
    rigid = [] if skinned_only else [m for m in asset.rigid_meshes if len(m.faces)]
    color_mask = None if importance_color is None else parse_color_mask(importance_color)
    if color_mask is not None:
        painted = [m.name for m in [*asset.meshes, *rigid] if color_mask[0] in m.wedge_attributes]
        if not painted:
            raise InputError(f"{asset.path.name}: no mesh has a {color_mask[0]} attribute to take the importance from")
        notes.append(f"importance from {color_mask[0]} channel {color_mask[1]} (x{1 + color_mask[2]:g} at full "
                     f"paint) on {', '.join(painted)}")
    while True:  # restarts only when a rigid mesh turns out to have nothing to simplify
        jobs = [*asset.meshes, *rigid]
        try:
            run = _allocate_and_decimate(asset, jobs, ratios, pose_sets, method, max_influences, progress, options,
                                         seams, normal_crease_deg, importance, lock_joints, attributes,
                                         attribute_weights, color_mask)
            break
        except _RigidFailure as failure:
            rigid.remove(failure.mesh)
            notes.append(f"rigid mesh {failure.mesh.name!r} left unchanged: {failure.error}")
    if user_weights is not None:
        notes += _unused_weights(jobs, user_weights)
    run.pose_labels = pose_labels
    run.untouched_triangles = max(all_triangles(asset.gltf) - sum(len(m.faces) for m in jobs), 0)
    if run.untouched_triangles:
        why = "rigid meshes, skinned only" if skinned_only else "meshes not simplified"
        notes.append(f"kept {run.untouched_triangles} triangles as they are ({why})")
    run.report = notes + run.report
    run.seconds = {"poses": pose_seconds, "decimate": time.perf_counter() - t0}
    return run


def _any_weight(attribute_weights) -> bool:
    """Whether attribute weights (None, a number or name -> number) put any attribute in the cost."""
    if isinstance(attribute_weights, dict):
        return any(attribute_weights.values())
    return bool(attribute_weights)


def _unused_weights(jobs: Sequence[SkinnedMesh], attribute_weights) -> list[str]:
    """Report lines for attribute weights the user set on attributes no mesh has."""
    if not isinstance(attribute_weights, dict):
        return []
    lines = []
    for name, w in attribute_weights.items():
        if not w:
            continue
        has = any(m.morph_targets if name == "MORPH" else name in m.wedge_attributes for m in jobs)
        if not has:
            what = "morph targets" if name == "MORPH" else f"a {name} attribute"
            lines.append(f"attribute weight of {name} has no effect: no mesh has {what}")
    return lines


class _RigidFailure(Exception):
    def __init__(self, mesh: SkinnedMesh, error: Exception):
        super().__init__(str(error))
        self.mesh, self.error = mesh, error


def _allocate_and_decimate(asset: Asset, jobs: list[SkinnedMesh], ratios, pose_sets: dict, method: str,
                           max_influences, progress, options: dict, seams: bool = True,
                           normal_crease_deg: float | None = None, importance: dict[str, float] | None = None,
                           lock_joints: Sequence[str] | None = None, attributes: str = "interpolate",
                           attribute_weights: float | dict[str, float] | None = None,
                           color_mask: tuple[str, int, float] | None = None) -> LodRun:
    face_counts = np.array([len(m.faces) for m in jobs], dtype=np.int64)
    if len(jobs) == 0 or face_counts.sum() == 0:
        raise InputError(f"{asset.path.name}: no triangles to simplify")
    level_ratios, totals = _budgets(int(face_counts.sum()), ratios)
    if any(b > a for a, b in zip(totals, totals[1:])):  # one greedy run makes the levels finest first
        raise InputError(f"levels must not grow from the first to the last: budgets {totals} for {list(ratios)}")
    run = LodRun(meshes=[], ratios=level_ratios, pose_labels={}, budgets=totals)
    identity = np.eye(4)[None, None]
    groups = [corner_groups(m, normal_crease_deg) for m in jobs]
    per_mesh: list[dict] = []
    layouts: list[list[tuple[str, int]] | None] = []
    for mesh, group in zip(jobs, groups):
        extra = dict(options, corner_groups=group) if seams else dict(options)
        n_poses = len(pose_sets[mesh.skin_index].matrices) if mesh.is_skinned else 1
        cost = attribute_cost_inputs(mesh, attribute_weights, n_poses) if seams else None
        layouts.append(None if cost is None else cost[2])
        if cost is not None:
            extra["corner_attributes"], extra["attribute_weights"], _ = cost
        if mesh.is_skinned and importance:
            extra["vertex_importance"] = joint_importance(asset, mesh, importance)
        if color_mask is not None and color_mask[0] in mesh.wedge_attributes:
            painted = color_importance(mesh, *color_mask)
            extra["vertex_importance"] = extra.get("vertex_importance", 1.0) * painted
        if mesh.is_skinned and lock_joints:
            extra["locked"] = joint_weight(asset, mesh, list(lock_joints)) >= 0.5
        per_mesh.append(extra)

    def decimate(k: int, targets: np.ndarray) -> SimplifyResult:
        mesh = jobs[k]
        mesh_options = per_mesh[k]
        callback = None
        if progress is not None:
            callback = lambda done, expected, name=mesh.name: progress(name, done, expected)  # noqa: E731
        levels = [int(t) for t in targets]
        if mesh.is_skinned:
            return simplify(mesh.vertices, mesh.faces, mesh.joints, mesh.weights, pose_sets[mesh.skin_index].matrices,
                            levels=levels, method=method, max_influences=max_influences, progress=callback,
                            **mesh_options)
        n = len(mesh.vertices)
        try:
            return simplify(mesh.vertices, mesh.faces, np.zeros((n, 1), dtype=np.int64), np.ones((n, 1)), identity,
                            levels=levels, method=rigid_method(method), max_influences=1, progress=callback,
                            **mesh_options)
        except (InputError, ValueError) as exc:  # the core says ValueError for "no usable face"
            raise _RigidFailure(mesh, exc) from None

    targets = _initial_targets(face_counts, totals)
    results: list[SimplifyResult] = [decimate(k, targets[k]) for k in range(len(jobs))]
    runs = np.ones(len(jobs), dtype=np.int64)
    reached = np.array([_reached(m, r) for m, r in zip(jobs, results)], dtype=np.int64).reshape(targets.shape)
    for p in range(1, MAX_PASSES):
        new = _rebalance(targets, reached, totals, face_counts, first=p == 1)
        again = np.nonzero((new != targets).any(axis=1))[0]
        if again.size == 0:
            break
        targets = new
        run.passes = p + 1
        for k in again:
            results[k] = decimate(int(k), targets[k])
            runs[k] += 1
            reached[k] = _reached(jobs[k], results[k])

    charts: dict[int, np.ndarray] = {}
    for k, (mesh, result) in enumerate(zip(jobs, results)):
        if mesh.mesh_index not in charts:
            charts[mesh.mesh_index] = uv_charts(mesh, groups[k])
        geometries = [level_geometry(mesh, lv, charts[mesh.mesh_index], groups[k], attributes, layouts[k])
                      for lv in result.levels]
        lods = MeshLods(mesh=mesh, result=result, geometries=geometries, targets=[int(t) for t in targets[k]],
                        runs=int(runs[k]))
        run.meshes.append(lods)
        run.report += [f"{mesh.name}: {line}" for line in mesh.report + result.report]
        stalls = [i for i, s in enumerate(lods.stalled) if s]
        if stalls:
            i = stalls[0]
            run.report.append(f"{mesh.name}: no legal collapse left at {lods.reached[i]} triangles "
                              f"(level {i}: target {lods.targets[i]})")
    for i, (total, budget) in enumerate(zip(run.triangle_counts(), totals)):
        # A collapse removes two triangles (one at a border): a level can land one or two off.
        if abs(total - budget) <= max(0.02 * budget, 2):
            continue
        why = "the meshes could not remove more" if total > budget else "the last collapses removed more than asked"
        run.report.append(f"level {i}: {total} triangles for a budget of {budget} "
                          f"({100 * (total - budget) / budget:+.1f} %): {why}")
    return run

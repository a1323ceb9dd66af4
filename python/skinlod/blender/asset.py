"""Blender's data as skinlod's: the arrays :mod:`skinlod.blender.scene` reads -> an :class:`Asset`.

No Blender here (numpy only). The mesh becomes a :class:`SkinnedMesh` the way a glTF exporter would
store it: one wedge per distinct (Blender vertex, material, UVs, colours, normal) of the face corners,
welded by exact position as :func:`skinlod.io.read_gltf` does. The armature becomes a node hierarchy
(a root node mapping armature space to the mesh object's space, then one node per bone) whose skinning
matrices are exactly what Blender's Armature modifier applies::

    M_b = mesh_from_armature @ pose_b @ inverse(rest_b) @ armature_from_mesh

(``pose_b`` / ``rest_b``: the bone's posed / rest matrix in armature space), and the actions become
clips baked per frame. So :func:`skinlod.pipeline.simplify_asset`, pose specs (``anim:16``,
``random:16:45``...), joint importance and :mod:`skinlod.poses` run unchanged on Blender data.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from skinlod.errors import InputError
from skinlod.io import AnimationChannel, AnimationClip, Asset, Skeleton, SkinnedMesh
from skinlod.io._container import GltfSource
from skinlod.io.transforms import matrix_to_quaternion
from skinlod.io.reader import compact_influences, weld_positions

# Name of the extra joint that stands for "no bone": Blender leaves unweighted vertices in place.
UNWEIGHTED_JOINT = "(unweighted)"
# Example-pose specs of the add-on's pose choices (the command line's syntax, see skinlod.poses).
POSE_CHOICES = {"ACTIONS": "anim:16", "RANDOM": "random:16:45", "BOTH": "anim:16+random:8"}


@dataclass
class BlenderMesh:
    """One mesh object's data as read through ``foreach_get`` (object space, float64)."""

    name: str
    positions: np.ndarray          # (v,3) Blender vertex positions
    corner_vertex: np.ndarray      # (c,) int64 Blender vertex of every face corner (loop)
    triangles: np.ndarray          # (m,3) int64 corners of every loop triangle
    triangle_material: np.ndarray  # (m,) int64 material slot of every triangle
    # glTF-style attribute name ("TEXCOORD_0", "COLOR_0", "NORMAL") -> (c,k) values per corner
    corner_attributes: dict[str, np.ndarray]
    group_joints: np.ndarray       # (v,s) int64 bone index of each vertex's bone groups (0 padded)
    group_weights: np.ndarray      # (v,s) float64 their weights (0 padded)
    shape_keys: list[tuple[str, np.ndarray]] = field(default_factory=list)  # (name, (v,3) deltas to the basis)
    vertex_groups: dict[str, np.ndarray] = field(default_factory=dict)  # group name -> (v,) weight, all groups
    # per material slot, the TEXCOORD_n its textures read (none: UV seams there are no seams, as in glTF)
    material_texcoords: list[set[str]] = field(default_factory=list)


@dataclass
class BlenderClip:
    """One action, baked: armature-space pose matrices of every bone at every sampled frame."""

    name: str
    times: np.ndarray   # (K,) seconds, increasing
    poses: np.ndarray   # (K,B,4,4)


@dataclass
class BlenderArmature:
    bone_names: list[str]
    parents: np.ndarray             # (B,) int64 parent bone, -1 for roots
    rest: np.ndarray                # (B,4,4) bone rest matrices (``bone.matrix_local``, armature space)
    mesh_from_armature: np.ndarray  # (4,4) mesh object space <- armature object space (at rest)
    clips: list[BlenderClip] = field(default_factory=list)


def influence_arrays(vertex_count: int, vertex_index: np.ndarray, bone: np.ndarray, weight: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """(v,s) joints / weights from flat (vertex, bone, weight) entries (s = most entries on a vertex)."""
    vertex_index = np.asarray(vertex_index, dtype=np.int64)
    order = np.argsort(vertex_index, kind="stable")
    vertex_index, bone, weight = vertex_index[order], np.asarray(bone)[order], np.asarray(weight)[order]
    counts = np.bincount(vertex_index, minlength=vertex_count)
    slots = max(int(counts.max(initial=0)), 1)
    rank = np.arange(len(vertex_index)) - np.repeat(np.cumsum(counts) - counts, counts)
    joints = np.zeros((vertex_count, slots), dtype=np.int64)
    weights = np.zeros((vertex_count, slots))
    joints[vertex_index, rank] = bone
    weights[vertex_index, rank] = weight
    return joints, weights


def skinned_mesh(data: BlenderMesh, bone_count: int) -> SkinnedMesh:
    """The :class:`SkinnedMesh` of a Blender mesh; bone ``bone_count`` is :data:`UNWEIGHTED_JOINT`."""
    where = f"object {data.name!r}"
    if len(data.triangles) == 0:
        raise InputError(f"{where} has no faces")
    if not np.all(np.isfinite(data.positions)):
        raise InputError(f"{where} has vertices with NaN or infinite coordinates")
    report: list[str] = []
    corner_material = np.zeros(len(data.corner_vertex), dtype=np.int64)
    corner_material[data.triangles.ravel()] = np.repeat(data.triangle_material, 3)
    names = sorted(data.corner_attributes)
    columns = [data.corner_vertex[:, None].astype(np.float64), corner_material[:, None].astype(np.float64)]
    columns += [np.nan_to_num(data.corner_attributes[n], nan=np.inf) for n in names]
    _, first_corner, wedge_of_corner = np.unique(np.concatenate(columns, axis=1), axis=0, return_index=True,
                                                 return_inverse=True)
    wedge_of_corner = np.asarray(wedge_of_corner).ravel()
    wedge_blender_vertex = data.corner_vertex[first_corner]
    face_wedges = wedge_of_corner[data.triangles]

    first_vertex, vertex_of_blender = weld_positions(data.positions)
    if len(first_vertex) < len(data.positions):
        report.append(f"welded {len(data.positions)} stored vertices into {len(first_vertex)}")
    wedge_vertex = vertex_of_blender[wedge_blender_vertex]

    weights = np.where(data.group_weights > 0, data.group_weights, 0.0)
    joints, weights, counts, _ = compact_influences(data.group_joints, weights)
    unweighted = counts == 0
    if unweighted[np.unique(data.corner_vertex[data.triangles])].any():
        report.append(f"{int(unweighted.sum())} vertices have no bone weight: they stay in place, as in Blender")
    joints[unweighted, 0] = bone_count
    weights[unweighted, 0] = 1.0
    weights /= weights.sum(axis=1, keepdims=True)
    vertex_joints, vertex_weights = joints[first_vertex], weights[first_vertex]
    k = max(int((vertex_weights > 0).sum(axis=1).max(initial=1)), 1)

    attributes = {n: data.corner_attributes[n][first_corner].astype(np.float64) for n in names}
    targets = [{"POSITION": np.asarray(delta, dtype=np.float64)[wedge_blender_vertex]} for _, delta in data.shape_keys]
    wedge_primitive = corner_material[first_corner].astype(np.int32)
    materials = np.unique(wedge_primitive)
    widths = {n: int(a.shape[1]) for n, a in attributes.items()}
    return SkinnedMesh(
        mesh_index=0, node_indices=[], name=data.name, skin_index=0,
        vertices=data.positions[first_vertex].astype(np.float64), faces=wedge_vertex[face_wedges],
        joints=vertex_joints[:, :k].astype(np.int32), weights=vertex_weights[:, :k],
        face_primitive=data.triangle_material.astype(np.int32), face_wedges=face_wedges.astype(np.int64),
        wedge_vertex=wedge_vertex, wedge_primitive=wedge_primitive, wedge_attributes=attributes,
        morph_targets=targets, report=report,
        primitive_attributes={int(p): dict(widths) for p in materials},
        primitive_target_attributes={int(p): [["POSITION"]] * len(targets) for p in materials},
        wedge_joints=joints[wedge_blender_vertex], wedge_weights=weights[wedge_blender_vertex],
        stored_weight_sums=data.group_weights.sum(axis=1)[wedge_blender_vertex],
        wedge_influences=counts[wedge_blender_vertex])


def _trs(matrices: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(...,4,4) affine matrices -> translation (...,3), rotation (...,4) x,y,z,w, scale (...,3)."""
    linear = matrices[..., :3, :3]
    scale = np.linalg.norm(linear, axis=-2)
    scale = np.where(np.linalg.det(linear)[..., None] < 0, scale * np.array([-1.0, 1.0, 1.0]), scale)
    safe = np.where(np.abs(scale) > 1e-30, scale, 1.0)
    return matrices[..., :3, 3].copy(), matrix_to_quaternion(linear / safe[..., None, :]), scale


def _continuous(rotation: np.ndarray) -> np.ndarray:
    """(K,4) quaternions with signs flipped so that consecutive keys are in the same hemisphere."""
    out = rotation.copy()
    for i in range(1, len(out)):
        if out[i] @ out[i - 1] < 0:
            out[i] = -out[i]
    return out


def _local(poses: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """(...,B,4,4) armature-space matrices -> each bone's matrix relative to its parent."""
    local = poses.copy()
    child = np.nonzero(parents >= 0)[0]
    local[..., child, :, :] = np.linalg.inv(poses[..., parents[child], :, :]) @ poses[..., child, :, :]
    return local


def _node(name: str, matrix: np.ndarray, children: Sequence[int]) -> dict:
    t, r, s = _trs(matrix)
    node = {"name": name, "translation": t.tolist(), "rotation": r.tolist(), "scale": s.tolist()}
    if children:
        node["children"] = [int(c) for c in children]
    return node


def _materials_and_primitives(mesh: SkinnedMesh, texcoords: list[set[str]]) -> tuple[list, list, list]:
    """glTF-shaped materials (a texture reference per UV set a slot reads), one primitive per material
    slot and its index accessor (the triangle count the budget reads)."""
    slots = max(len(texcoords), int(mesh.face_primitive.max(initial=0)) + 1)
    materials = [{"textures": [{"baseColorTexture": {"index": 0, "texCoord": int(name.split("_")[1])}}
                               for name in sorted(texcoords[k] if k < len(texcoords) else ())]}
                 for k in range(slots)]
    counts = np.bincount(mesh.face_primitive, minlength=slots)
    accessors = [{"count": 3 * int(c)} for c in counts]
    primitives = [{"mode": 4, "indices": k, "material": k} for k in range(slots)]
    return materials, primitives, accessors


def armature_asset(mesh: SkinnedMesh, armature: BlenderArmature, label: str,
                   material_texcoords: list[set[str]] | None = None) -> Asset:
    """An :class:`Asset` of one skinned mesh and its armature: node 0 is the armature object (in the
    mesh's space), node 1 + b is bone b, node 1 + B the :data:`UNWEIGHTED_JOINT` (always at rest).

    ``source.gltf`` is the glTF-shaped description of that scene graph which skinlod's posing, seams
    and budget read (nodes, the skin, which UV sets the materials read, the triangle count); no file is
    written or read.
    """
    bones = len(armature.bone_names)
    parents = np.asarray(armature.parents, dtype=np.int64)
    rest = np.asarray(armature.rest, dtype=np.float64)
    if rest.shape != (bones, 4, 4) or not np.all(np.isfinite(rest)):
        raise InputError(f"armature of {label!r}: bone rest matrices must be finite, shape ({bones}, 4, 4)")
    if np.any(np.abs(np.linalg.det(rest[:, :3, :3])) < 1e-12):
        raise InputError(f"armature of {label!r}: a bone has a degenerate (zero-size) rest matrix")
    mesh_from_armature = np.asarray(armature.mesh_from_armature, dtype=np.float64)
    rest_local = _local(rest, parents)
    nodes = [_node("armature", mesh_from_armature, [1 + b for b in np.nonzero(parents < 0)[0]] + [1 + bones])]
    for b, name in enumerate(armature.bone_names):
        nodes.append(_node(name, rest_local[b], [1 + c for c in np.nonzero(parents == b)[0]]))
    nodes.append(_node(UNWEIGHTED_JOINT, np.eye(4), []))
    armature_from_mesh = np.linalg.inv(mesh_from_armature)
    inverse_bind = np.concatenate([np.linalg.inv(rest) @ armature_from_mesh, armature_from_mesh[None]])
    skeleton = Skeleton(skin_index=0, joint_nodes=np.arange(1, bones + 2, dtype=np.int64),
                        joint_names=[*armature.bone_names, UNWEIGHTED_JOINT], inverse_bind=inverse_bind,
                        name="armature")
    clips = []
    for index, clip in enumerate(armature.clips):
        times = np.asarray(clip.times, dtype=np.float64)
        poses = np.asarray(clip.poses, dtype=np.float64)
        if poses.shape != (len(times), bones, 4, 4) or len(times) == 0:
            raise InputError(f"action {clip.name!r}: poses must be ({len(times)}, {bones}, 4, 4), got {poses.shape}")
        if not (np.all(np.isfinite(poses)) and np.all(np.diff(times) > 0)):
            raise InputError(f"action {clip.name!r}: non-finite poses or times that do not increase")
        t, r, s = _trs(_local(poses, parents))
        channels = []
        for b in range(bones):
            for path, values in (("translation", t[:, b]), ("rotation", _continuous(r[:, b])), ("scale", s[:, b])):
                channels.append(AnimationChannel(node=1 + b, path=path, interpolation="LINEAR", times=times,
                                                 values=values))
        clips.append(AnimationClip(index=index, name=clip.name, start=float(times[0]), end=float(times[-1]),
                                   key_count=len(times), channels=channels))
    materials, primitives, accessors = _materials_and_primitives(mesh, material_texcoords or [])
    gltf = {"asset": {"version": "2.0"}, "nodes": nodes, "scenes": [{"nodes": [0]}],
            "skins": [{"joints": list(range(1, bones + 2))}], "materials": materials, "accessors": accessors,
            "meshes": [{"name": mesh.name, "primitives": primitives}]}
    path = Path(label)
    source = GltfSource(path=path, gltf=gltf, buffers=[], base_dir=Path("."), is_glb=False)
    return Asset(path=path, source=source, meshes=[mesh], skeletons={0: skeleton}, animations=clips)


@dataclass
class LodSettings:
    """What the add-on's panel (and the FBX command line) choose; see :meth:`pipeline_arguments`."""

    levels: list[float | int]                 # ratios in (0, 1] or triangle targets, decreasing
    max_influences: int | None = 4
    poses: str = "auto"                       # a pose spec, or a key of POSE_CHOICES
    importance: dict[str, float] = field(default_factory=dict)  # bone name -> factor (bone and children)
    importance_group: str | None = None       # a vertex group painted as an importance mask
    importance_group_factor: float = 4.0      # importance where the group's weight is 1
    seams: bool = True
    crease_angle: float | None = None         # degrees: hard normal edges sharper than this stay seams
    normals: str = "recompute"                # "recompute" | "copy"
    method: str = "skinlod"

    def pose_spec(self, has_actions: bool) -> str:
        """The pose spec for an armature with or without actions (without, the action choices take the
        random poses, as the command line's ``auto`` does)."""
        if self.poses in ("auto", "ACTIONS") or (self.poses == "BOTH" and not has_actions):
            return "anim:16" if has_actions else "random:16:45"
        return POSE_CHOICES.get(self.poses, self.poses)


def vertex_group_importance(data: BlenderMesh, mesh: SkinnedMesh, group: str, factor: float) -> np.ndarray:
    """(n,) importance of every welded vertex: 1 + (factor - 1) x the group's weight (its largest over the
    Blender vertices welded into it)."""
    if group not in data.vertex_groups:
        raise InputError(f"object {data.name!r} has no vertex group {group!r}")
    if not (np.isfinite(factor) and factor > 0):
        raise InputError(f"importance factor of vertex group {group!r} must be > 0, got {factor!r}")
    weight = np.zeros(len(mesh.vertices))
    _, vertex_of_blender = weld_positions(data.positions)
    np.maximum.at(weight, vertex_of_blender, np.clip(data.vertex_groups[group], 0.0, 1.0))
    return 1.0 + (float(factor) - 1.0) * weight


def parse_levels(text: str, triangles: bool) -> list[float | int]:
    """``"0.5,0.25,0.1"`` (ratios in (0, 1]) or, with ``triangles``, ``"2000,800"`` (triangle counts),
    decreasing from LOD1; InputError naming the bad item otherwise."""
    items = [t.strip() for t in str(text).split(",")]
    if not items or any(not t for t in items):
        raise InputError(f"levels: an empty item in {text!r}")
    values: list[float | int] = []
    for item in items:
        try:
            value = int(item) if triangles else float(item)
        except ValueError:
            kind = "a whole number of triangles" if triangles else "a ratio"
            raise InputError(f"levels: {item!r} is not {kind}") from None
        if triangles and value < 1:
            raise InputError(f"levels: a triangle target must be at least 1, got {item}")
        if not triangles and not (np.isfinite(value) and 0.0 < value <= 1.0):
            raise InputError(f"levels: a ratio must be in (0, 1], got {item}")
        values.append(value)
    if any(b >= a for a, b in zip(values, values[1:])):
        raise InputError(f"levels must decrease from LOD1 to the last level, got {text}")
    return values


def parse_importance(text: str) -> dict[str, float]:
    """``"head=4,hand_L=2"`` -> {bone: factor > 0}; empty text -> {}."""
    out: dict[str, float] = {}
    for item in (t.strip() for t in str(text).split(",")):
        if not item:
            continue
        name, sep, value = item.rpartition("=")
        try:
            factor = float(value)
        except ValueError:
            factor = float("nan")
        if not sep or not name.strip() or not (np.isfinite(factor) and factor > 0):
            raise InputError(f"bone importance: expected BONE=FACTOR with FACTOR > 0, got {item!r}")
        out[name.strip()] = factor
    return out

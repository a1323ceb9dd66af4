"""The arrays skinlod works on, as read from a glTF file (and handed back to the writer).

Matrices are row-major mathematical matrices acting on column vectors, ``M @ [x, y, z, 1]``
(glTF stores them column-major; the reader transposes).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Union

import numpy as np
import pygltflib

from skinlod.errors import InputError

from ._container import GltfSource
from .transforms import NodeGraph

AnimationRef = Union[None, int, str]


@dataclass
class Skeleton:
    """One glTF skin. Bone ``b`` is ``skin.joints[b]``."""

    skin_index: int
    joint_nodes: np.ndarray   # (B,) int64, glTF node index of each bone
    joint_names: list[str]
    inverse_bind: np.ndarray  # (B,4,4) float64 (identity when the skin has no inverseBindMatrices)
    name: str = ""

    @property
    def bone_count(self) -> int:
        return len(self.joint_nodes)


@dataclass
class MeshGeometry:
    """One level of (simplified) geometry for a SkinnedMesh, in the terms the writer needs.

    For a rigid mesh (``skin_index is None``) ``joints`` / ``weights`` are ignored (may be None).

    Every corner names an ORIGINAL wedge (``face_wedges``): its attribute set (seam sector, chart) and
    the source of every attribute it copies. ``corner_attributes`` / ``corner_morph_deltas`` optionally
    give per-corner VALUES that override the copy (e.g. UVs interpolated at the corner's place on the
    input surface, see :func:`skinlod.pipeline.interpolate_corner_attributes`); the writer then emits
    one glTF vertex per distinct (vertex, written attribute values) of each primitive. Rows of a
    primitive that lacks the attribute are ignored (may be NaN).
    """

    vertices: np.ndarray        # (n,3) float
    faces: np.ndarray           # (m,3) int into vertices
    joints: np.ndarray | None   # (n,q) int bone indices, unused slots 0
    weights: np.ndarray | None  # (n,q) float, rows sum to 1
    face_primitive: np.ndarray  # (m,) int, ORIGINAL primitive (material) of each face
    face_wedges: np.ndarray     # (m,3) int, ORIGINAL wedge whose attributes / morph deltas each corner copies
    # attribute name (e.g. "TEXCOORD_0") -> (m,3,c) float values per corner, overriding the wedge copy
    corner_attributes: dict[str, np.ndarray] | None = None
    # per morph target (all of the mesh's targets, in order): attribute -> (m,3,3) deltas per corner
    corner_morph_deltas: list[dict[str, np.ndarray]] | None = None


@dataclass
class SkinnedMesh:
    """All triangle primitives of one glTF mesh instanced by skinned node(s), welded by position.

    The same record describes a RIGID mesh (``skin_index is None``, in :attr:`Asset.rigid_meshes`): a mesh
    instanced only by nodes without a skin, e.g. a part parented to a joint node. It moves rigidly with
    its node, so it is one bone: ``joints`` is zeros (n,1) and ``weights`` ones (n,1); the writer emits its
    primitives without JOINTS_n / WEIGHTS_n.
    """

    mesh_index: int
    node_indices: list[int]
    name: str
    skin_index: int | None      # None: a rigid (unskinned) mesh
    vertices: np.ndarray        # (n,3) float64 welded rest positions (POSITION as stored)
    faces: np.ndarray           # (m,3) int64 into vertices (degenerate faces kept)
    joints: np.ndarray          # (n,k) int32 bone indices, zero-padded, k = max influences used
    weights: np.ndarray         # (n,k) float64 >= 0, rows sum to 1, sorted by decreasing weight
    face_primitive: np.ndarray  # (m,) int32 primitive index within the glTF mesh
    face_wedges: np.ndarray     # (m,3) int64 into the wedge table (one wedge = one stored vertex of one primitive)
    wedge_vertex: np.ndarray    # (w,) int64 welded vertex of each wedge
    wedge_primitive: np.ndarray  # (w,) int32
    wedge_attributes: dict[str, np.ndarray]  # name -> (w,c) float64; NaN rows where the primitive lacks it
    morph_targets: list[dict[str, np.ndarray]]  # per target: attribute -> (w,3) float64 deltas (0 where absent)
    report: list[str]
    # Beyond the required fields: what the writer and inspect() need.
    primitive_attributes: dict[int, dict[str, int]] = field(default_factory=dict)  # prim -> {attr: components}
    primitive_target_attributes: dict[int, list[list[str]]] = field(default_factory=dict)  # prim -> per target
    primitive_attribute_formats: dict[int, dict[str, tuple[int, bool]]] = field(default_factory=dict)
    # prim -> {attr: (componentType, normalized)} as stored, so the writer re-encodes copied attributes alike
    other_primitives: list[int] = field(default_factory=list)  # points/lines primitives, kept as they are
    wedge_joints: np.ndarray | None = None   # (w,k) int32 per stored vertex (before welding)
    wedge_weights: np.ndarray | None = None  # (w,k) float64 per stored vertex, renormalised
    stored_weight_sums: np.ndarray | None = None  # (w,) float64 weight sums as stored
    wedge_influences: np.ndarray | None = None  # (w,) int64 non-zero weights per stored vertex

    @property
    def max_influences(self) -> int:
        return int(self.joints.shape[1])

    @property
    def is_skinned(self) -> bool:
        return self.skin_index is not None

    def geometry(self) -> MeshGeometry:
        """The unsimplified geometry as a writer replacement (a round trip writes the mesh back)."""
        return MeshGeometry(vertices=self.vertices, faces=self.faces, joints=self.joints, weights=self.weights,
                            face_primitive=self.face_primitive, face_wedges=self.face_wedges)


@dataclass
class AnimationChannel:
    node: int
    path: str                 # "translation" | "rotation" | "scale" | "weights"
    interpolation: str        # "LINEAR" | "STEP" | "CUBICSPLINE"
    times: np.ndarray         # (K,) float64, increasing
    values: np.ndarray        # (K,c) float64, or (K,3,c) [in-tangent, value, out-tangent] for CUBICSPLINE


@dataclass
class AnimationClip:
    index: int
    name: str
    start: float              # earliest key time (s)
    end: float                # latest key time (s)
    key_count: int            # most keys of any channel
    channels: list[AnimationChannel]

    @property
    def duration(self) -> float:
        return self.end - self.start


@dataclass
class Asset:
    """A glTF file read for simplification. Its ``source`` keeps the JSON and bytes for the writer.

    ``meshes`` are the skinned meshes; ``rigid_meshes`` the triangle meshes instanced only by nodes
    without a skin (``skin_index is None``; empty when read with ``rigid=False``).
    """

    path: Path
    source: GltfSource
    meshes: list[SkinnedMesh]
    skeletons: dict[int, Skeleton]
    animations: list[AnimationClip]
    report: list[str] = field(default_factory=list)
    rigid_meshes: list[SkinnedMesh] = field(default_factory=list)

    @property
    def all_meshes(self) -> list[SkinnedMesh]:
        """Skinned then rigid meshes."""
        return [*self.meshes, *self.rigid_meshes]

    @cached_property
    def document(self):
        """The pygltflib ``GLTF2`` document (built on first use: decoding it is slow on big files)."""
        document = pygltflib.GLTF2.from_json(json.dumps(self.source.gltf), infer_missing=True)
        if self.source.is_glb and self.source.buffers:
            document.set_binary_blob(self.source.buffers[0])
        document._path = self.path.parent
        document._name = self.path.name
        return document

    @property
    def gltf(self) -> dict:
        """The raw glTF JSON document (do not edit; the writer works on a copy)."""
        return self.source.gltf

    def mesh(self, mesh_index: int) -> SkinnedMesh:
        """The skinned or rigid mesh read from glTF mesh ``mesh_index``."""
        for mesh in self.all_meshes:
            if mesh.mesh_index == mesh_index:
                return mesh
        rigid = f", rigid meshes: {[m.mesh_index for m in self.rigid_meshes]}" if self.rigid_meshes else ""
        raise InputError(f"{self.path.name}: mesh {mesh_index} is not a skinned mesh "
                         f"(skinned meshes: {[m.mesh_index for m in self.meshes]}{rigid})")

    def animation(self, ref: AnimationRef) -> AnimationClip:
        """A clip by index or by name (the first of that name)."""
        clips = self.animations
        if isinstance(ref, (int, np.integer)) and not isinstance(ref, bool):
            if 0 <= int(ref) < len(clips):
                return clips[int(ref)]
            raise InputError(f"{self.path.name}: animation {ref} does not exist (the file has {len(clips)})")
        if isinstance(ref, str):
            for clip in clips:
                if clip.name == ref:
                    return clip
            names = ", ".join(repr(c.name) for c in clips) or "none"
            raise InputError(f"{self.path.name}: no animation named {ref!r} (animations: {names})")
        raise InputError(f"animation must be None, an index or a name, not {ref!r}")

    @cached_property
    def node_graph(self) -> NodeGraph:
        """Parents and rest transforms of every node (see :mod:`skinlod.io.transforms`)."""
        return NodeGraph.from_gltf(self.source)

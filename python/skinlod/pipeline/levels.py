"""A decimated level as the writer's geometry: corners mapped to wedges, attribute values filled in.

Owns :func:`level_geometry` (a :class:`skinlod.api.Level` of one mesh -> :class:`skinlod.io.MeshGeometry`),
choosing per attribute mode between interpolated, copied and solved corner values.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from skinlod.api import Level
from skinlod.errors import InputError
from skinlod.io import MeshGeometry, SkinnedMesh

from .attribute_cost import ATTRIBUTE_MODES
from .seams import SHADING_ATTRIBUTES, corner_groups, corner_wedges
from .surface import interpolate_corner_attributes
from .uv_fit import fit_corner_uvs


def is_full_detail(mesh: SkinnedMesh, level: Level) -> bool:
    """The level asked for no decimation (its target is the mesh's whole face count)."""
    return level.target_faces >= len(mesh.faces)


def level_geometry(mesh: SkinnedMesh, level: Level, charts: np.ndarray, groups: np.ndarray | None = None,
                   attributes: str = "interpolate", layout: Sequence[tuple[str, int]] | None = None,
                   fit_uvs: bool = False) -> MeshGeometry:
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
    across a discontinuity) have none and keep their interpolated values. ``fit_uvs`` then fits the
    ``TEXCOORD_n`` values to where the input's texture lands on the level (:func:`fit_corner_uvs`; part
    of the refit).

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
        groups = corner_groups(mesh) if groups is None else groups
        values, morph = interpolate_corner_attributes(
            mesh, level.vertices, level.faces, level.source_face, face_wedges, charts, groups, level.vertex_map)
        if attributes == "solved" and level.corner_attributes is not None and layout:
            start = 0
            for name, width in layout:
                solved = level.corner_attributes[:, :, start:start + width]
                start += width
                if name in values and name not in SHADING_ATTRIBUTES:  # normals: the writer recomputes them
                    # An optimum is a linear extrapolation: kept inside the input's range of each channel
                    # (colours stay in 0..1 as glTF requires, UVs on the atlas).
                    table = mesh.wedge_attributes[name][:, :width]
                    solved = np.clip(solved, np.nanmin(table, axis=0), np.nanmax(table, axis=0))
                    values[name] = np.where(np.isfinite(solved), solved, values[name])
        if fit_uvs and values:
            values = fit_corner_uvs(mesh, level.vertices, level.faces, level.source_face, face_wedges, charts,
                                    groups, values)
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

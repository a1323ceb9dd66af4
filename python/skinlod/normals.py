"""How a mesh's own normals shade it, and how faceted a level comes out.

    from skinlod.normals import normal_style, faceting
    normal_style(mesh)                          # "faceted", "creased", "smooth" or "none" (no NORMAL)
    faceting(vertices, faces, corner_normals)   # mean angle (degrees) of each corner normal to its own face's

The pipeline reads the style to choose its default (skinlod.pipeline): a FACETED mesh (flat shading:
its vertices split by face and every corner normal its face's normal, e.g. RobotExpressive, mean
0.0-2.4 degrees; one normal per vertex is smooth however close it lies to the faces') is written with
face normals on every level; a CREASED mesh (some vertex has several normals: hard edges, split
normals) keeps those creases as seams and recomputes smooth normals between them; a SMOOTH one (one
normal per vertex) and one without normals get recomputed smooth normals.
"""
from __future__ import annotations

import numpy as np

from skinlod.io.model import SkinnedMesh

__all__ = ["FACETED_DEG", "CREASE_DEG", "NORMAL_STYLES", "face_normals", "corner_face_angles", "faceting",
           "normal_style"]

# A mesh whose corner normals lie this close (mean angle, degrees) to their own face's normal is flat
# shaded. RobotExpressive's parts: 0.0-0.3, its hands 2.4 (a few smoothed corners); smooth characters
# 11-27 (CesiumMan 11.2, MakeHuman 12.6, Male_Adult_08 23.3, male_base_mesh 27.1).
FACETED_DEG = 5.0
# Wedges of one vertex whose normals differ by more than this are a crease the input asks for (below
# it: exporter noise). The default crease angle of the seams of a creased mesh.
CREASE_DEG = 5.0
NORMAL_STYLES = ("none", "faceted", "creased", "smooth")


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(m, 3) unit normals of the faces (counter-clockwise winding); zero rows for degenerate faces."""
    tri = np.asarray(vertices, dtype=np.float64)[np.asarray(faces)]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(normal, axis=1, keepdims=True)
    return np.where(length > 0, normal / np.where(length > 0, length, 1.0), 0.0)


def corner_face_angles(vertices: np.ndarray, faces: np.ndarray, corner_normals: np.ndarray) -> np.ndarray:
    """(m, 3) angle in degrees between each corner normal ((m, 3, 3) or (3m, 3)) and its face's normal;
    NaN at degenerate faces and at corners without a finite normal."""
    faces = np.asarray(faces)
    unit_face = face_normals(vertices, faces)
    corner = np.asarray(corner_normals, dtype=np.float64).reshape(len(faces), 3, 3)
    length = np.linalg.norm(corner, axis=2, keepdims=True)
    corner = corner / np.where(length > 0, length, np.nan)
    cosine = np.clip(np.einsum("fkd,fd->fk", corner, unit_face), -1.0, 1.0)
    angle = np.degrees(np.arccos(cosine))
    angle[~np.any(unit_face != 0, axis=1)] = np.nan
    return angle


def faceting(vertices: np.ndarray, faces: np.ndarray, corner_normals: np.ndarray) -> float:
    """Mean of :func:`corner_face_angles` over the measurable corners (degrees; NaN if none): 0 for flat
    shading, tens of degrees for smooth shading."""
    angle = corner_face_angles(vertices, faces, corner_normals)
    return float(np.nanmean(angle)) if np.isfinite(angle).any() else float("nan")


def _creased(mesh: SkinnedMesh, unit: np.ndarray) -> bool:
    """Some vertex has wedges whose normals differ by more than CREASE_DEG."""
    order = np.argsort(mesh.wedge_vertex, kind="stable")
    vertex = mesh.wedge_vertex[order]
    first = np.r_[0, np.flatnonzero(np.diff(vertex)) + 1] if len(vertex) else np.zeros(0, dtype=np.int64)
    reference = unit[order][first][np.searchsorted(first, np.arange(len(vertex)), side="right") - 1]
    cosine = np.einsum("wd,wd->w", unit[order], reference)
    return bool(np.any(cosine < np.cos(np.radians(CREASE_DEG))))


def normal_style(mesh: SkinnedMesh) -> str:
    """One of :data:`NORMAL_STYLES` for the mesh's stored NORMAL (see the module docstring)."""
    normals = mesh.wedge_attributes.get("NORMAL")
    if normals is None or not np.isfinite(normals[mesh.face_wedges]).all():
        return "none"
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    unit = normals / np.where(length > 0, length, 1.0)
    # One normal per vertex is interpolated across its faces: smooth shading, however close to the
    # face normals it lies (a dense mesh's are: MakeHuman subdiv2 measures 2.9 degrees). Flat
    # shading needs every vertex split into its faces' normals.
    if not _creased(mesh, unit):
        return "smooth"
    return "faceted" if faceting(mesh.vertices, mesh.faces, normals[mesh.face_wedges]) <= FACETED_DEG else "creased"

"""``read_gltf``: a skinned glTF 2.0 file -> welded arrays, skeletons and animation clips."""
from __future__ import annotations

import re
from pathlib import Path
from typing import Iterable

import numpy as np

from skinlod.errors import InputError, ResourceLimitError
from skinlod.rows import first_use_numbering, row_groups

from ._container import GltfSource, check_no_compression, load_source
from .accessors import (BYTE, FLOAT, SHORT, UNSIGNED_BYTE, UNSIGNED_INT, UNSIGNED_SHORT, accessor_info, read_accessor,
                        read_float)
from .animation_reader import read_animation
from .conformance_data import affine_inverse_binds
from .model import Asset, Skeleton, SkinnedMesh

TRIANGLE_MODES = (4, 5, 6)       # TRIANGLES, TRIANGLE_STRIP, TRIANGLE_FAN
_SKIN_ATTRIBUTE = re.compile(r"^(JOINTS|WEIGHTS)_(\d+)$")
# A stored weight sum further than this from 1 counts as "renormalised" in the report (float32 sums of
# well-normalised data stay within ~1e-6; the Khronos validator's own tolerance is of that order).
WEIGHT_SUM_TOLERANCE = 1e-4
# Welded wedges whose normalised weights differ by more than this count as "differing skin".
WEIGHT_CONFLICT_TOLERANCE = 1e-6


def read_gltf(path: str | Path, *, rigid: bool = True, allowed_roots: Iterable[str | Path] = (),
              require_skin: bool = True) -> Asset:
    """Read a skinned ``.glb`` / ``.gltf`` file (never modified).

    External buffer and image URIs are read only inside the file's folder, or inside ``allowed_roots``
    (folders); absolute paths, ``..`` climbing out, links leading out, devices and ``/proc`` raise
    :class:`skinlod.errors.UnsafePathError` naming the URI (see :mod:`skinlod.io.resources`).

    Returns an :class:`Asset` with one :class:`SkinnedMesh` per glTF mesh instanced by a skinned node,
    the :class:`Skeleton` of every skin those use, and every animation clip. With ``rigid`` (default),
    ``asset.rigid_meshes`` also holds every triangle mesh instanced only by nodes without a skin (as
    one-bone records, ``skin_index=None``); a rigid mesh that cannot be read is left out with a note in
    ``asset.report`` (the writer then copies it unchanged). Raises :class:`skinlod.errors.InputError`
    naming the file / mesh / primitive / accessor on bad input. ``require_skin=False`` also accepts a
    file of rigid meshes only (a prop in an asset library): ``asset.meshes`` is then empty.
    """
    try:
        return _read(path, rigid, allowed_roots, require_skin)
    except InputError:
        raise
    except MemoryError:
        raise ResourceLimitError(f"{path}: not enough memory to read the file") from None
    except (TypeError, AttributeError, KeyError, IndexError, ValueError, OverflowError) as exc:
        # Backstop: a malformed file that got past the structural checks is still an input error.
        raise InputError(f"{path}: malformed glTF ({type(exc).__name__}: {exc})") from exc


def _read(path: str | Path, rigid: bool, allowed_roots: Iterable[str | Path], require_skin: bool = True) -> Asset:
    source = load_source(path, allowed_roots)
    check_no_compression(source)
    gltf = source.gltf
    file_name = source.path.name
    nodes = gltf.get("nodes", [])
    skins = gltf.get("skins", [])
    meshes = gltf.get("meshes", [])
    asset_report: list[str] = []

    # Which meshes are skinned, by which nodes and skin.
    users: dict[int, list[tuple[int, int]]] = {}
    for node_index, node in enumerate(nodes):
        if node.get("mesh") is None or node.get("skin") is None:
            continue
        mesh_index, skin_index = node["mesh"], node["skin"]
        if not isinstance(mesh_index, int) or not 0 <= mesh_index < len(meshes):
            raise InputError(f"{file_name}: node {node_index} refers to mesh {mesh_index!r}, "
                             f"but the file has {len(meshes)} meshes")
        if not isinstance(skin_index, int) or not 0 <= skin_index < len(skins):
            raise InputError(f"{file_name}: node {node_index} refers to skin {skin_index!r}, "
                             f"but the file has {len(skins)} skins")
        users.setdefault(mesh_index, []).append((node_index, skin_index))
    if not users and require_skin:
        raise InputError(f"{file_name}: no skinned mesh (no node has both a mesh and a skin); "
                         "skinlod simplifies skinned characters")

    skeletons: dict[int, Skeleton] = {}
    skinned: list[SkinnedMesh] = []
    for mesh_index in sorted(users):
        node_indices = [n for n, _ in users[mesh_index]]
        skin_index = users[mesh_index][0][1]
        other_skins = sorted({s for _, s in users[mesh_index]} - {skin_index})
        if skin_index not in skeletons:
            skeletons[skin_index] = _read_skeleton(source, skin_index)
        mesh = _read_mesh(source, mesh_index, node_indices, skeletons[skin_index])
        if mesh is None:
            asset_report.append(f"mesh {mesh_index} is skinned but has no triangle primitive; left unchanged")
            continue
        if other_skins:
            mesh.report.append(f"mesh is also instanced with skin(s) {other_skins}; posed with skin {skin_index}")
        skinned.append(mesh)
    if not skinned and users:
        raise InputError(f"{file_name}: no skinned triangle mesh (skinned meshes have only points/lines)")
    used_skins = {m.skin_index for m in skinned}
    skeletons = {k: v for k, v in skeletons.items() if k in used_skins}
    animations = [read_animation(source, i) for i in range(len(gltf.get("animations", [])))]
    rigid_meshes = _read_rigid_meshes(source, users, asset_report) if rigid or not users else []
    if not skinned and not rigid_meshes:
        raise InputError(f"{file_name}: no triangle mesh to simplify")
    return Asset(path=source.path, source=source, meshes=skinned, skeletons=skeletons,
                 animations=animations, report=asset_report, rigid_meshes=rigid_meshes)


def _read_rigid_meshes(source: GltfSource, skinned_users: dict, asset_report: list[str]) -> list[SkinnedMesh]:
    """Triangle meshes instanced only by nodes without a skin, as one-bone records (skin_index None)."""
    meshes = source.gltf.get("meshes", [])
    users: dict[int, list[int]] = {}
    for node_index, node in enumerate(source.gltf.get("nodes", [])):
        mesh_index = node.get("mesh")
        if node.get("skin") is None and isinstance(mesh_index, int) and 0 <= mesh_index < len(meshes):
            users.setdefault(mesh_index, []).append(node_index)
    out = []
    for mesh_index in sorted(users):
        if mesh_index in skinned_users:
            continue  # also instanced by a skinned node: simplified as a skinned mesh
        try:
            mesh = _read_mesh(source, mesh_index, users[mesh_index], None)
        except InputError as exc:
            asset_report.append(f"rigid mesh {mesh_index} left unchanged: {exc}")
            continue
        if mesh is not None:
            out.append(mesh)
    return out


# ---------------------------------------------------------------------------------------------- skins

def _read_skeleton(source: GltfSource, skin_index: int) -> Skeleton:
    skin = source.gltf["skins"][skin_index]
    nodes = source.gltf.get("nodes", [])
    where = f"{source.path.name}: skin {skin_index}"
    joints = skin.get("joints") or []
    if not joints:
        raise InputError(f"{where} has no joints")
    bad = [j for j in joints if not isinstance(j, int) or not 0 <= j < len(nodes)]
    if bad:
        raise InputError(f"{where} lists joint {bad[0]!r}, which is not a node index")
    bone_count = len(joints)
    if skin.get("inverseBindMatrices") is None:
        inverse_bind = np.tile(np.eye(4), (bone_count, 1, 1))
    else:
        what = f"skin {skin_index} inverseBindMatrices"
        info = accessor_info(source, skin["inverseBindMatrices"], what)
        if info.get("type") != "MAT4" or info.get("componentType") != FLOAT:
            raise InputError(f"{source.path.name}: {what} must be float MAT4")
        raw = read_float(source, skin["inverseBindMatrices"], what)
        if len(raw) < bone_count:
            raise InputError(f"{source.path.name}: {what} has {len(raw)} matrices for {bone_count} joints")
        if not np.all(np.isfinite(raw)):
            raise InputError(f"{source.path.name}: {what} contains NaN or infinite values")
        # A non-affine matrix (last row not 0,0,0,1) is recomputed from the joint's rest transform, as the
        # writer repairs it (skinlod.io.conformance_data): the levels are fitted to what is written.
        raw, _ = affine_inverse_binds(source, skin_index, raw[:bone_count])
        inverse_bind = raw.reshape(bone_count, 4, 4).transpose(0, 2, 1).copy()
    names = [nodes[j].get("name") or f"node{j}" for j in joints]
    return Skeleton(skin_index=skin_index, joint_nodes=np.asarray(joints, dtype=np.int64), joint_names=names,
                    inverse_bind=inverse_bind, name=skin.get("name") or f"skin{skin_index}")


# ---------------------------------------------------------------------------------------------- meshes

def triangles_from_mode(mode: int, indices: np.ndarray) -> np.ndarray:
    """(t,3) int64 triangles of a TRIANGLES / TRIANGLE_STRIP / TRIANGLE_FAN index list (n,)."""
    n = len(indices)
    if mode == 4:
        return indices[: n - n % 3].reshape(-1, 3)
    if n < 3:
        return np.zeros((0, 3), dtype=np.int64)
    i = np.arange(n - 2)
    if mode == 5:  # strip: every other triangle flips its order to keep the winding (spec 3.7.2.1)
        odd = i % 2
        return np.stack([indices[i], indices[i + 1 + odd], indices[i + 2 - odd]], axis=1)
    return np.stack([indices[i + 1], indices[i + 2], np.full(n - 2, indices[0])], axis=1)


def compact_influences(joints: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Merge per-vertex influence slots: non-zero weights first, by decreasing weight; duplicates summed.

    joints (w,s) int, weights (w,s) float >= 0 -> (joints (w,k) int32, weights (w,k) float64 unnormalised,
    counts (w,) int64, number of duplicated joint entries merged); k = max non-zero count (at least 1).
    """
    # Row-wise sorts of the (w, s) slot arrays (s is small) instead of one global sort of every
    # (row, joint) key: 5x faster on 200k vertices x 12 slots, same result.
    rows_count, slots = joints.shape if joints.ndim == 2 else (len(joints), 0)
    if rows_count == 0 or slots == 0:
        return (np.zeros((rows_count, 1), dtype=np.int32), np.zeros((rows_count, 1)),
                np.zeros(rows_count, dtype=np.int64), 0)
    present = weights > 0
    absent_joint = np.iinfo(np.int64).max
    joint = np.where(present, joints.astype(np.int64), absent_joint)
    weight = np.where(present, weights, 0.0).astype(np.float64)
    by_joint = np.argsort(joint, axis=1, kind="stable")
    joint = np.take_along_axis(joint, by_joint, axis=1)
    weight = np.take_along_axis(weight, by_joint, axis=1)
    repeat = np.zeros(joint.shape, dtype=bool)
    repeat[:, 1:] = (joint[:, 1:] == joint[:, :-1]) & (joint[:, 1:] != absent_joint)
    duplicates = int(repeat.sum())
    if duplicates:
        # Sum each run of equal joints into its first slot, slot by slot (the summation order of
        # the slots as stored).
        run_start = np.maximum.accumulate(np.where(repeat, 0, np.arange(slots)), axis=1)
        for col in range(1, slots):
            rows = np.flatnonzero(repeat[:, col])
            weight[rows, run_start[rows, col]] += weight[rows, col]
        weight[repeat] = 0.0
        joint = np.where(repeat, absent_joint, joint)
    # Per row: decreasing weight, ties by joint; absent slots (weight 0) last.
    order = np.lexsort((joint, -weight), axis=-1)
    joint = np.take_along_axis(joint, order, axis=1)
    weight = np.take_along_axis(weight, order, axis=1)
    counts = np.count_nonzero(weight > 0, axis=1).astype(np.int64)
    k = max(int(counts.max(initial=0)), 1)
    out_weights = np.ascontiguousarray(weight[:, :k])
    out_joints = np.where(out_weights > 0, joint[:, :k], 0).astype(np.int32)
    return out_joints, out_weights, counts, duplicates


def weld_positions(positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merge exactly equal positions. (w,3) float64 -> (first wedge of each vertex (n,), wedge_vertex (w,)).

    Vertices are numbered in order of first appearance, so an unwelded mesh keeps its numbering.
    """
    # Groups of equal rows (-0.0 welds with 0.0), numbered by first appearance: hashed, no sort of
    # the rows themselves.
    return first_use_numbering(row_groups(positions))


def _skin_sets(attributes: dict, where: str) -> list[tuple[int, int]]:
    sets: dict[int, dict[str, int]] = {}
    for name, accessor in attributes.items():
        match = _SKIN_ATTRIBUTE.match(name)
        if match:
            sets.setdefault(int(match.group(2)), {})[match.group(1)] = accessor
    if 0 not in sets:
        raise InputError(f"{where} has no JOINTS_0 / WEIGHTS_0, but its mesh is used by a skinned node")
    out = []
    for number in sorted(sets):
        pair = sets[number]
        if "JOINTS" not in pair or "WEIGHTS" not in pair:
            raise InputError(f"{where} has JOINTS_{number} without WEIGHTS_{number} or the reverse")
        out.append((pair["JOINTS"], pair["WEIGHTS"]))
    return out


def _read_mesh(source: GltfSource, mesh_index: int, node_indices: list[int],
               skeleton: Skeleton | None) -> SkinnedMesh | None:
    """One mesh's triangle primitives, welded. ``skeleton`` None reads a rigid mesh: one bone, weight 1
    (JOINTS_n / WEIGHTS_n, if present, are ignored: a node without a skin does not use them)."""
    gltf_mesh = source.gltf["meshes"][mesh_index]
    name = gltf_mesh.get("name") or f"mesh{mesh_index}"
    file_name = source.path.name
    report: list[str] = []
    positions, joints_parts, weights_parts, prim_of_wedge, face_parts, face_prim_parts = [], [], [], [], [], []
    attribute_parts: list[dict[str, np.ndarray]] = []
    target_parts: list[list[dict[str, np.ndarray]]] = []
    primitive_attributes: dict[int, dict[str, int]] = {}
    primitive_targets: dict[int, list[list[str]]] = {}
    primitive_formats: dict[int, dict[str, tuple[int, bool]]] = {}
    other_primitives: list[int] = []
    wedge_offset = 0
    for prim_index, prim in enumerate(gltf_mesh.get("primitives", [])):
        where = f"{file_name}: mesh {mesh_index} ({name!r}) primitive {prim_index}"
        mode = prim.get("mode", 4)
        if mode not in TRIANGLE_MODES:
            other_primitives.append(prim_index)
            continue
        attributes = prim.get("attributes") or {}
        if "POSITION" not in attributes:
            raise InputError(f"{where} has no POSITION attribute")
        what = f"mesh {mesh_index} ({name!r}) primitive {prim_index}"
        pos_info = accessor_info(source, attributes["POSITION"], f"{what} POSITION")
        if pos_info.get("type") != "VEC3":
            raise InputError(f"{where}: POSITION accessor must be VEC3, not {pos_info.get('type')}")
        pos = read_float(source, attributes["POSITION"], f"{what} POSITION")
        bad = ~np.isfinite(pos).all(axis=1)
        if bad.any():
            raise InputError(f"{where}: POSITION has {int(bad.sum())} vertices with NaN or infinite "
                             f"coordinates (first: stored vertex {int(np.argmax(bad))})")
        count = len(pos)

        if prim.get("indices") is not None:
            idx_info = accessor_info(source, prim["indices"], f"{what} indices")
            if idx_info.get("type") != "SCALAR" or idx_info.get("componentType") not in (
                    UNSIGNED_BYTE, UNSIGNED_SHORT, UNSIGNED_INT):
                raise InputError(f"{where}: indices accessor must be SCALAR unsigned integers")
            indices = read_accessor(source, prim["indices"], f"{what} indices")[:, 0].astype(np.int64)
            if indices.size and int(indices.max()) >= count:
                raise InputError(f"{where}: index {int(indices.max())} is out of range "
                                 f"(the primitive has {count} vertices)")
        else:
            indices = np.arange(count, dtype=np.int64)
        if mode == 4 and len(indices) % 3:
            report.append(f"primitive {prim_index}: ignored {len(indices) % 3} trailing indices "
                          "(TRIANGLES index count not a multiple of 3)")
        triangles = triangles_from_mode(mode, indices)

        joint_cols, weight_cols = [], []
        if skeleton is None:
            joint_cols.append(np.zeros((count, 1), dtype=np.int64))
            weight_cols.append(np.ones((count, 1)))
            if any(_SKIN_ATTRIBUTE.match(a) for a in attributes):
                report.append(f"primitive {prim_index}: ignored JOINTS_n/WEIGHTS_n (no node instancing the mesh "
                              "has a skin); written without them")
        for set_number, (j_acc, w_acc) in enumerate(_skin_sets(attributes, where) if skeleton is not None else []):
            j_info = accessor_info(source, j_acc, f"{what} JOINTS_{set_number}")
            if j_info.get("componentType") == FLOAT or j_info.get("normalized"):
                raise InputError(f"{where}: JOINTS_{set_number} must be unsigned integers (not float/normalized)")
            j = read_accessor(source, j_acc, f"{what} JOINTS_{set_number}")
            w = read_float(source, w_acc, f"{what} WEIGHTS_{set_number}")
            if len(j) != count or len(w) != count or j.shape[1] != 4 or w.shape[1] != 4:
                raise InputError(f"{where}: JOINTS_{set_number}/WEIGHTS_{set_number} must be VEC4 with one "
                                 f"element per vertex ({count})")
            joint_cols.append(j.astype(np.int64))
            weight_cols.append(w)

        attrs: dict[str, np.ndarray] = {}
        sizes: dict[str, int] = {}
        formats: dict[str, tuple[int, bool]] = {}
        for attr_name, accessor in attributes.items():
            if attr_name == "POSITION" or _SKIN_ATTRIBUTE.match(attr_name):
                continue
            values = read_float(source, accessor, f"{what} {attr_name}")
            if len(values) != count:
                raise InputError(f"{where}: attribute {attr_name} has {len(values)} elements, POSITION {count}")
            attrs[attr_name] = values
            sizes[attr_name] = values.shape[1]
            info = accessor_info(source, accessor, f"{what} {attr_name}")
            # normalized means something for 8- and 16-bit integers only (a float marked so reads the same)
            formats[attr_name] = (info.get("componentType"), bool(info.get("normalized"))
                                  and info.get("componentType") in (BYTE, UNSIGNED_BYTE, SHORT, UNSIGNED_SHORT))
        targets: list[dict[str, np.ndarray]] = []
        target_names: list[list[str]] = []
        for target_index, target in enumerate(prim.get("targets") or []):
            deltas = {}
            for attr_name, accessor in target.items():
                values = read_float(source, accessor, f"{what} morph target {target_index} {attr_name}")
                if len(values) != count:
                    raise InputError(f"{where}: morph target {target_index} {attr_name} has {len(values)} "
                                     f"elements, POSITION {count}")
                deltas[attr_name] = values
            targets.append(deltas)
            target_names.append(sorted(deltas))

        positions.append(pos)
        joints_parts.append(np.concatenate(joint_cols, axis=1))
        weights_parts.append(np.concatenate(weight_cols, axis=1))
        prim_of_wedge.append(np.full(count, prim_index, dtype=np.int32))
        face_parts.append(triangles + wedge_offset)
        face_prim_parts.append(np.full(len(triangles), prim_index, dtype=np.int32))
        attribute_parts.append(attrs)
        target_parts.append(targets)
        primitive_attributes[prim_index] = sizes
        primitive_targets[prim_index] = target_names
        primitive_formats[prim_index] = formats
        wedge_offset += count
    if not positions:
        return None

    wedge_count = wedge_offset
    wedge_primitive = np.concatenate(prim_of_wedge)
    face_wedges = np.concatenate(face_parts).astype(np.int64)
    face_primitive = np.concatenate(face_prim_parts)
    position = np.concatenate(positions)

    # Influences: pad the per-primitive slot counts to a common width, then compact.
    slots = max(p.shape[1] for p in joints_parts)
    raw_joints = np.concatenate([np.pad(p, ((0, 0), (0, slots - p.shape[1]))) for p in joints_parts])
    raw_weights = np.concatenate([np.pad(p, ((0, 0), (0, slots - p.shape[1]))) for p in weights_parts])
    where = f"{file_name}: mesh {mesh_index} ({name!r})"
    if not np.all(np.isfinite(raw_weights)):
        raise InputError(f"{where}: WEIGHTS contain NaN or infinite values")
    negative = raw_weights < 0
    if negative.any():
        report.append(f"clamped {int(negative.any(axis=1).sum())} vertices' negative weights to 0")
        raw_weights = np.where(negative, 0.0, raw_weights)
    stored_sums = raw_weights.sum(axis=1)
    used = raw_weights > 0
    bone_count = skeleton.bone_count if skeleton is not None else 1
    out_of_range = used & (raw_joints >= bone_count)
    if out_of_range.any():
        first = int(np.argmax(out_of_range.any(axis=1)))
        prim = int(wedge_primitive[first])
        raise InputError(f"{where} primitive {prim}: joint index {int(raw_joints[out_of_range].max())} is out of "
                         f"range: skin {skeleton.skin_index} has {bone_count} joints "
                         f"({int(out_of_range.any(axis=1).sum())} vertices affected)")
    ignored = ~used & (raw_joints >= bone_count)
    if ignored.any():
        report.append(f"ignored out-of-range joint indices with zero weight on {int(ignored.any(axis=1).sum())} "
                      "vertices")
    wedge_joints, wedge_weights, influences, duplicates = compact_influences(raw_joints, raw_weights)
    if duplicates:
        report.append(f"merged {duplicates} repeated joint entries (same joint listed twice on a vertex)")
    unweighted = influences == 0
    if unweighted.any():
        # No weight at all: bind to the first listed joint so the vertex follows the skeleton.
        wedge_joints[unweighted, 0] = raw_joints[unweighted, 0].clip(0, bone_count - 1)
        wedge_weights[unweighted, 0] = 1.0
        report.append(f"{int(unweighted.sum())} vertices had all-zero weights; bound them to their first "
                      "listed joint")
    wedge_weights /= wedge_weights.sum(axis=1, keepdims=True)
    off = np.abs(stored_sums - 1.0) > WEIGHT_SUM_TOLERANCE
    if off.any():
        report.append(f"renormalised weights on {int(off.sum())} of {wedge_count} vertices "
                      f"(sums {stored_sums.min():.3f}-{stored_sums.max():.3f})")

    first_wedge, wedge_vertex = weld_positions(position)
    vertex_count = len(first_wedge)
    if vertex_count < wedge_count:
        report.append(f"welded {wedge_count} stored vertices into {vertex_count}")
    representative = first_wedge[wedge_vertex]
    differs = (np.any(wedge_joints != wedge_joints[representative], axis=1)
               | (np.abs(wedge_weights - wedge_weights[representative]).max(axis=1) > WEIGHT_CONFLICT_TOLERANCE))
    if differs.any():
        conflicted = len(np.unique(wedge_vertex[differs]))
        report.append(f"{conflicted} welded vertices had differing weights; kept the first")
    vertex_weights = wedge_weights[first_wedge]
    k = max(int((vertex_weights > 0).sum(axis=1).max(initial=1)), 1)
    vertex_joints = wedge_joints[first_wedge, :k].copy()
    vertex_weights = vertex_weights[:, :k].copy()

    # Attributes and morph targets, per wedge across all primitives.
    wedge_attributes: dict[str, np.ndarray] = {}
    names = sorted({n for part in attribute_parts for n in part})
    for attr_name in names:
        width = max(part[attr_name].shape[1] for part in attribute_parts if attr_name in part)
        table = np.full((wedge_count, width), np.nan)
        start = 0
        for part, pos in zip(attribute_parts, positions):
            if attr_name in part:
                values = part[attr_name]
                table[start:start + len(pos), :values.shape[1]] = values
            start += len(pos)
        wedge_attributes[attr_name] = table
    target_count = max(len(t) for t in target_parts)
    if any(len(t) != target_count for t in target_parts):
        report.append("primitives have different numbers of morph targets; missing ones read as zero deltas")
    morph_targets: list[dict[str, np.ndarray]] = []
    for target_index in range(target_count):
        target_attrs = sorted({n for t in target_parts if len(t) > target_index for n in t[target_index]})
        deltas = {}
        for attr_name in target_attrs:
            table = np.zeros((wedge_count, 3))
            start = 0
            for targets, pos in zip(target_parts, positions):
                if len(targets) > target_index and attr_name in targets[target_index]:
                    values = targets[target_index][attr_name]
                    table[start:start + len(pos), :values.shape[1]] = values[:, :3]
                start += len(pos)
            deltas[attr_name] = table
        morph_targets.append(deltas)

    return SkinnedMesh(
        mesh_index=mesh_index, node_indices=node_indices, name=name,
        skin_index=skeleton.skin_index if skeleton is not None else None,
        vertices=position[first_wedge], faces=wedge_vertex[face_wedges], joints=vertex_joints,
        weights=vertex_weights, face_primitive=face_primitive, face_wedges=face_wedges,
        wedge_vertex=wedge_vertex, wedge_primitive=wedge_primitive, wedge_attributes=wedge_attributes,
        morph_targets=morph_targets, report=report, primitive_attributes=primitive_attributes,
        primitive_target_attributes=primitive_targets, primitive_attribute_formats=primitive_formats,
        other_primitives=other_primitives,
        wedge_joints=wedge_joints, wedge_weights=wedge_weights, stored_weight_sums=stored_sums,
        wedge_influences=influences)

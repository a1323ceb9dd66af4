"""``write_gltf``: a read Asset plus simplified geometry -> a new ``.glb`` / ``.gltf`` file.

The output is the input's JSON with the replaced meshes' triangle primitives rebuilt; everything else
(scene graph, skins, animations, materials, textures, cameras, extras, extensions) is carried over.
The binary buffer is rebuilt: data only the replaced geometry used is dropped, indices are remapped.
"""
from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from skinlod.errors import InputError
from skinlod.files import FileGuard
from skinlod.rows import first_use_numbering, row_groups

from ._container import COMPRESSION_EXTENSIONS
from .accessors import FLOAT, UNSIGNED_INT, UNSIGNED_SHORT
from .buffers import (ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER, BufferBuilder, compact, embed_images, glb_bytes, rebuild_buffer,
                      target_accessors)
from .conformance import REPAIRED, refusals, repair_bounds, repair_document
from .encoding import (attribute_repair_lines, conformed_attribute, encode_components, encode_skin_sets,
                       quantize_weights)  # noqa: F401 (quantize_weights: API)
from .level_skins import reduced_skin
from .model import Asset, MeshGeometry, SkinnedMesh
from .lod_scene import bind_rigid_levels, move_lods_to_their_scene
from .naming import IN_SCENE, NAMINGS, arrange_single, rename_level
from .reader import compact_influences
from .resources import encode_uri
from .shading import face_corner_normals, rebuilt_tangents, recomputed_normals  # noqa: F401 (recomputed_normals: part of the writer's API)
LAYOUTS = ("replace", "lod_siblings")
WEIGHT_TYPES = ("float", "u8", "u16")
NORMAL_MODES = ("recompute", "faceted", "copy")
NORMAL_WEIGHTINGS = ("area", "angle")
_TYPE_OF_WIDTH = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4"}


def write_gltf(asset: Asset, out_path: str | Path,
               replacements: Mapping[int, MeshGeometry | Sequence[MeshGeometry]], *,
               layout: str = "replace", weights_type: str = "float",
               normals: str | Mapping[int, str] = "recompute",
               normal_weighting: str = "area", animations: bool = True,
               guard: FileGuard | None = None, naming: str = "plain", level: int = 0,
               screen_coverage: Sequence[float] | None = None,
               level_joints: Mapping[int, Sequence] | None = None) -> list[str]:
    """Write ``asset`` to ``out_path`` (``.glb`` embeds everything; ``.gltf`` writes a sibling ``.bin``).

    ``replacements`` maps a skinned or rigid mesh's ``mesh_index`` (see :attr:`Asset.rigid_meshes`) to one
    level or a list of levels of geometry; rigid meshes are written without JOINTS_n / WEIGHTS_n.
    ``layout="replace"`` writes level 0 in place of the mesh's triangle primitives; ``"lod_siblings"``
    writes level 0 there too (names unchanged) and adds, for each level i >= 1, a mesh ``<name>_LOD<i>``
    instanced by a node ``<node>_LOD<i>`` (same skin and transform) that the original node lists in its
    ``MSFT_lod`` extension (finest first): viewers without the extension draw level 0 only, and an
    engine's importer finds the levels there, with MSFT_screencoverage (``screen_coverage`` or the default
    rule) in the node's extras. ``naming``, ``level`` (of a ``"replace"`` file): see :mod:`skinlod.io.naming`.
    ``weights_type``: float32, or normalized u8/u16 whose rows sum exactly to 255/65535.
    ``normals``: "recompute" (area-weighted over the new geometry, hard edges kept; TANGENT, where a
    primitive had it, rebuilt from the new normals and the normal texture's UVs in the MikkTSpace
    convention, see :func:`rebuilt_tangents`, or dropped when the primitive has no such UVs) or
    "faceted" (every corner takes its own face's normal: flat shading stays flat; tangents as with
    "recompute") or "copy" (from the source wedges), or a dict mesh index -> one of those (meshes not
    in it: "recompute"); "recompute" copies them on a level that is the mesh itself (its vertices,
    faces and wedges, nothing overridden: a chain's LOD0), where the authored normals are exact;
    ``normal_weighting`` "area" or "angle" for recomputed normals (angle
    reproduces COLLADA2GLTF / Blender normals, see :func:`recomputed_normals`). ``animations=False``
    leaves the clips out (and the data only they used): for the coarser levels of an engine that drives
    every LOD with one skeleton's clips. Returns the report lines (repairs of the input start with
    ``REPAIRED``, :mod:`skinlod.io.conformance`). The files (:func:`skinlod.io.buffers.written_files`) go
    through ``guard`` (:class:`skinlod.files.FileGuard`, new if None): never the input.
    ``level_joints`` (bone LOD) maps a skinned mesh's ``mesh_index`` to, per level, None (the mesh's own
    skin) or the bone indices the level keeps: that level is then bound to a new skin listing only those
    joints (same nodes and inverse bind matrices; :mod:`skinlod.io.level_skins`).
    """
    if layout not in LAYOUTS:
        raise InputError(f"layout must be one of {LAYOUTS}, not {layout!r}")
    if naming not in NAMINGS:
        raise InputError(f"naming must be one of {NAMINGS}, not {naming!r}")
    if weights_type not in WEIGHT_TYPES:
        raise InputError(f"weights_type must be one of {WEIGHT_TYPES}, not {weights_type!r}")
    for mode in (normals.values() if isinstance(normals, Mapping) else [normals]):
        if mode not in NORMAL_MODES:
            raise InputError(f"normals must be one of {NORMAL_MODES}, not {mode!r}")
    if normal_weighting not in NORMAL_WEIGHTINGS:
        raise InputError(f"normal_weighting must be one of {NORMAL_WEIGHTINGS}, not {normal_weighting!r}")
    out_path = Path(out_path)
    suffix = out_path.suffix.lower()
    if suffix not in (".glb", ".gltf"):
        raise InputError(f"{out_path}: output must end in .glb or .gltf")
    bin_path = out_path.with_suffix(".bin") if suffix == ".gltf" else None
    guard = guard if guard is not None else FileGuard()
    guard.add_reads([asset.path, *asset.source.resources])
    for target in (out_path, bin_path):
        if target is not None:
            guard.check(target)

    levels_by_mesh = _normalise_replacements(asset, replacements)
    source = asset.source
    refused = refusals(source)  # spec errors not repaired: no file that would not validate
    if refused:
        raise InputError(f"{source.path.name}: {refused[0]}; refused (the output would not be valid glTF)")
    doc = copy.deepcopy(source.gltf)
    builder = BufferBuilder(doc, buffer_index=len(source.buffers))
    report: list[str] = repair_document(doc, source, builder.add)
    chains: dict[int, list[int]] = {}  # level-0 node -> its LOD nodes (lod_siblings)
    face_counts: dict[int, list[int]] = {}
    bindings: dict[int, tuple] = {}  # level-0 node of a rigid part on a joint -> (skin, joint slot)

    for mesh_index, levels in levels_by_mesh.items():
        mesh = asset.mesh(mesh_index)
        subsets = list((level_joints or {}).get(mesh_index) or [])
        skins = [mesh.skin_index] * len(levels)
        for k, kept in enumerate(subsets[:len(levels)]):
            if kept is not None and mesh.is_skinned:
                levels[k], skins[k] = reduced_skin(doc, builder.add, asset, mesh, levels[k], kept, k)
        if layout == "replace" and len(levels) > 1:
            report.append(f"mesh {mesh.name!r}: layout 'replace' writes level 0 only; {len(levels) - 1} "
                          "other level(s) ignored")
        mode = normals.get(mesh_index, "recompute") if isinstance(normals, Mapping) else normals
        if layout == "lod_siblings" and naming not in IN_SCENE:  # a part on a joint: levels skinned to it
            levels = bind_rigid_levels(asset, doc, mesh, levels, bindings)
        built = [_build_primitives(asset, mesh, geometry, level, builder, weights_type, mode, normal_weighting,
                                   report)
                 for level, geometry in enumerate(levels[:1] if layout == "replace" else levels)]
        original_primitives = doc["meshes"][mesh_index]["primitives"]
        for i, primitives in enumerate(built):
            merged = _merge_primitives(original_primitives, primitives, mesh)
            if i == 0:
                doc["meshes"][mesh_index]["primitives"] = merged
                for node_index in mesh.node_indices if skins[0] != mesh.skin_index else []:
                    doc["nodes"][node_index]["skin"] = skins[0]
            else:
                for node_index, lod_index in _add_lod_sibling(doc, mesh, i, merged, skins[i]):
                    chains.setdefault(node_index, []).append(lod_index)
                    face_counts[node_index] = [len(g.faces) for g in levels]
        if layout == "replace" and naming != "plain":
            rename_level(doc, mesh_index, mesh.node_indices, level, naming)
        report.append(f"mesh {mesh.name!r}: wrote " + ", ".join(
            f"level {i} {len(g.faces)} triangles" for i, g in enumerate(levels[:len(built)])))

    if not animations and doc.pop("animations", None):
        report.append("animations left out")
    if chains:
        arrange_single(doc, chains, face_counts, naming, screen_coverage, list(levels_by_mesh))
        if naming not in IN_SCENE:
            move_lods_to_their_scene(doc, builder, chains, bindings)
    report.extend(repair_bounds(doc, source))
    report.extend(embed_images(doc, source, builder, embed_data_uris=suffix == ".glb"))
    compact(doc, source.gltf)
    blob = rebuild_buffer(doc, [*source.buffers, bytes(builder.blob)])
    buffer: dict = {"byteLength": len(blob)}
    if bin_path is not None:
        buffer["uri"] = encode_uri(bin_path.name)
    doc["buffers"] = [buffer] if blob else []
    if not blob:
        doc.pop("buffers")
    text = json.dumps(doc, separators=(",", ":"), allow_nan=False, ensure_ascii=False).encode("utf-8")
    if suffix == ".glb":
        guard.write_bytes(out_path, glb_bytes(text, blob))
    else:
        guard.write_bytes(bin_path, blob)
        guard.write_bytes(out_path, text)
    return report


# ---------------------------------------------------------------------------------------------- input checks

def _normalise_replacements(asset: Asset, replacements) -> dict[int, list[MeshGeometry]]:
    if not isinstance(replacements, Mapping):
        raise InputError("replacements must map mesh_index -> MeshGeometry or a list of them")
    out = {}
    for mesh_index, value in replacements.items():
        asset.mesh(mesh_index)  # raises when neither a skinned nor a rigid mesh that was read
        levels = [value] if isinstance(value, MeshGeometry) else list(value)
        if not levels or not all(isinstance(g, MeshGeometry) for g in levels):
            raise InputError(f"replacement for mesh {mesh_index} must be a MeshGeometry or a non-empty list of them")
        out[int(mesh_index)] = levels
    return out


def _checked_geometry(asset: Asset, mesh: SkinnedMesh, geometry: MeshGeometry, level: int) -> tuple:
    """Validated float64/int64 copies of a level's arrays (weights renormalised, influences compacted)."""
    where = f"replacement for mesh {mesh.mesh_index} ({mesh.name!r}) level {level}"
    try:
        vertices = np.asarray(geometry.vertices, dtype=np.float64)
        faces = np.asarray(geometry.faces)
        joints = np.asarray(geometry.joints if mesh.is_skinned else np.zeros((0, 1), dtype=np.int64))
        weights = np.asarray(geometry.weights if mesh.is_skinned else np.zeros((0, 1)), dtype=np.float64)
        face_primitive = np.asarray(geometry.face_primitive)
        face_wedges = np.asarray(geometry.face_wedges)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{where}: arrays cannot be converted ({exc})") from None
    n = len(vertices)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or not np.all(np.isfinite(vertices)):
        raise InputError(f"{where}: vertices must be a finite (n,3) array, got shape {vertices.shape}")
    m = len(faces)
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.dtype.kind not in "iu":
        raise InputError(f"{where}: faces must be an (m,3) integer array, got {faces.shape} {faces.dtype}")
    if m == 0:
        raise InputError(f"{where}: no faces")
    if faces.min() < 0 or faces.max() >= n:
        raise InputError(f"{where}: face index out of range [0, {n})")
    if not mesh.is_skinned:  # rigid: written without JOINTS/WEIGHTS, whatever the geometry holds
        joints, weights = np.zeros((n, 1), dtype=np.int64), np.ones((n, 1))
    if joints.shape != weights.shape or joints.ndim != 2 or len(joints) != n or joints.dtype.kind not in "iu":
        raise InputError(f"{where}: joints (int) and weights must both be (n={n}, q) arrays, "
                         f"got {joints.shape} and {weights.shape}")
    bone_count = asset.skeletons[mesh.skin_index].bone_count if mesh.is_skinned else 1
    if joints.size and (joints.min() < 0 or joints.max() >= bone_count):
        raise InputError(f"{where}: joint index out of range [0, {bone_count})")
    if not np.all(np.isfinite(weights)) or weights.min(initial=0) < -1e-9:
        raise InputError(f"{where}: weights must be finite and non-negative")
    if face_primitive.shape != (m,) or face_primitive.dtype.kind not in "iu":
        raise InputError(f"{where}: face_primitive must be an (m,) integer array")
    bad_prims = np.setdiff1d(np.unique(face_primitive), list(mesh.primitive_attributes))
    if bad_prims.size:
        raise InputError(f"{where}: face_primitive {int(bad_prims[0])} is not a triangle primitive of the mesh")
    wedge_count = len(mesh.wedge_vertex)
    if face_wedges.shape != (m, 3) or face_wedges.dtype.kind not in "iu" or face_wedges.min() < 0 \
            or face_wedges.max() >= wedge_count:
        raise InputError(f"{where}: face_wedges must be (m,3) indices into the {wedge_count} source wedges")
    joints, weights, counts, _ = compact_influences(joints.astype(np.int64), np.clip(weights, 0, None))
    if np.any(counts == 0):
        raise InputError(f"{where}: {int((counts == 0).sum())} vertices have all-zero weights")
    weights /= weights.sum(axis=1, keepdims=True)
    overrides, morph_overrides = _checked_corner_values(mesh, geometry, m, where)
    return vertices, faces.astype(np.int64), joints, weights, face_primitive.astype(np.int64), \
        face_wedges.astype(np.int64), overrides, morph_overrides


def _is_source_surface(mesh: SkinnedMesh, vertices: np.ndarray, faces: np.ndarray, face_wedges: np.ndarray,
                       overrides: dict, morph_overrides: list | None) -> bool:
    """Whether a level is the mesh itself: the same vertices, faces and corner wedges, nothing overridden."""
    return not overrides and morph_overrides is None and faces.shape == mesh.faces.shape \
        and vertices.shape == mesh.vertices.shape and np.array_equal(faces, mesh.faces) \
        and np.array_equal(face_wedges, mesh.face_wedges) and np.array_equal(vertices, mesh.vertices)


def _checked_corner_values(mesh: SkinnedMesh, geometry: MeshGeometry, m: int, where: str
                           ) -> tuple[dict[str, np.ndarray], list[dict[str, np.ndarray]] | None]:
    """The geometry's per-corner attribute overrides as float64 (m,3,c) arrays, checked against the mesh."""
    overrides: dict[str, np.ndarray] = {}
    for name, value in (geometry.corner_attributes or {}).items():
        if name not in mesh.wedge_attributes:
            raise InputError(f"{where}: corner_attributes has {name!r}, which the mesh does not have "
                             f"(it has {', '.join(sorted(mesh.wedge_attributes)) or 'none'})")
        width = mesh.wedge_attributes[name].shape[1]
        try:
            array = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InputError(f"{where}: corner_attributes[{name!r}] cannot be converted ({exc})") from None
        if array.shape != (m, 3, width):
            raise InputError(f"{where}: corner_attributes[{name!r}] must be (m={m}, 3, {width}), got {array.shape}")
        overrides[name] = array
    morph_overrides = None
    if geometry.corner_morph_deltas is not None:
        given = list(geometry.corner_morph_deltas)
        if len(given) != len(mesh.morph_targets):
            raise InputError(f"{where}: corner_morph_deltas has {len(given)} targets, the mesh "
                             f"{len(mesh.morph_targets)}")
        morph_overrides = []
        for index, (target, deltas) in enumerate(zip(mesh.morph_targets, given)):
            checked = {}
            for name, value in (deltas or {}).items():
                if name not in target:
                    raise InputError(f"{where}: corner_morph_deltas[{index}] has {name!r}, which morph target "
                                     f"{index} does not move")
                array = np.asarray(value, dtype=np.float64)
                if array.shape != (m, 3, 3):
                    raise InputError(f"{where}: corner_morph_deltas[{index}][{name!r}] must be (m={m}, 3, 3), "
                                     f"got {array.shape}")
                checked[name] = array
            morph_overrides.append(checked)
    return overrides, morph_overrides


# ---------------------------------------------------------------------------------------------- geometry

def _normal_texcoord(doc: dict, primitive: dict) -> str:
    """The TEXCOORD_n set the primitive's normal texture reads (``normalTexture.texCoord``, default 0)."""
    material = primitive.get("material")
    materials = doc.get("materials") or []
    texture = (materials[material].get("normalTexture") or {}) if isinstance(material, int) \
        and 0 <= material < len(materials) else {}
    return f"TEXCOORD_{int(texture.get('texCoord', 0))}"


def _build_primitives(asset: Asset, mesh: SkinnedMesh, geometry: MeshGeometry, level: int,
                      builder: BufferBuilder, weights_type: str, normals: str, normal_weighting: str,
                      report: list[str]) -> dict[int, dict]:
    """glTF primitive dicts (by original primitive index) for one level.

    Each corner's attribute values are the geometry's ``corner_attributes`` / ``corner_morph_deltas``
    where given, else its wedge's; NORMAL is recomputed (``normals="recompute"``) and TANGENT rebuilt
    from it (:func:`rebuilt_tangents`) where the primitive had one and has the normal texture's UVs,
    else dropped. glTF vertices: one per (vertex, wedge) when nothing is overridden (the input's
    vertex sharing), else one per distinct (vertex, written values).
    """
    vertices, faces, joints, weights, face_primitive, face_wedges, overrides, morph_overrides = \
        _checked_geometry(asset, mesh, geometry, level)
    source_prims = builder.doc["meshes"][mesh.mesh_index]["primitives"]
    wedge_count = len(mesh.wedge_vertex)
    if normals == "recompute" and _is_source_surface(mesh, vertices, faces, face_wedges, overrides, morph_overrides):
        normals = "copy"  # an unsimplified level (a chain's LOD0): its authored normals and tangents are exact
    recompute = normals in ("recompute", "faceted") and any("NORMAL" in a for a in mesh.primitive_attributes.values())
    corner_normals = None
    if recompute and normals == "faceted":
        corner_normals = face_corner_normals(vertices, faces)
    elif recompute:
        source_normals = mesh.wedge_attributes.get("NORMAL")
        corner_source = source_normals[face_wedges.ravel()][:, :3] if source_normals is not None \
            else np.full((faces.size, 3), np.nan)
        corner_normals = recomputed_normals(vertices, faces, corner_source, normal_weighting,
                                            corner_wedges=face_wedges.ravel() if source_normals is not None else None)
    # TANGENT with recomputed normals: rebuilt from them and the normal texture's UVs, else dropped.
    tangent_uv: dict[int, str | None] = {}
    if recompute:
        for prim_index, attrs in mesh.primitive_attributes.items():
            if "TANGENT" in attrs:
                uv_name = _normal_texcoord(builder.doc, source_prims[prim_index])
                tangent_uv[prim_index] = uv_name if uv_name in attrs else None
    rebuilt = sorted(p for p, uv in tangent_uv.items() if uv)
    dropped = sorted(p for p, uv in tangent_uv.items() if not uv)
    lines = ([f"mesh {mesh.name!r}: rebuilt TANGENT of primitive(s) {rebuilt} from the recomputed normals and "
              "UVs (MikkTSpace convention)"] if rebuilt else []) + \
        ([f"mesh {mesh.name!r}: dropped TANGENT of primitive(s) {dropped} (normals were recomputed, so the stored "
          "tangent frames no longer match, and the primitive has no UVs to rebuild them from; renderers derive "
          "tangents, e.g. MikkTSpace)"] if dropped else [])
    report.extend(line for line in lines if line not in report)  # once per mesh, whichever level first
    weight_columns = encode_skin_sets(joints, weights, weights_type, asset.skeletons[mesh.skin_index].bone_count) \
        if mesh.is_skinned else []
    filled_missing = 0
    attribute_repairs: set[str] = set()
    quantized = "KHR_mesh_quantization" in (builder.doc.get("extensionsUsed") or [])
    orphans: set[str] = set()
    out: dict[int, dict] = {}
    for prim_index in sorted(mesh.primitive_attributes):
        face_ids = np.nonzero(face_primitive == prim_index)[0]
        if face_ids.size == 0:
            continue
        corners = (face_ids[:, None] * 3 + np.arange(3)).ravel()
        corner_vertex = faces.ravel()[corners]
        corner_wedge = face_wedges.ravel()[corners]
        rebuild_tangent = tangent_uv.get(prim_index)
        written = [(name, width) for name, width in sorted(mesh.primitive_attributes[prim_index].items())
                   if not (name == "TANGENT" and recompute)]
        values: dict[str, np.ndarray] = {}
        for name, width in written:
            if name == "NORMAL" and recompute:
                values[name] = corner_normals[corners]
            elif name in overrides:
                table = overrides[name].reshape(-1, overrides[name].shape[-1])
                values[name] = table[corners, :width]
            else:
                values[name] = mesh.wedge_attributes[name][corner_wedge, :width]
        target_values: list[dict[str, np.ndarray]] = []
        for target_index, names in enumerate(mesh.primitive_target_attributes.get(prim_index, [])):
            deltas = {}
            for name in names:
                if name == "TANGENT" and recompute and not rebuild_tangent:
                    continue
                given = morph_overrides[target_index].get(name) if morph_overrides is not None else None
                deltas[name] = given.reshape(-1, 3)[corners] if given is not None \
                    else mesh.morph_targets[target_index][name][corner_wedge]
            target_values.append(deltas)

        # glTF vertex = (vertex, written values); face normals differ per face, not per input wedge.
        if overrides or morph_overrides is not None or (recompute and normals == "faceted"):
            key_columns = [corner_vertex[:, None].astype(np.float64), *values.values(),
                           *(d for target in target_values for d in target.values())]
            keys = row_groups(np.concatenate(key_columns, axis=1))
        else:  # the input's sharing: (vertex, wedge)
            keys = corner_vertex * wedge_count + corner_wedge
        # Numbered in order of first use (keeps the face order's cache locality).
        first_corner, local = first_use_numbering(keys)
        if rebuild_tangent:
            tangents, local_faces, origin = rebuilt_tangents(
                vertices[corner_vertex[first_corner]], local.reshape(-1, 3), values["NORMAL"][first_corner]
                if "NORMAL" in values else corner_normals[corners][first_corner],
                np.nan_to_num(values[rebuild_tangent][first_corner]))
            first_corner, local = first_corner[origin], local_faces.ravel()
        out_vertex = corner_vertex[first_corner]
        count = len(first_corner)

        attributes: dict[str, int] = {"POSITION": builder.add(vertices[out_vertex].astype(np.float32), "VEC3",
                                                              target=ARRAY_BUFFER, bounds=True)}
        for name, width in written:
            column = values[name][first_corner]
            if name == "NORMAL" and recompute:
                attributes[name] = builder.add(column, _TYPE_OF_WIDTH[width], target=ARRAY_BUFFER)
                continue
            missing = ~np.isfinite(column).all(axis=1)
            if missing.any():  # corner wedges taken from a primitive lacking this attribute
                filled_missing += int(missing.sum())
                column = np.where(missing[:, None], 0.0, column)
            column, component_type, normalized = conformed_attribute(
                name, column, mesh.primitive_attribute_formats.get(prim_index, {}).get(name, (FLOAT, False)),
                quantized, lambda: face_corner_normals(vertices, faces)[corners][first_corner], attribute_repairs)
            attributes[name] = builder.add(encode_components(column, component_type, normalized),
                                           _TYPE_OF_WIDTH[width], component_type, normalized=normalized,
                                           target=ARRAY_BUFFER)
        if rebuild_tangent:
            attributes["TANGENT"] = builder.add(tangents.astype(np.float32), "VEC4", target=ARRAY_BUFFER)
        for set_number, (joint_column, weight_column, weight_ctype, joint_ctype) in enumerate(weight_columns):
            attributes[f"JOINTS_{set_number}"] = builder.add(joint_column[out_vertex], "VEC4", joint_ctype,
                                                             target=ARRAY_BUFFER)
            attributes[f"WEIGHTS_{set_number}"] = builder.add(weight_column[out_vertex], "VEC4", weight_ctype,
                                                              normalized=weight_ctype != FLOAT, target=ARRAY_BUFFER)
        targets = [target_accessors(builder, deltas, first_corner, attributes, orphans) for deltas in target_values]
        index_type = UNSIGNED_SHORT if count <= 65535 else UNSIGNED_INT  # 65535 is the u16 restart value
        index_dtype = np.uint16 if index_type == UNSIGNED_SHORT else np.uint32
        primitive: dict = {"attributes": attributes,
                           "indices": builder.add(local.astype(index_dtype)[:, None], "SCALAR", index_type,
                                                  target=ELEMENT_ARRAY_BUFFER),
                           "mode": 4}
        original = source_prims[prim_index]
        for key in ("material", "extras"):
            if key in original:
                primitive[key] = copy.deepcopy(original[key])
        extensions = {k: copy.deepcopy(v) for k, v in (original.get("extensions") or {}).items()
                      if k not in COMPRESSION_EXTENSIONS}
        if extensions:
            primitive["extensions"] = extensions
        if targets:
            primitive["targets"] = targets
        out[prim_index] = primitive
    # ``orphans``: target attributes the primitive lacks, dropped; reported by conformance._morph_targets_without_base
    report.extend(line for line in attribute_repair_lines(attribute_repairs) if line not in report)
    if filled_missing:
        report.append(f"mesh {mesh.name!r} level {level}: {filled_missing} vertices took attributes from a wedge "
                      "of a primitive without them; filled with zeros")
    if not out:
        raise InputError(f"replacement for mesh {mesh.mesh_index} ({mesh.name!r}) level {level}: no faces")
    return out


def _merge_primitives(original: list[dict], rebuilt: dict[int, dict], mesh: SkinnedMesh) -> list[dict]:
    """Original primitive order: triangle primitives replaced (or dropped when empty), others kept."""
    merged = []
    for index, primitive in enumerate(original):
        if index in rebuilt:
            merged.append(rebuilt[index])
        elif index in mesh.other_primitives:
            merged.append(copy.deepcopy(primitive))
    return merged


def _add_lod_sibling(doc: dict, mesh: SkinnedMesh, level: int, primitives: list[dict],
                     skin: int | None = None) -> list[tuple[int, int]]:
    """A new mesh ``<name>_LOD<level>`` and, per instancing node, an MSFT_lod node using it (bound to
    ``skin`` when given, else to its node's skin); returns (node, its new LOD node) pairs."""
    source_mesh = doc["meshes"][mesh.mesh_index]
    new_mesh: dict = {"name": f"{mesh.name}_LOD{level}", "primitives": primitives}
    for key in ("weights", "extras"):
        if key in source_mesh:
            new_mesh[key] = copy.deepcopy(source_mesh[key])
    doc["meshes"].append(new_mesh)
    new_mesh_index = len(doc["meshes"]) - 1
    nodes = doc["nodes"]
    added = []
    for node_index in mesh.node_indices:
        node = nodes[node_index]
        base = node.get("name") or f"node{node_index}"
        sibling = {"name": f"{base}_LOD{level}", "mesh": new_mesh_index}
        # A skinned node's own transform is ignored (the joints place the mesh): not copied.
        keys = ("skin", "weights", "extras") if "skin" in node else \
            ("translation", "rotation", "scale", "matrix", "weights", "extras")
        for key in keys:
            if key in node:
                sibling[key] = copy.deepcopy(node[key])
        if skin is not None and "skin" in node:
            sibling["skin"] = skin
        # The node's other extensions (e.g. EXT_mesh_gpu_instancing) hold for its levels too.
        others = {k: copy.deepcopy(v) for k, v in (node.get("extensions") or {}).items() if k != "MSFT_lod"}
        if others:
            sibling["extensions"] = others
        nodes.append(sibling)
        sibling_index = len(nodes) - 1
        # MSFT_lod: the LOD nodes stay out of the scene graph; the original node names them, finest first.
        extensions = node.setdefault("extensions", {})
        if level == 1:  # a file that had levels already (re-simplified): the new chain replaces them
            extensions["MSFT_lod"] = {"ids": []}
        extensions.setdefault("MSFT_lod", {"ids": []})["ids"].append(sibling_index)
        used = doc.setdefault("extensionsUsed", [])
        if "MSFT_lod" not in used:
            used.append("MSFT_lod")
        # The sibling follows the same animation channels (transform, morph weights) as its original.
        for animation in doc.get("animations", []):
            extra = [copy.deepcopy(c) for c in animation.get("channels", [])
                     if (c.get("target") or {}).get("node") == node_index]
            for channel in extra:
                channel["target"]["node"] = sibling_index
            animation.get("channels", []).extend(extra)
        added.append((node_index, sibling_index))
    return added

"""One file's LOD chain from a settings dict: what ``skinlod lod`` does, as a function of its settings.

Used by every batch worker; the settings are those of :mod:`skinlod.batch.settings`.
"""
from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from skinlod.error_budget import held_out_errors, simplify_within_error
from skinlod.io import Asset, read_gltf
from skinlod.io.conformance import check_input
from skinlod.io.validator import ValidatorUnavailable, validate
from skinlod.chain import level_list, write_chain
from skinlod.options import from_settings, pipeline_keywords
from skinlod.pipeline import LodRun, simplify_asset


def output_names(relative: str, settings: dict[str, Any], levels: int) -> list[str]:
    """Relative output paths of an asset: ``<dir>/<stem>_LOD<i>.glb`` per level, or ``<dir>/<stem>.glb``."""
    folder, _, name = relative.rpartition("/")
    stem = name.rsplit(".", 1)[0]
    prefix = f"{folder}/" if folder else ""
    if settings["layout"] == "single":
        return [f"{prefix}{stem}.glb"]
    return [f"{prefix}{stem}_LOD{i}.glb" for i in range(levels)]


def pipeline_options(settings: dict[str, Any]) -> dict[str, Any]:
    """The keyword arguments of :func:`skinlod.pipeline.simplify_asset` for these settings."""
    return pipeline_keywords(*from_settings(settings), method=settings["method"], skinned_only=settings["skinned_only"],
                             n_levels=1, first_lod=0)


def level_stats(asset: Asset, run: LodRun, settings: dict[str, Any]) -> list[dict[str, Any]]:
    """Per level: triangles of the file, welded vertices and used joints of the simplified meshes,
    the widest influence count and the cap."""
    rows = []
    for i, triangles in enumerate(run.file_triangle_counts()):
        vertices, joints, widest = 0, set(), 0
        for lods in run.meshes:
            geometry = lods.geometries[i]
            vertices += len(geometry.vertices)
            if lods.mesh.is_skinned and geometry.weights is not None and len(geometry.weights):
                used = geometry.weights > 0
                widest = max(widest, int(used.sum(axis=1).max()))
                names = asset.skeletons[lods.mesh.skin_index].joint_names
                joints.update(names[int(j)] for j in np.unique(geometry.joints[used]))
        rows.append({"level": i, "triangles": int(triangles), "vertices": int(vertices), "joints": len(joints),
                     "influences": widest, "influence_cap": settings["max_influences"]})
    return rows


def write_levels(asset: Asset, run: LodRun, paths: list[Path], settings: dict[str, Any]) -> list[str]:
    """The files of the chain: one per level, or one with MSFT_lod (``layout = "single"``)."""
    return write_chain(asset, run, paths, settings["layout"], weights_type=settings["weights_type"],
                       naming=settings["naming"], screen_coverage=settings["screen_coverage"],
                       no_lod_animations=settings["no_lod_animations"])


def make_lods(source: Path, relative: str, staging: Path, settings: dict[str, Any]
              ) -> tuple[list[str], list[dict], list[str], dict | None]:
    """Read ``source``, simplify, write its files under ``staging`` (relative names kept); returns the
    relative names, the per-level rows, the notes and the validator's counts (None unless asked)."""
    # A library holds props too: a file of rigid meshes only is simplified in its rest pose.
    asset = read_gltf(source, rigid=not settings["skinned_only"], require_skin=False)
    check_input(asset.source, strict=settings["strict"])
    levels = level_list(asset, settings)
    if settings["max_error"] is not None:
        run = simplify_within_error(asset, levels, settings["max_error"], **pipeline_options(settings))
    else:
        run = simplify_asset(asset, levels, **pipeline_options(settings))
    names = output_names(relative, settings, len(run.ratios))
    paths = [staging / name for name in names]
    write_levels(asset, run, paths, settings)
    rows = level_stats(asset, run, settings)
    for row, name in zip(rows, names * len(rows) if len(names) == 1 else names):
        row["file"] = name
    if settings["evaluate"]:
        for row, error in zip(rows, held_out_errors(asset, run)):
            row["held_out_rms_percent"] = error
    validator = validator_counts(paths) if settings["validate"] else None
    return names, rows, list(run.report), validator


def validator_counts(paths: list[Path]) -> dict[str, Any]:
    """The validator's errors and warnings summed over ``paths`` (or why it could not run)."""
    counts: dict[str, Any] = {"errors": 0, "warnings": 0}
    try:
        for path in paths:
            result = validate(path)
            counts["errors"] += result["errors"]
            counts["warnings"] += result["warnings"]
    except ValidatorUnavailable as exc:
        counts = {"unavailable": str(exc)}
    return counts


class NeedsRun(Exception):
    """The outputs cannot be measured as they are (e.g. one MSFT_lod file): make them again."""


def _run_from_files(asset: Asset, paths: list[Path]) -> SimpleNamespace:
    """What :func:`held_out_errors` reads of a LodRun, from the level files written (layout files)."""
    levels = [read_gltf(path, rigid=False, require_skin=False) for path in paths]
    meshes = []
    for mesh in asset.meshes:
        geometries = []
        for level in levels:
            match = [m for m in level.meshes if m.mesh_index == mesh.mesh_index]
            if len(match) != 1 or match[0].joints.max(initial=0) >= asset.skeletons[mesh.skin_index].bone_count:
                raise NeedsRun(f"mesh {mesh.mesh_index} not found as it was written")
            geometries.append(match[0])
        meshes.append(SimpleNamespace(mesh=mesh, geometries=geometries))
    return SimpleNamespace(meshes=meshes, ratios=[None] * len(paths))


def measure_outputs(source: Path, outdir: Path, record: dict[str, Any], settings: dict[str, Any]
                    ) -> tuple[list[dict], dict | None]:
    """An up-to-date asset's level rows and validator counts with what ``settings`` now ask for measured on
    its files (``--evaluate``: held-out error of every level; ``--validate``); :class:`NeedsRun` when
    they cannot be (one MSFT_lod file is measured by making it again)."""
    rows = [dict(row) for row in record["levels"]]
    paths = [outdir / name for name in record["outputs"]]
    if settings["evaluate"] and any("held_out_rms_percent" not in row for row in rows):
        if settings["layout"] != "files" or len(paths) != len(rows):
            raise NeedsRun("one MSFT_lod file")
        asset = read_gltf(source, rigid=not settings["skinned_only"], require_skin=False)
        for row, error in zip(rows, held_out_errors(asset, _run_from_files(asset, paths))):
            row["held_out_rms_percent"] = error
    validator = record.get("validator")
    if settings["validate"] and (validator or {}).get("errors") is None:
        validator = validator_counts(paths)
    return rows, validator

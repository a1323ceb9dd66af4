"""``skinlod.lod``: a file in, its LOD chain out, saved as the command line saves it.

    import skinlod
    chain = skinlod.lod("hero.glb", ratios=[0.5, 0.25, 0.1])
    print(chain.triangles)                     # LOD0 (the input, capped influences), LOD1, LOD2, LOD3
    chain.save("out/hero.glb")                 # out/hero_LOD0.glb ... out/hero_LOD3.glb
    chain.save("out/hero_lods.glb", layout="single", naming="unity")   # one file, MSFT_lod

``skinlod lod IN -o OUT`` is this module: the same levels and byte for byte the same files (tested).
The options are the groups of :mod:`skinlod.options`; :func:`write_chain` is what both write with.
"""
from __future__ import annotations

import functools
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Never

from skinlod.api import METHODS
from skinlod.batch import settings as known
from skinlod.error_budget import simplify_within_error
from skinlod.errors import ArgumentError, InputError
from skinlod.files import FileGuard
from skinlod.io import Asset, read_gltf, write_gltf
from skinlod.io.buffers import written_files
from skinlod.io.conformance import check_input, input_repairs
from skinlod.io.summary import all_triangles
from skinlod.pipeline import LodRun, simplify_asset

from .options import Limits, Sampling, Seams, Skinning, option_group, pipeline_keywords, unknown_keyword

__all__ = ["lod", "LodChain", "write_chain", "level_paths", "chain_levels", "level_list", "LAYOUTS", "NAMINGS", "WEIGHTS_TYPES"]

LAYOUTS = known.LAYOUTS  # "files": one file per level; "single": one file, MSFT_lod
NAMINGS = known.NAMINGS
WEIGHTS_TYPES = ("float", "u8", "u16")
OUTPUT_SUFFIXES = (".glb", ".gltf")

Progress = Callable[[str, int, int], None]
LOD_KEYWORDS = ("ratios", "targets", "method", "skinned_only", "sampling", "seams", "skinning", "limits", "progress")
SAVE_KEYWORDS = ("layout", "naming", "weights_type", "screen_coverage", "no_lod_animations")


def level_paths(output: str | os.PathLike[str], count: int) -> list[Path]:
    """``out/hero.glb`` -> ``out/hero_LOD0.glb`` ... ``_LOD<count-1>.glb``: the files of ``layout="files"``."""
    path = Path(output)
    return [path.with_name(f"{path.stem}_LOD{i}{path.suffix}") for i in range(count)]


def chain_levels(ratios: Sequence[float] | None, targets: Sequence[int] | None) -> list[float | int]:
    """LOD0 (1.0: the input) then the ratios, or the triangle targets (counted on the file when read)."""
    levels: list[float | int] = list(targets or ratios or known.DEFAULT_RATIOS)
    if targets or levels[0] != 1.0:
        levels = [1.0, *levels]
    return levels


def level_list(asset: Asset, settings: Mapping[str, Any]) -> list[float | int]:
    """LOD0 (the input, capped) then the ratios, or the triangle targets of the WHOLE file: a target
    counts the triangles left as they are (``skinned_only``) too, so they are taken off it."""
    if settings.get("targets"):
        simplified = [*asset.meshes, *([] if settings["skinned_only"] else asset.rigid_meshes)]
        untouched = max(all_triangles(asset.gltf) - sum(len(m.faces) for m in simplified), 0)
        return [1.0] + [max(1, int(t) - untouched) for t in settings["targets"]]
    return [1.0] + list(settings["ratios"])


def write_chain(asset: Asset, run: LodRun, paths: Sequence[Path], layout: str, *, weights_type: str = "float",
                naming: str = "plain", screen_coverage: Sequence[float] | None = None,
                no_lod_animations: bool = False, guard: FileGuard | None = None) -> list[str]:
    """Write the chain: ``paths`` holds one file per level (``layout="files"``) or the one file of
    ``"single"``; returns the writer's notes. ``skinlod lod`` and :meth:`LodChain.save` write with this."""
    replacements, skins = run.replacements(), run.level_joints()
    written: list[str] = []
    if layout == "single":
        written += write_gltf(asset, paths[0], replacements, layout="lod_siblings", weights_type=weights_type,
                              normals=run.writer_normals(), normal_weighting="angle", guard=guard, naming=naming,
                              screen_coverage=screen_coverage, level_joints=skins)
        return written
    for i, path in enumerate(paths):
        written += write_gltf(asset, path, {k: [v[i]] for k, v in replacements.items()}, layout="replace",
                              weights_type=weights_type, normals=run.writer_normals(), normal_weighting="angle",
                              guard=guard, animations=i == 0 or not no_lod_animations, naming=naming, level=i,
                              level_joints={k: [v[i]] for k, v in skins.items()})
    return written


def _choice(argument: str, value: Any, allowed: Sequence[str]) -> str:
    if not isinstance(value, str) or value not in allowed:
        raise ArgumentError(f"{argument} must be one of {', '.join(map(repr, allowed))}, got {value!r}")
    return value


def _path(argument: str, value: Any) -> Path:
    if isinstance(value, bool) or not isinstance(value, (str, os.PathLike)):
        raise ArgumentError(f"{argument} must be a path (str or pathlib.Path), got {type(value).__name__} {value!r}")
    return Path(value)


def _levels(argument: str, value: Any, check: Callable[[Any], Any], what: str) -> Any:
    if value is None:
        return None
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise ArgumentError(f"{argument} must be a list of {what}, e.g. {argument}=[...], got "
                            f"{type(value).__name__} {value!r}")
    if any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value):
        raise ArgumentError(f"{argument} must be a list of {what}, got {list(value)!r}")
    try:
        return check(list(value))
    except ValueError as exc:
        hint = ("; for triangle counts give targets=[...]" if argument == "ratios" and any(v > 1 for v in value)
                else "")
        raise ArgumentError(f"{argument}: {exc}{hint}") from None


@dataclass
class LodChain:
    """The levels of one file, finest first: ``levels[0]`` is LOD0, the input at full detail (with the
    influence cap applied), then one level per ratio or target, all from one decimation run per mesh.

    ``run`` holds the per-mesh geometry (:class:`skinlod.pipeline.LodRun`), ``asset`` the file read,
    ``problems`` the input's spec violations that the written files repair, one line each (refused
    with ``Limits(strict=True)``)."""

    asset: Asset
    run: LodRun
    source: Path
    problems: list[str]

    @property
    def ratios(self) -> list[float]:
        """The triangle ratio of every level (1.0 for LOD0)."""
        return list(self.run.ratios)

    @property
    def triangles(self) -> list[int]:
        """Triangles of every level's whole file (what ``skinlod lod`` prints)."""
        return self.run.file_triangle_counts()

    @property
    def notes(self) -> list[str]:
        """What the run repaired, relaxed or could not reach, one line each."""
        return list(self.run.report)

    def __len__(self) -> int:
        return len(self.run.ratios)

    def save(self, path: str | os.PathLike[str], *, layout: str = "files", naming: str = "plain",
             weights_type: str = "float", screen_coverage: Sequence[float] | None = None,
             no_lod_animations: bool = False, **unknown: Never) -> list[Path]:
        """Write the chain as ``skinlod lod -o PATH`` does; returns the files written.

        Parameters
        ----------
        path
            A ``.glb`` or ``.gltf`` path (never the input).
        layout
            ``"files"`` (default): one complete file per level, ``<stem>_LOD<i><suffix>`` beside
            ``path``; ``"single"``: ``path`` itself, every mesh node listing its coarser levels in
            ``MSFT_lod``.
        naming
            ``"plain"``, ``"unity"``, ``"unreal"`` or ``"godot"`` (see ``--naming``).
        weights_type
            ``"float"``, ``"u8"`` or ``"u16"`` storage of the skin weights.
        screen_coverage
            ``layout="single"`` only: the ``MSFT_screencoverage`` values, finest first.
        no_lod_animations
            ``layout="files"``: leave the clips out of LOD1..n.
        """
        for name in unknown:
            raise unknown_keyword("LodChain.save()", name, SAVE_KEYWORDS)
        output = _path("path", path)
        layout = _choice("layout", layout, LAYOUTS)
        naming = _choice("naming", naming, NAMINGS)
        weights_type = _choice("weights_type", weights_type, WEIGHTS_TYPES)
        if not isinstance(no_lod_animations, bool):
            raise ArgumentError(f"no_lod_animations must be True or False, got {no_lod_animations!r}")
        coverage = _levels("screen_coverage", screen_coverage, known.check_coverage,
                           "screen height fractions in (0, 1]")
        if coverage is not None and layout != "single":
            raise ArgumentError("screen_coverage is for layout='single' (MSFT_screencoverage)")
        if output.suffix.lower() not in OUTPUT_SUFFIXES:
            raise ArgumentError(f"path must end in .glb or .gltf, got {str(output)!r}")
        paths = [output] if layout == "single" else level_paths(output, len(self))
        guard = FileGuard([self.asset.path, *self.asset.source.resources])
        guard.plan([f for p in paths for f in written_files(p)])  # never over the input or its resources
        for p in paths:
            p.parent.mkdir(parents=True, exist_ok=True)
        write_chain(self.asset, self.run, paths, layout, weights_type=weights_type, naming=naming,
                    screen_coverage=coverage, no_lod_animations=no_lod_animations, guard=guard)
        return paths


def lod(source: str | os.PathLike[str], ratios: Sequence[float] | None = None, *,
        targets: Sequence[int] | None = None, method: str = "skinlod", skinned_only: bool = False,
        sampling: Sampling | Mapping[str, Any] | None = None, seams: Seams | Mapping[str, Any] | None = None,
        skinning: Skinning | Mapping[str, Any] | None = None, limits: Limits | Mapping[str, Any] | None = None,
        progress: Progress | None = None, **unknown: Never) -> LodChain:
    """Make the LOD chain of a ``.glb`` / ``.gltf`` file, as ``skinlod lod`` does.

    Parameters
    ----------
    source
        The file (never modified).
    ratios
        Triangle ratios of LOD1, LOD2, ..., decreasing, in (0, 1] (default 0.5, 0.25, 0.1, 0.05).
    targets
        Instead of ``ratios``: triangles of the whole file per level, e.g. ``[20000, 5000, 1500]``.
    method
        ``"skinlod"`` (Landreneau & Schaefer), or a baseline: ``"static"``, ``"static-optimal"``,
        ``"mohr-gleicher"``, ``"decoro"``.
    skinned_only
        Simplify only the skinned meshes (rigid parts are copied unchanged).
    sampling, seams, skinning, limits
        The option groups :class:`~skinlod.options.Sampling`, :class:`~skinlod.options.Seams`,
        :class:`~skinlod.options.Skinning`, :class:`~skinlod.options.Limits` (or dicts of their
        fields); None takes the defaults.
    progress
        Called as ``progress(mesh_name, done, expected)`` during the decimation.

    Returns
    -------
    LodChain
        LOD0 first; ``chain.save(path)`` writes it. Wrong arguments raise
        :class:`skinlod.errors.ArgumentError`, a bad file :class:`skinlod.errors.InputError`, both
        naming what is wrong.
    """
    for name in unknown:
        raise unknown_keyword("skinlod.lod()", name, LOD_KEYWORDS)
    path = _path("source", source)
    if ratios is not None and targets is not None:
        raise ArgumentError("give ratios or targets, not both")
    checked_ratios = _levels("ratios", ratios, known.check_ratios, "triangle ratios in (0, 1], decreasing")
    checked_targets = _levels("targets", targets, known.check_targets, "triangle counts >= 1, decreasing")
    method = _choice("method", method, list(METHODS))
    if not isinstance(skinned_only, bool):
        raise ArgumentError(f"skinned_only must be True or False, got {skinned_only!r}")
    if progress is not None and not callable(progress):
        raise ArgumentError(f"progress must be a function progress(mesh_name, done, expected), got {progress!r}")
    groups = (option_group("sampling", sampling, Sampling), option_group("seams", seams, Seams),
              option_group("skinning", skinning, Skinning), option_group("limits", limits, Limits))
    limit = groups[3]
    if not path.exists():
        raise InputError(f"{path}: no such file")
    asset = read_gltf(path, rigid=not skinned_only, allowed_roots=[Path(p) for p in limit.allow_path])
    check_input(asset.source, strict=limit.strict)  # a spec error not repaired (or any, strict): refused
    levels = chain_levels(checked_ratios, checked_targets)
    if checked_targets:
        levels = level_list(asset, {"targets": checked_targets, "skinned_only": skinned_only})
    keywords = pipeline_keywords(*groups, method=method, skinned_only=skinned_only, n_levels=len(levels),
                                 first_lod=0)
    simplify: Callable[..., LodRun] = simplify_asset
    if limit.max_error is not None:
        simplify = functools.partial(simplify_within_error, max_error=limit.max_error)
    run = simplify(asset, levels, progress=progress, **keywords)
    return LodChain(asset=asset, run=run, source=path, problems=input_repairs(asset.source))

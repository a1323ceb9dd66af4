"""A self-contained HTML report of an LOD chain: the original and its levels animating side by side.

    from skinlod.report import write_report
    info = write_report("CesiumMan.glb", ["out/CesiumMan_LOD1.glb", "out/CesiumMan_LOD2.glb"], "report.html")
    info.bytes, info.sizes, info.seconds

The page embeds three.js (found by :func:`skinlod.report.three_source.find_three`), the original and
exactly the levels given, so it opens from disk with no server and no network. It plays the file's
clips in sync (clip chooser, time scrubber, orbit controls, wireframe and texture toggles), colours each
level by its per-vertex distance to the deformed original in the current pose (a fixed legend in % of
the diagonal), and shows a table per level and plots of error against triangle count and over the
clip's time. An original above ``display_max_triangles`` is shown decimated (rest-pose QEM), the page
says so; every error is measured on the full original.
"""
from __future__ import annotations

import html
import os
import re
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from skinlod import __version__
from skinlod.errors import InputError
from skinlod.file_errors import evaluate_files
from skinlod.io import read_gltf, write_gltf
from skinlod.pipeline import simplify_asset

from .measure import (TEST_CLIP_DEGREES, TEST_CLIP_POSES, TEST_CLIP_SECONDS, Clip, LevelRow, MeshErrors,
                      clip_frames, frame_errors, level_row, random_pose_clip)
from .page import Payloads, render_page
from .three_source import MISSING_HINT, ThreeModules, find_three, three_modules

__all__ = ["ReportInfo", "write_report", "find_three", "MISSING_HINT", "DISPLAY_MAX_TRIANGLES", "legend_top"]

# The original is drawn decimated above this many triangles: the page stays small and smooth in a
# software-rendered browser, and the levels (the subject) are shown as they are.
DISPLAY_MAX_TRIANGLES = 100_000
# Tops of the error legend, % of the diagonal: one per page, the same for every level and frame.
LEGEND_STEPS = (0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0)

Progress = Callable[[str, int, int], None]


@dataclass
class ReportInfo:
    """What :func:`write_report` wrote."""

    path: Path
    bytes: int                                  # size of the HTML file
    sizes: dict[str, int]                       # bytes in the page per kind: three.js, models, errors
    seconds: float                              # to measure and write
    rows: list[LevelRow]                        # the table: the original, then each level
    notes: list[str] = field(default_factory=list)


def _label(path: Path, index: int) -> str:
    match = re.search(r"_LOD(\d+)$", path.stem)
    return f"LOD{match.group(1)}" if match else (path.stem or f"level {index + 1}")


def _check_paths(original: Path, levels: Sequence[Path], out: Path) -> None:
    for path in (original, *levels):
        if not path.exists():
            raise InputError(f"{path}: no such file")
        if not path.is_file():
            raise InputError(f"{path}: not a file")
    if out.suffix.lower() not in (".html", ".htm"):
        raise InputError(f"{out}: the report must end in .html")
    for path in (original, *levels):
        if out.resolve() == path.resolve():
            raise InputError(f"{out}: refusing to overwrite an input file")
    for parent in out.resolve().parents:
        if parent.exists():
            if not parent.is_dir():
                raise InputError(f"{out}: {parent} is a file, not a folder")
            break


def _glb_bytes(asset, path: Path, scratch: Path) -> tuple[bytes, object]:
    """The file as GLB bytes, and the asset those bytes read as (a .gltf is rewritten as one .glb)."""
    if path.suffix.lower() == ".glb":
        return path.read_bytes(), asset
    out = scratch / f"{len(list(scratch.iterdir()))}.glb"
    write_gltf(asset, out, {})
    return out.read_bytes(), read_gltf(out)


def _display_copy(asset, limit: int, scratch: Path) -> tuple[bytes, int]:
    """The original decimated to about ``limit`` triangles (rest-pose QEM, seams kept), as GLB bytes."""
    run = simplify_asset(asset, [int(limit)], method="static", poses="rest", attributes="copy")
    out = scratch / "display.glb"
    write_gltf(asset, out, {k: [v[0]] for k, v in run.replacements().items()}, layout="replace",
               normals=run.writer_normals())
    return out.read_bytes(), int(run.file_triangle_counts()[0])


def _heldout(original: Path, levels: Sequence[Path], rows: list[LevelRow], poses: str) -> str:
    """Fills the rows' held-out error as ``skinlod evaluate`` measures it (the whole file, every mesh
    posed, in % of the file's rest diagonal); returns which poses those were."""
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:  # one file each; C++ releases the GIL
        tables = list(pool.map(lambda level: evaluate_files(original, [level], poses=poses), levels))
    for row, table in zip(rows[1:], tables):
        whole = next((r for r in table["files"][0]["levels"] if "mean_rms_percent" in r), None)
        meshes = table["files"][0]["meshes"]
        row.heldout_rms = whole["mean_rms_percent"] if whole else max(m["mean_rms_percent"] for m in meshes)
        row.heldout_max = whole["worst_max_percent"] if whole else max(max(m["max_percent"]) for m in meshes)
    if not tables:
        return "no level to measure"
    what = "; ".join(sorted(set(tables[0]["pose_sets"].values())))
    return f"{what}; RMS is the mean over them, max the largest, of the whole file in % of its rest diagonal"


def legend_top(measured: list[list[MeshErrors]]) -> float:
    """The legend's top for a page: the smallest of LEGEND_STEPS at or above the 99th percentile of every
    level's per-vertex error over all frames (so the coarsest level spans the ramp, and a few spikes
    saturate instead of washing out the rest)."""
    values = [m.vertex_percent.ravel() for level in measured for m in level]
    top = float(np.percentile(np.concatenate(values), 99)) if values else 0.0
    return next((step for step in LEGEND_STEPS if step >= top), LEGEND_STEPS[-1])


def _error_entry(errors: MeshErrors, legend: float, payloads: Payloads) -> dict:
    """The page's record of one level mesh's error frames: uint8 (frames, vertices), 255 = the legend's top."""
    values = np.clip(np.rint(errors.vertex_percent * (255.0 / legend)), 0, 255).astype(np.uint8)
    return {"mesh": errors.mesh_index, "vertices": int(values.shape[1]), "frames": int(values.shape[0]),
            "blob": payloads.add(values.tobytes(), "errors"),
            "map_blob": payloads.add(errors.wedge_vertex.astype("<u4").tobytes(), "errors"),
            "primitives": {str(p): {"offset": o, "count": c} for p, (o, c) in errors.primitives.items()}}


def _joint_nodes(original, asset) -> dict[str, int]:
    """Original joint node -> the same joint's node in ``asset`` (by joint name), for the test-pose clip."""
    names: dict[str, int] = {}
    for skeleton in asset.skeletons.values():
        names.update(zip(skeleton.joint_names, (int(n) for n in skeleton.joint_nodes)))
    out = {}
    for skeleton in original.skeletons.values():
        for name, node in zip(skeleton.joint_names, skeleton.joint_nodes):
            if name in names:
                out[str(int(node))] = names[name]
    return out


def _keys(clip: Clip) -> dict | None:
    """A made clip's keys for the page: times and, per original joint node, (K, 4) local rotations."""
    if clip.key_times is None:
        return None
    return {"times": clip.key_times.tolist(),
            "rotations": {str(n): np.round(q, 6).ravel().tolist() for n, q in clip.key_rotations.items()}}


def _clip_series(level: list[MeshErrors], clips: list[Clip]) -> list[dict]:
    """Per clip, the level's two-sided RMS and max in each frame (its worst mesh in that clip)."""
    level = [m for m in level if m.rms is not None]
    out, offset = [], 0
    for clip in clips:
        k = len(clip.plot)
        if not level:
            out.append({"rms": [0.0] * k, "max": [0.0] * k})
        else:
            worst = max(level, key=lambda m: float(np.max(m.rms[offset:offset + k])))
            out.append({"rms": [round(float(x), 5) for x in worst.rms[offset:offset + k]],
                        "max": [round(float(x), 5) for x in worst.max[offset:offset + k]]})
        offset += k
    return out


def _table_html(rows: list[LevelRow]) -> str:
    def num(x, digits=4):
        return "—" if x is None else f"{x:.{digits}f}"

    head = ("<table><thead><tr><th>level</th><th>file</th><th>triangles</th><th>vertices</th><th>joints</th>"
            "<th>influences</th><th>held-out RMS %</th><th>held-out max %</th><th>seconds</th></tr></thead><tbody>")
    body = []
    for row in rows:
        body.append(f"<tr><td>{html.escape(row.label)}</td><td>{html.escape(Path(row.file).name)}</td>"
                    f"<td>{row.triangles:,}</td><td>{row.vertices:,}</td><td>{row.joints}</td><td>{row.influences}</td>"
                    f"<td>{num(row.heldout_rms)}</td><td>{num(row.heldout_max)}</td>"
                    f"<td>{'—' if row.seconds is None else f'{row.seconds:.2f}'}</td></tr>")
    return head + "".join(body) + "</tbody></table>"


def write_report(original_path, level_paths, out_path, *, labels: Sequence[str] | None = None,
                 seconds: Sequence[float | None] | None = None, legend_percent: float | None = None,
                 display_max_triangles: int = DISPLAY_MAX_TRIANGLES, heldout_poses: str = "auto",
                 three_folder=None, notes: Sequence[str] = (), progress: Progress | None = None) -> ReportInfo:
    """Write one self-contained HTML page showing ``level_paths`` against ``original_path``.

    Parameters
    ----------
    original_path : the input .glb/.gltf the levels were made from.
    level_paths : the level files, finest first (each is embedded; nothing else is).
    out_path : the .html to write (its folder is made).
    labels : one name per level (default: ``LOD<i>`` from a ``_LOD<i>`` file name, else the stem).
    seconds : per level, the seconds it took to make (shown in the table), or None.
    legend_percent : top of the error colour legend, % of the diagonal (default: :func:`legend_top`).
    display_max_triangles : above this, the original is drawn decimated (its errors are not).
    heldout_poses : pose spec for the table's held-out error (default: evaluate's held-out poses).
    three_folder : three's npm package folder (default: :func:`find_three`).
    notes : extra lines for the page's notes (e.g. how the levels were made).
    progress : ``progress(step, done, total)`` after each step.

    Returns
    -------
    ReportInfo
        Sizes and seconds of the page. InputError (one line) for a missing file, a level rigged to
        another skeleton, an output that is not .html, or three.js not found.
    """
    t0 = time.perf_counter()
    original_path, out_path = Path(original_path), Path(out_path)
    level_paths = [Path(p) for p in ([level_paths] if isinstance(level_paths, (str, os.PathLike)) else level_paths)]
    _check_paths(original_path, level_paths, out_path)
    if legend_percent is not None and not legend_percent > 0:
        raise InputError(f"legend_percent must be > 0, got {legend_percent}")
    if labels is not None and len(labels) != len(level_paths):
        raise InputError(f"{len(labels)} labels for {len(level_paths)} levels")
    if seconds is not None and len(seconds) != len(level_paths):
        raise InputError(f"{len(seconds)} seconds for {len(level_paths)} levels")
    three: ThreeModules = three_modules(three_folder if three_folder is not None else find_three())
    steps = 5
    done = 0

    def step(label: str) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(label, done, steps)

    labels = list(labels) if labels is not None else [_label(p, i) for i, p in enumerate(level_paths)]
    notes = list(notes)
    payloads = Payloads()
    with tempfile.TemporaryDirectory(prefix="skinlod-report-") as scratch_name:
        scratch = Path(scratch_name)
        original = read_gltf(original_path)
        notes += [f"{original_path.name}: {line}" for line in original.report]
        rows = [level_row("original", str(original_path), original)]
        clips = clip_frames(original)
        if not clips and original.skeletons:
            clips = [random_pose_clip(original)]
            notes.append(f"{original_path.name} has no animation: the views play {TEST_CLIP_POSES} seeded random poses "
                         f"(joints rotated up to {TEST_CLIP_DEGREES:g} degrees), {TEST_CLIP_SECONDS:g} s apart, "
                         "starting and ending in the rest pose.")
        original_bytes, original = _glb_bytes(original, original_path, scratch)
        step("read")
        level_assets = []
        for label, path in zip(labels, level_paths):
            asset = read_gltf(path)
            data_bytes, asset = _glb_bytes(asset, path, scratch)
            level_assets.append((label, path, asset, data_bytes))
            rows.append(level_row(label, str(path), asset))
        heldout = _heldout(original_path, level_paths, rows, heldout_poses)
        if seconds is not None:
            for row, s in zip(rows[1:], seconds):
                row.seconds = None if s is None else float(s)
        step("held-out error")

        shown_triangles = rows[0].triangles
        original_note = None
        if rows[0].triangles > display_max_triangles:
            original_bytes, shown_triangles = _display_copy(original, display_max_triangles, scratch)
            original_note = (f"The original ({rows[0].triangles:,} triangles) is drawn decimated to "
                             f"{shown_triangles:,} triangles for display (rest-pose QEM); every error is measured "
                             f"on the full original.")
            notes.append(original_note)
        step("display copy")
        models = [{"label": "original", "file": original_path.name, "triangles": shown_triangles,
                   "blob": payloads.add(original_bytes, "models"), "note": original_note,
                   "full_triangles": rows[0].triangles if original_note else None,
                   "joint_nodes": _joint_nodes(original, original)}]
        measured = frame_errors(original, [a for _, _, a, _ in level_assets], clips)
        step("error in every frame")
        legend = legend_percent if legend_percent is not None else legend_top(measured)
        errors: dict[str, list] = {}
        series: list[list[dict]] = [[] for _ in clips]
        for index, ((label, path, asset, data_bytes), level) in enumerate(zip(level_assets, measured), start=1):
            models.append({"label": label, "file": path.name, "triangles": rows[index].triangles,
                           "blob": payloads.add(data_bytes, "models"), "note": None,
                           "joint_nodes": _joint_nodes(original, asset)})
            errors[str(index)] = [_error_entry(m, legend, payloads) for m in level]
            for c, values in enumerate(_clip_series(level, clips)):
                series[c].append({"model": index, **values})
        if any(a.rigid_meshes for _, _, a, _ in level_assets):
            notes.append("Rigid (unskinned) parts are coloured by their distance to the original part (the same "
                         "in every pose: they move rigidly); the error-over-time plot shows the skinned meshes.")
        if not clips:
            notes.append(f"{original_path.name} has no skin: every view shows the rest pose.")
        offset = 0
        clip_data = []
        for clip in clips:
            clip_data.append({"index": clip.index, "name": clip.name, "start": clip.start, "end": clip.end,
                              "offset": offset, "times": [round(float(t), 5) for t in clip.times],
                              "plot": clip.plot.tolist(), "keys": _keys(clip)})
            offset += len(clip.times)
        data = {"generator": f"skinlod {__version__}", "three": three.version, "legend_percent": legend,
                "models": models, "clips": clip_data, "series": series, "errors": errors,
                "levels": [{"label": r.label, "model": i, "triangles": r.triangles, "heldout_rms": r.heldout_rms,
                            "heldout_max": r.heldout_max} for i, r in enumerate(rows) if i > 0]}
        placeholder = "#" * 10
        footer = (f"Written by skinlod {__version__} with three.js {three.version} embedded; this page is "
                  f"{placeholder} and needs no network.")
        text = render_page(title=original_path.name,
                           subtitle=f"{len(level_paths)} level{'s' if len(level_paths) != 1 else ''} against the "
                                    f"original; {len(clips)} clip{'s' if len(clips) != 1 else ''}",
                           notes=notes, table_html=_table_html(rows), heldout=heldout,
                           footer=footer, data=data, payloads=payloads, three=three)
        size = len(text.encode("utf-8"))
        text = text.replace(placeholder, f"{size / 1e6:7.2f} MB".strip().rjust(len(placeholder)), 1)
        out_path.parent.mkdir(parents=True, exist_ok=True)
        partial = out_path.with_name(out_path.name + ".partial")
        partial.write_text(text, encoding="utf-8")
        os.replace(partial, out_path)
        step("written")
    return ReportInfo(path=out_path, bytes=out_path.stat().st_size, sizes=dict(payloads.sizes),
                      seconds=time.perf_counter() - t0, rows=rows, notes=notes)

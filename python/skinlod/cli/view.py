"""``skinlod view`` and ``lod --report``: one self-contained HTML page of the levels animating."""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from skinlod.errors import InputError
from skinlod.io import read_gltf, write_gltf
from skinlod.report import find_three, write_report

from .fbx import refuse_fbx
from .paths import check_folder, same_file
from .progress import ProgressBar

EPILOG_VIEW = """\
examples:
  skinlod view CesiumMan.glb out/CesiumMan_LOD1.glb out/CesiumMan_LOD2.glb -o CesiumMan.html
  skinlod lod Fox.glb -o out/Fox.glb --ratios 0.5,0.25,0.1 --report out/Fox.html   # the same page, from lod

The page is one file that opens from disk with no server and no network: three.js and the models are
inside it. It plays the file's clips on the original and every level in sync (clip chooser, scrubber,
orbit, wireframe and texture toggles; a file without animation plays seeded random poses), colours
each level by its distance to the deformed original in the current pose (one legend per page, in % of
the bounding-box diagonal), and shows the levels' table (held-out RMS and max as
'skinlod evaluate' measures them) and plots of error against triangles and over the clip's time
(click a level's worst frame to go there). An original over 100,000 triangles is drawn decimated, and
the page says so; only the levels named are embedded.

skinlod carries three.js (npm's three, MIT; its licence is beside it in the installed package).
$SKINLOD_THREE (or $SKINLOD_TOOLS) may name another copy: three's package folder, a node_modules
folder holding it, or the folder above that node_modules.
"""


def add_parser(sub) -> None:
    p = sub.add_parser("view", help="write one HTML page: the original and its levels animating side by side",
                       formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EPILOG_VIEW)
    p.add_argument("original", type=Path, help="the input file the levels were made from")
    p.add_argument("levels", type=Path, nargs="*", help="level files, finest first (each is embedded, nothing else)")
    p.add_argument("-o", "--output", type=Path, required=True, help="the .html to write")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar and no summary")
    p.set_defaults(run=run_view)


def add_report_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--report", type=Path, metavar="HTML",
                   help="also write a self-contained HTML page of the levels animating (see 'skinlod view --help')")


def check_report_path(path: Path | None, *inputs: Path) -> None:
    """What writing the page needs, before any work: an .html path whose folder can be made, that is
    none of the inputs, and three.js (the copy skinlod carries, or the one a variable names)."""
    if path is None:
        return
    if path.suffix.lower() not in (".html", ".htm"):
        raise InputError(f"{path}: the report must end in .html")
    if any(same_file(path, source) for source in inputs):
        raise InputError(f"{path}: refusing to overwrite an input file")
    check_folder(path)
    find_three()


def report(original: Path, levels: list[Path], out: Path, quiet: bool, **options) -> None:
    bar = ProgressBar(not quiet)
    try:
        info = write_report(original, levels, out, progress=bar, **options)
    finally:
        bar.done()
    if not quiet:
        parts = ", ".join(f"{k} {v / 1e6:.2f} MB" for k, v in info.sizes.items())
        print(f"wrote {out}: {info.bytes / 1e6:.2f} MB ({parts}) in {info.seconds:.1f} s")


def lod_report(args, asset, run, paths: list[Path], layout: str) -> None:
    """lod's --report: levels 1.. (level 0 is the input with the influence cap, the page's original)."""
    made = sum(v for k, v in run.seconds.items() if k in ("poses", "decimate"))
    with tempfile.TemporaryDirectory(prefix="skinlod-lod-") as scratch:
        levels = paths[1:]
        if layout == "single":  # the page embeds one file per level
            replacements = run.replacements()
            # named after the file written (its levels are <node>_LOD<i> inside it), not an input-named file
            levels = [Path(scratch) / f"{paths[0].stem}_LOD{i}.glb" for i in range(1, len(run.ratios))]
            for i, path in enumerate(levels, start=1):
                write_gltf(asset, path, {k: [v[i]] for k, v in replacements.items()}, layout="replace",
                           weights_type=args.weights_type, normals=run.writer_normals(), normal_weighting="angle")
        report(args.input, levels, args.report, args.quiet, seconds=[made] * len(levels),
               notes=[f"One decimation run made every level: its {made:.2f} s are each level's seconds."])


def run_view(args) -> int:
    refuse_fbx(args, args.original, *args.levels)
    check_report_path(args.output, args.original, *args.levels)
    for path in args.levels:  # the page embeds one file per level: an MSFT_lod file would pass as one level
        if path.is_file() and "MSFT_lod" in (read_gltf(path, rigid=False, require_skin=False).gltf.get("extensionsUsed") or []):
            raise InputError(f"{path}: holds an MSFT_lod chain (lod --layout single); view takes one file per level: "
                             "write them with lod --layout files, or run lod --report")
    report(args.original, list(args.levels), args.output, args.quiet)
    return 0

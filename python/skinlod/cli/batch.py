"""``skinlod batch``: a whole asset library, incremental and resumable, on local workers or Ray."""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from skinlod.batch import settings as known
from skinlod.batch.config import load_config
from skinlod.batch.runner import run_batch
from skinlod.errors import InputError

from .options import _typed, add_level_options, add_simplify_options

EPILOG = """\
examples:
  skinlod batch assets/characters -o build/lods                       # every .glb/.gltf below, mirrored
  skinlod batch 'assets/**/*.glb' hero.gltf -o build/lods --targets 20000,5000,1500
  skinlod batch assets -o build/lods --config lods.toml --jobs 2 --evaluate
  skinlod batch assets -o /shared/lods --ray auto                      # one Ray task per asset

OUTDIR mirrors the source tree: <dir>/<stem>_LOD0.glb ... (or <dir>/<stem>.glb with --layout single),
plus OUTDIR/manifest.json and manifest.csv (per asset and level: triangles, vertices, joints, influence
cap, held-out error with --evaluate, seconds, peak memory, validator result with --validate, settings
hash, error). A second run skips every asset whose input bytes (and .bin / image files) and settings
are unchanged; a killed run restarted finishes what is missing and leaves no partial file. One failing
asset never stops the others; exit code 1 when any failed (the summary lists them).

config (--config lods.toml): a [defaults] table, then [[assets]] tables with a 'match' glob (on the
path under its source root; '*' crosses folders; without '/' it also matches the file name) and the
settings they change. Keys are the options' names with '_': ratios, targets, max_error, layout,
naming, screen_coverage, poses, method, max_influences, weights_type, normals, ignore_seams,
crease_angle, free_borders, attributes, attribute_weight, no_relax_seams, refit, importance,
importance_color, lock_joints, skinned_only, evaluate, validate. Precedence: [defaults] < options on
the command line < [[assets]].
"""

# Options of the batch run itself, not settings of an asset (not in the settings hash).
_RUN_OPTIONS = ("sources", "output", "config", "jobs", "ray", "retries", "timeout", "force", "quiet", "verbose",
                "timings_json", "command", "run", "parser", "allow_path", "max_memory")


def add_parser(sub) -> None:
    p = sub.add_parser("batch", help="LODs of a whole asset library: folders, globs, a config, incremental, in parallel",
                       formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EPILOG)
    p.add_argument("sources", nargs="+", metavar="SRC", help="files, folders (searched recursively) or globs")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="OUTDIR", help="output folder")
    p.add_argument("--config", type=Path, metavar="TOML", help="defaults and per-asset overrides (see below)")
    add_level_options(p)
    add_simplify_options(p)
    p.add_argument("--evaluate", action="store_true", help="measure every level on held-out poses (slower)")
    p.add_argument("--validate", action="store_true", help="run the Khronos glTF Validator on every output")
    # Everything above is a setting: absent unless given, so that the config's defaults can apply.
    for action in p._actions:
        if action.dest not in ("help", "sources", "output", "config"):
            action.default = argparse.SUPPRESS
    p.add_argument("--jobs", type=_typed(_jobs), default=1, metavar="N",
                   help="local worker processes (default 1; 0: one per CPU)")
    p.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                   help="one Ray task per asset: on the cluster at ADDRESS ('auto': the running one), or on a local "
                        "Ray started for this batch (needs 'pip install ray'; paths must be visible to every node)")
    p.add_argument("--retries", type=_typed(_count), default=2, metavar="N",
                   help="retries of an asset whose worker died (default 2), then it is reported failed")
    p.add_argument("--timeout", type=_typed(_seconds), metavar="S", help="give up on an asset after S seconds (local)")
    p.add_argument("--force", action="store_true", help="process every asset, even those that are up to date")
    p.set_defaults(run=run)


def _jobs(text: str) -> int:
    value = _count(text)
    return value or (os.cpu_count() or 1)


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise ValueError(f"expected a whole number, got {text!r}") from None
    if value < 0:
        raise ValueError(f"expected a number >= 0, got {text}")
    return value


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value > 0:
        raise ValueError(f"expected seconds > 0, got {text!r}")
    return value


class _Progress:
    """One line per asset on stderr (a bar when it is a terminal): the batch's progress over assets."""

    def __init__(self, quiet: bool):
        self.quiet = quiet

    def __call__(self, record: dict, done: int, total: int) -> None:
        if self.quiet:
            return
        state = record["status"]
        if record.get("skipped"):
            state = "up to date" if state == "ok" else "failed, input unchanged"
        extra = f" {record.get('seconds', 0):.1f} s" if not record.get("skipped") and record.get("seconds") else ""
        error = f": {record['error']}" if record.get("error") else ""
        print(f"[{done}/{total}] {record['asset']}: {state}{extra}{error}", file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    if getattr(args, "timings_json", None) is not None:
        raise InputError("--timings-json is for one file; a batch writes OUTDIR/manifest.json")
    given = {k: v for k, v in vars(args).items() if k not in _RUN_OPTIONS}
    command_line = {k: known.check(k, v) for k, v in given.items()}
    config = load_config(args.config) if args.config is not None else None
    summary = run_batch(args.sources, args.output, config=config, command_line=command_line, jobs=args.jobs,
                        use_ray=args.ray is not None, ray_address=args.ray or None, retries=args.retries,
                        timeout=args.timeout, force=args.force, progress=_Progress(getattr(args, "quiet", False)))
    checked = f", {len(summary.checked)} up to date and measured" if summary.checked else ""
    unchanged = f" ({summary.unchanged_failures} unchanged since the last run)" if summary.unchanged_failures else ""
    print(f"{summary.total} assets: {len(summary.processed)} processed, {len(summary.up_to_date)} skipped (up to "
          f"date){checked}, {len(summary.failed)} failed{unchanged} ({summary.seconds:.1f} s); "
          f"manifest: {args.output / 'manifest.json'}")
    for asset, error in summary.failed.items():
        print(f"failed: {asset}: {error}")
    return summary.exit_code

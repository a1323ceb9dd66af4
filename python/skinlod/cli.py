"""The ``skinlod`` command line: simplify, lod, inspect, evaluate, demo.

Exit codes: 0 success, 1 bad input (one line on stderr says why), 2 bad usage.
"""
from __future__ import annotations

import argparse
import math
import json
import os
import sys
import time
from pathlib import Path
from typing import Callable, Sequence

from skinlod.errors import InputError, SkinlodError

PROG = "skinlod"

EPILOG_SIMPLIFY = """\
examples:
  skinlod simplify CesiumMan.glb -o CesiumMan_10.glb --ratio 0.1
  skinlod simplify Fox.glb -o fox_lo.glb --target-faces 200 --poses distinct:24
  skinlod simplify body.glb -o body_lo.glb --ratio 0.05 --poses random:32:40 --weights-type u8
  skinlod simplify robot.glb -o robot_lo.glb --ratio 0.25 --skinned-only --timings-json t.json

Every triangle mesh is simplified: skinned meshes over the example poses, rigid (unskinned) parts in
their rest pose; the file's triangle budget is shared by its meshes (a mesh that cannot go lower passes
the rest to the others). --skinned-only leaves the rigid parts as they are.

pose specs (--poses): 'anim:N[:CLIP]' N frames uniform in time over all clips (or the clip named or
numbered CLIP); 'distinct:N[:CLIP]' the N most distinct frames; 'random:N[:DEG[:SEED]]' seeded random
joint rotations up to DEG degrees; 'rest'; join with '+', e.g. 'anim:16+random:8' or 'anim:8:Walk'.
Default 'auto': anim:16, or random:16:45 for files without animation.
"""

EPILOG_LOD = """\
examples:
  skinlod lod CesiumMan.glb -o out/CesiumMan.glb --ratios 0.5,0.25,0.1  # out/CesiumMan_LOD0.glb ... _LOD3.glb
  skinlod lod Fox.glb -o Fox_lods.glb --ratios 0.5,0.2 --layout single  # one file: MSFT_lod levels <name>_LOD1..2
  skinlod lod RobotExpressive.glb -o out/robot.glb --ratios 0.5,0.25,0.1 --timings-json out/t.json

LOD0 is the input at full detail (with the influence cap applied); LOD1.. are the ratios, all from
one decimation run per mesh.
"""


class ProgressBar:
    """A one-line progress bar on stderr; silent when stderr is not a terminal or with --quiet."""

    def __init__(self, enabled: bool):
        self.enabled = enabled and sys.stderr.isatty()
        self._last = 0.0

    def __call__(self, label: str, done: int, total: int) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self._last < 0.1 and done < total:
            return
        self._last = now
        frac = min(1.0, done / total) if total else 1.0
        bar = "#" * int(30 * frac)
        sys.stderr.write(f"\r{label[:24]:<24} [{bar:<30}] {100 * frac:5.1f}%")
        sys.stderr.flush()

    def done(self) -> None:
        if self.enabled:
            sys.stderr.write("\r" + " " * 70 + "\r")
            sys.stderr.flush()


def _ratio(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not 0.0 < value <= 1.0:
        raise argparse.ArgumentTypeError(f"a ratio must be in (0, 1], got {text}")
    return value


def _ratios(text: str) -> list[float]:
    items = text.split(",")
    if any(not t.strip() for t in items):
        raise argparse.ArgumentTypeError(f"an empty ratio in {text!r}")
    values = [_ratio(t) for t in items]
    if any(b >= a for a, b in zip(values, values[1:])):
        raise argparse.ArgumentTypeError(f"ratios must decrease from LOD1 to the last level, got {text}")
    return values


def _checked_by(check: Callable[[str], object], text: str) -> str:
    """``text`` if ``check`` accepts it; its InputError as argparse's usage error (exit 2) otherwise."""
    try:
        check(text)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _pose_spec(text: str) -> str:
    """The syntax of a pose spec ('auto' or terms); what depends on the file is checked on reading it."""
    from skinlod.poses import pose_spec_terms

    return text if text == "auto" else _checked_by(pose_spec_terms, text)


def _color_mask(text: str) -> str:
    from skinlod.pipeline import parse_color_mask

    return _checked_by(parse_color_mask, text)


def _crease_angle(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 0.0 <= value <= 180.0:
        raise argparse.ArgumentTypeError(f"an angle in degrees in [0, 180], got {text!r}")
    return value


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {text}")
    return value


def _influences(text: str) -> int | None:
    if text in ("none", "uncapped"):
        return None
    value = _positive_int(text)
    if value > 16:
        raise argparse.ArgumentTypeError("at most 16 influences (or 'none' to lift the cap)")
    return value


def _name_values(text: str, ok: Callable[[str, float], bool], expected: str) -> dict[str, float]:
    """``NAME=VALUE,...`` as a dict; argparse's error naming what was ``expected`` for a bad item."""
    out = {}
    for item in text.split(","):
        name, sep, value = item.partition("=")
        try:
            number = float(value)
        except ValueError:
            number = float("nan")
        if not sep or not name or not (math.isfinite(number) and ok(name, number)):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {item!r}")
        out[name] = number
    return out


def _importance(text: str) -> dict[str, float]:
    return _name_values(text, lambda _, factor: factor > 0, "JOINT=FACTOR with FACTOR > 0")


def _attribute_weights(text: str) -> dict[str, float]:
    from skinlod.pipeline import ATTRIBUTE_COST_WEIGHTS

    return _name_values(text, lambda name, w: name in ATTRIBUTE_COST_WEIGHTS and w >= 0,
                        f"ATTR=W with ATTR one of {', '.join(ATTRIBUTE_COST_WEIGHTS)} and W >= 0")


def _add_simplify_options(p: argparse.ArgumentParser) -> None:
    from skinlod.api import METHODS

    p.add_argument("--max-influences", type=_influences, default=4, metavar="N",
                   help="at most N bones per vertex on every level, 1..16 or 'none' (default 4)")
    p.add_argument("--poses", type=_pose_spec, default="auto", metavar="SPEC",
                   help="example poses (see below; default auto)")
    p.add_argument("--method", choices=list(METHODS), default="skinlod",
                   help="skinlod (default: Landreneau & Schaefer), or a baseline for comparison")
    p.add_argument("--weights-type", choices=["float", "u8", "u16"], default="float",
                   help="storage of WEIGHTS_n: float, or normalized u8/u16 summing exactly to 1")
    p.add_argument("--normals", choices=["recompute", "copy"], default="recompute",
                   help="recompute normals from the simplified surface, angle-weighted, keeping hard edges "
                        "(default), or copy each corner's source normal (custom-normal hard-surface models)")
    p.add_argument("--ignore-seams", action="store_true",
                   help="let UV, colour, morph and material seams move (lower geometric error, textures may swim)")
    p.add_argument("--crease-angle", type=_crease_angle, metavar="DEG",
                   help="also keep hard normal edges sharper than DEG degrees as seams")
    p.add_argument("--free-borders", action="store_true", help="let open borders (holes, part edges) erode")
    p.add_argument("--attributes", choices=["auto", "solved", "interpolate", "copy"], default="auto",
                   help="UVs, colours and morph deltas at each new corner. solved: UVs and colours in the "
                        "collapse cost, each corner's least-squares best value; interpolate: the original "
                        "surface's values at the corner, in its own chart; copy: one input vertex's values. "
                        "auto (default): solved, or interpolate with --ignore-seams")
    p.add_argument("--attribute-weight", type=_attribute_weights, metavar="ATTR=W,...",
                   help="weights of attribute error in the collapse cost: TEXCOORD_0, COLOR_0 (a shift of one "
                        "UV / colour unit weighs like moving the surface by W bounding-box diagonals; default "
                        "0.1 with solved attributes, 0 with interpolate/copy) and MORPH (every morph target "
                        "counts like W more example poses; default 0)")
    p.add_argument("--no-relax-seams", action="store_true",
                   help="stop at the face count where the seam rules stall instead of relaxing them")
    p.add_argument("--importance", type=_importance, metavar="JOINT=F,...",
                   help="scale the cost around these joints and their children, e.g. head=4,hand_L=2")
    p.add_argument("--importance-color", type=_color_mask, metavar="ATTR[:CH][=F]",
                   help="scale the cost by a painted vertex colour: 1 + (F - 1) x the channel's value, e.g. "
                        "COLOR_0:r=10 (channel r/g/b/a, default r; F default 10)")
    p.add_argument("--lock-joints", type=lambda t: [x for x in t.split(",") if x], metavar="J1,J2",
                   help="never move vertices weighted mostly to these joints (or their children)")
    p.add_argument("--skinned-only", action="store_true",
                   help="simplify only the skinned meshes; rigid (unskinned) meshes are copied unchanged")
    p.add_argument("--timings-json", type=Path, metavar="PATH",
                   help="write the seconds of read / poses / decimate / write, the triangles of every level "
                        "and what each mesh reached, as JSON")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar and no report")


class _Parser(argparse.ArgumentParser):
    """One line on bad usage (exit 2) pointing to --help, not the whole usage block; no abbreviated
    options (``lod --ratio`` must not mean ``--ratios``). The subcommands' parsers are of this class too."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message}\n(see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog=PROG,
        description="Levels of detail for skinned glTF characters that still look right when they animate "
        "(Landreneau & Schaefer 2009: per-pose quadrics, new rest positions AND new skin weights).",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="run 'skinlod COMMAND --help' for a command's options and examples",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("simplify", help="simplify every mesh of a file to one level",
                       formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EPILOG_SIMPLIFY)
    p.add_argument("input", type=Path, help="input .glb or .gltf")
    p.add_argument("-o", "--output", type=Path, required=True, help="output .glb or .gltf (never the input)")
    target = p.add_mutually_exclusive_group(required=True)
    target.add_argument("--ratio", type=_ratio, help="keep this fraction of the triangles, in (0, 1]")
    target.add_argument("--target-faces", type=_positive_int,
                        help="keep about this many triangles over the meshes simplified (the whole file, or its "
                             "skinned meshes with --skinned-only)")
    _add_simplify_options(p)

    p = sub.add_parser("lod", help="write an LOD chain from one decimation run",
                       formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EPILOG_LOD + "\n" + EPILOG_SIMPLIFY.split("\n\n", 1)[1])
    p.add_argument("input", type=Path, help="input .glb or .gltf")
    p.add_argument("-o", "--output", type=Path, required=True,
                   help="output path; with --layout files, LOD i is written to <stem>_LOD<i><suffix>")
    p.add_argument("--ratios", type=_ratios, default=[0.5, 0.25, 0.1, 0.05], metavar="R1,R2,...",
                   help="triangle ratios of LOD1, LOD2, ... (default 0.5,0.25,0.1,0.05)")
    p.add_argument("--layout", choices=["files", "single"], default="files",
                   help="one file per level (default), or one file where each mesh node lists its levels "
                        "<node>_LOD1, _LOD2, ... in the MSFT_lod extension (level 0 keeps the names)")
    _add_simplify_options(p)

    p = sub.add_parser("inspect", help="what a skinned file holds: triangles, joints, influences, weights, topology",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog="examples:\n  skinlod inspect CesiumMan.glb\n"
                              "  skinlod inspect RobotExpressive.glb --json > robot.json\n")
    p.add_argument("input", type=Path, help="input .glb or .gltf")
    p.add_argument("--json", action="store_true", help="machine-readable output")

    p = sub.add_parser("evaluate", help="surface error of a simplified file against its original, over poses",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog="examples:\n  skinlod evaluate CesiumMan.glb CesiumMan_LOD2.glb --poses anim:32\n"
                              "  skinlod evaluate body.glb body_lo.glb --poses random:16:40:7 --json\n"
                              "  skinlod evaluate Fox.glb fox_skinlod.glb fox_static.glb --plot fox.png   # methods side by side\n")
    p.add_argument("original", type=Path, help="the input file the LODs were made from")
    p.add_argument("simplified", type=Path, nargs="+", help="one or more simplified files (e.g. one per method)")
    p.add_argument("--poses", type=_pose_spec, default="auto", metavar="SPEC",
                   help="test poses (default: 32 held-out animation frames, or 32 random poses with seed 1000)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("--plot", type=Path, metavar="PNG", help="write the error per pose as a plot (needs matplotlib)")

    p = sub.add_parser("demo", help="build the project's procedural creature, simplify it into an LOD chain, report",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog="examples:\n  skinlod demo\n  skinlod demo -o /tmp/creature --quiet\n")
    p.add_argument("-o", "--output", type=Path, default=Path("demo_out"), help="output folder (default demo_out)")
    p.add_argument("-q", "--quiet", action="store_true")
    return parser


def _version() -> str:
    from skinlod import __version__

    return __version__


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return a.resolve() == b.resolve()


def _check_io_paths(input_path: Path, outputs: Sequence[Path]) -> None:
    if not input_path.exists():
        raise InputError(f"{input_path}: no such file")
    if not input_path.is_file():
        raise InputError(f"{input_path}: not a file")
    for output in outputs:
        if output.suffix.lower() not in (".glb", ".gltf"):
            raise InputError(f"{output}: the output must end in .glb or .gltf")
        if _same_file(output, input_path) or output.resolve() == input_path.resolve():
            raise InputError(f"{output}: refusing to overwrite the input file")
        _check_folder(output)


def _check_folder(path: Path) -> None:
    """The folder ``path`` goes in can be made: no part of it is an existing file."""
    for parent in path.resolve().parents:
        if parent.exists():
            if not parent.is_dir():
                raise InputError(f"{path}: {parent} is a file, not a folder")
            break


def _lod_paths(output: Path, count: int) -> list[Path]:
    return [output.with_name(f"{output.stem}_LOD{i}{output.suffix}") for i in range(count)]


def _levels_text(values: Sequence[int]) -> str:
    return "/".join(str(v) for v in values)


def _print_report(run, paths: Sequence[Path | str], quiet: bool) -> None:
    if quiet:
        return
    for line in run.report:
        print(f"note: {line}")
    if len(run.meshes) > 1 or any(any(m.stalled) for m in run.meshes):
        for m in run.meshes:
            kind = "skinned" if m.mesh.is_skinned else "rigid"
            stalled = "  (stalled)" if any(m.stalled) else ""
            print(f"mesh {m.mesh.name} ({kind}, {len(m.mesh.faces)} triangles): reached "
                  f"{_levels_text(m.reached)} for targets {_levels_text(m.targets)}{stalled}")
    untouched = f", {run.untouched_triangles} of them untouched" if run.untouched_triangles else ""
    for path, ratio, count, budget in zip(paths, run.ratios, run.file_triangle_counts(), run.budgets):
        print(f"{path}: {count} triangles (ratio {ratio:g}, budget {budget + run.untouched_triangles}{untouched})")
    print("time: " + ", ".join(f"{k} {v:.2f} s" for k, v in run.seconds.items()))


def _timings(args, run, paths: Sequence[Path], layout: str) -> dict:
    return {
        "file": str(args.input),
        "command": args.command,
        "layout": layout,
        "outputs": [str(p) for p in paths],
        "seconds": {**{k: round(v, 4) for k, v in run.seconds.items()},
                    "total": round(sum(run.seconds.values()), 4)},
        "ratios": run.ratios,
        "budgets": [b + run.untouched_triangles for b in run.budgets],
        "triangles": run.file_triangle_counts(),
        "untouched_triangles": run.untouched_triangles,
        "passes": run.passes,
        "meshes": run.mesh_table(),
    }


def cmd_simplify(args, ratios: list[float | int], paths: list[Path], layout: str) -> int:
    from skinlod.io import read_gltf, write_gltf
    from skinlod.pipeline import simplify_asset

    _check_io_paths(args.input, paths)
    if args.timings_json is not None:
        if _same_file(args.timings_json, args.input) or args.timings_json.resolve() in {p.resolve() for p in paths}:
            raise InputError(f"{args.timings_json}: --timings-json must not be the input or an output")
    t0 = time.perf_counter()
    asset = read_gltf(args.input, rigid=not args.skinned_only)
    t_read = time.perf_counter() - t0
    bar = ProgressBar(not args.quiet)
    try:
        run = simplify_asset(asset, ratios, poses=args.poses, method=args.method,
                             max_influences=args.max_influences, skinned_only=args.skinned_only, progress=bar,
                             seams=not args.ignore_seams, normal_crease_deg=args.crease_angle,
                             importance=args.importance, lock_joints=args.lock_joints,
                             keep_borders=not args.free_borders, relax_seams=not args.no_relax_seams,
                             attributes=args.attributes, attribute_weights=args.attribute_weight,
                             importance_color=args.importance_color)
    finally:
        bar.done()
    run.seconds = {"read": t_read, **run.seconds}
    t0 = time.perf_counter()
    replacements = run.replacements()
    if layout == "single":
        write_gltf(asset, paths[0], replacements, layout="lod_siblings", weights_type=args.weights_type,
                   normals=args.normals, normal_weighting="angle")
    else:
        for i, path in enumerate(paths):
            write_gltf(asset, path, {k: [v[i]] for k, v in replacements.items()}, layout="replace",
                       weights_type=args.weights_type, normals=args.normals, normal_weighting="angle")
    run.seconds["write"] = time.perf_counter() - t0
    labels = paths if layout != "single" else [f"{paths[0]} LOD{i}" for i in range(len(run.ratios))]
    _print_report(run, labels, args.quiet)
    if args.timings_json is not None:
        args.timings_json.parent.mkdir(parents=True, exist_ok=True)
        args.timings_json.write_text(json.dumps(_timings(args, run, paths, layout), indent=2) + "\n")
    return 0


def cmd_inspect(args) -> int:
    from skinlod.io import inspect, read_gltf

    if not args.input.exists():
        raise InputError(f"{args.input}: no such file")
    info = inspect(read_gltf(args.input))
    if args.json:
        print(json.dumps(info, indent=2, default=_json_default))
    else:
        from skinlod.io.summary import format_inspect

        print(format_inspect(info))
    return 0


def _json_default(x):
    import numpy as np

    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(type(x))


def cmd_evaluate(args) -> int:
    from skinlod.evaluate import evaluate_files

    for path in (args.original, *args.simplified):
        if not path.exists():
            raise InputError(f"{path}: no such file")
    if args.plot:  # before the work, as for -o: the folder is made, a file in the way is an error
        _check_folder(args.plot)
        args.plot.parent.mkdir(parents=True, exist_ok=True)
    table = evaluate_files(args.original, args.simplified, poses=args.poses)
    if args.json:
        print(json.dumps(table, indent=2, default=_json_default))
    else:
        n_poses = len(next(iter(table["pose_labels"].values())))
        print(f"{n_poses} test poses ({args.poses}); errors in % of the original's rest bounding-box diagonal")
        rigid = table.get("rigid_meshes_skipped", 0)
        if rigid:
            print(f"note: {rigid} rigid (unskinned) mesh{'es' if rigid > 1 else ''} of the original not evaluated "
                  "(only skinned meshes are posed here)")
        names = [Path(e["file"]).name for e in table["files"]]
        shown = names if len(set(names)) == len(names) else [e["file"] for e in table["files"]]
        print(f"{'file':32s} {'mesh':24s} {'triangles':>15s} {'RMS mean':>9s} {'RMS worst':>9s} {'max mean':>9s} {'max worst':>9s}")
        for entry, label in zip(table["files"], shown):
            for mesh in entry["meshes"]:
                tris = f"{mesh['original_faces']}->{mesh['simplified_faces']}"
                print(f"{label[-32:]:32s} {mesh['name'][:24]:24s} {tris:>15s} "
                      f"{mesh['mean_rms_percent']:9.4f} {max(mesh['rms_percent']):9.4f} "
                      f"{mesh['mean_max_percent']:9.4f} {max(mesh['max_percent']):9.4f}")
    if args.plot:
        from skinlod.evaluate import plot_pose_errors

        plot_pose_errors(table, args.plot)
        if not args.json:
            print(f"wrote {args.plot}")
    return 0


def cmd_demo(args) -> int:
    from skinlod.demo import run_demo

    return run_demo(args.output, quiet=args.quiet)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        if args.command in ("simplify", "lod") and args.ignore_seams and (
                args.attributes == "solved" or any((args.attribute_weight or {}).values())):
            parser.exit(2, f"{PROG} {args.command}: error: --attributes solved and --attribute-weight need the "
                           f"seams (drop --ignore-seams)\n(see '{PROG} {args.command} --help')\n")
        if args.command == "simplify":
            level = args.ratio if args.ratio is not None else args.target_faces
            return cmd_simplify(args, [level], [args.output], "files")
        if args.command == "lod":
            ratios = list(args.ratios)
            if not ratios:
                parser.error("--ratios needs at least one ratio")
            if ratios[0] != 1.0:
                ratios = [1.0] + ratios
            paths = [args.output] if args.layout == "single" else _lod_paths(args.output, len(ratios))
            return cmd_simplify(args, ratios, paths, args.layout)
        if args.command == "inspect":
            return cmd_inspect(args)
        if args.command == "evaluate":
            return cmd_evaluate(args)
        if args.command == "demo":
            return cmd_demo(args)
    except (InputError, SkinlodError, ValueError) as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # e.g. `skinlod inspect x.glb | head`
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return 0
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"{PROG}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    parser.error(f"unknown command {args.command}")
    return 2


if __name__ == "__main__":
    sys.exit(main())

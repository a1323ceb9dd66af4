"""``skinlod evaluate``: the surface error of simplified files against their original, over test poses."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from skinlod.errors import InputError
from skinlod.file_errors import evaluate_files
from skinlod.files import FileGuard
from skinlod.plots import chain_rows, plot_evaluation, require_matplotlib

from .fbx import refuse_fbx
from .inspect import json_default
from .options import add_allow_path, pose_spec
from .output import say
from .paths import check_folder, guard_for


def add_parser(sub) -> None:
    p = sub.add_parser("evaluate", help="surface error of simplified files against their original, over poses",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog="examples:\n  skinlod evaluate CesiumMan.glb CesiumMan_LOD2.glb --poses anim:32\n"
                              "  skinlod evaluate body.glb body_lo.glb --poses random:16:40:7 --json\n"
                              "  skinlod evaluate Fox.glb fox_LOD1.glb fox_LOD2.glb --plot fox.png   # a chain\n"
                              "  skinlod evaluate RobotExpressive.glb robot_lods.glb   # an MSFT_lod file: every level\n"
                              "\nEvery mesh is measured: skinned meshes posed by their skin, rigid parts with the joint\n"
                              "that carries them. A mesh's errors are in % of that original mesh's rest bounding-box\n"
                              "diagonal; the whole-file rows (all meshes together, one per level) in % of the file's.\n"
                              "Default test poses: 32 held-out animation frames (between the 16 example frames the\n"
                              "simplifier uses), or 32 random poses (seed 1000) for files without animation.\n")
    p.add_argument("original", type=Path, help="the input file the LODs were made from")
    p.add_argument("simplified", type=Path, nargs="+",
                   help="one or more simplified files (levels of a chain, methods to compare, or one MSFT_lod file)")
    p.add_argument("--poses", type=pose_spec, default="auto", metavar="SPEC",
                   help="test poses (default: 32 held-out animation frames, or 32 random poses with seed 1000)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("--plot", type=Path, metavar="PNG",
                   help="plot the error per pose and, over a chain, against triangle count (needs skinlod[plot])")
    add_allow_path(p)
    p.set_defaults(run=run_evaluate)


def run_evaluate(args) -> int:
    refuse_fbx(args, args.original, *args.simplified)
    for path in (args.original, *args.simplified):
        if not path.exists():
            raise InputError(f"{path}: no such file")
    if args.plot:  # before the work: the plotting library is there, the folder can be made
        require_matplotlib()
        check_folder(args.plot)
        guard_for([args.original, *args.simplified], [args.plot])  # not over an input, before the work
    table = evaluate_files(args.original, args.simplified, poses=args.poses, allowed_roots=args.allow_path)
    if args.json:
        print(json.dumps(table, indent=2, default=json_default))  # ASCII: control characters come out escaped
    else:
        say("\n".join(format_table(table)))
    if args.plot:
        plot_evaluation(table, args.plot, guard=FileGuard(table["read_files"]))
        if not args.json:
            say(f"wrote {args.plot}")
    return 0


def format_table(table: dict) -> list[str]:
    """The evaluation as text: what is measured, a row per mesh and level, and the chain per level."""
    lines = [f"errors in % of {table['percent_of']}"]
    for skin, description in table["pose_sets"].items():
        lines.append(f"test poses (skin {skin}): {description}")
    names = [Path(e["file"]).name for e in table["files"]]
    shown = names if len(set(names)) == len(names) else [e["file"] for e in table["files"]]
    lines.append(f"{'file':28s} {'mesh':22s} {'kind':7s} {'triangles':>12s} {'RMS mean':>9s} {'RMS worst':>9s} "
                 f"{'max worst':>9s}  worst pose")
    for entry, label in zip(table["files"], shown):
        for mesh in entry["meshes"]:
            tris = f"{mesh['original_faces']}->{mesh['simplified_faces']}"
            lines.append(f"{label[-28:]:28s} {mesh['name'][:22]:22s} {mesh['kind']:7s} {tris:>12s} "
                         f"{mesh['mean_rms_percent']:9.4f} {mesh['worst_rms_percent']:9.4f} "
                         f"{max(mesh['max_percent']):9.4f}  {_worst(mesh)}")
    chain = chain_rows(table)
    if chain:
        lines.append("whole file, per level (all meshes together, % of the file's diagonal):")
        lines.append(f"{'file':28s} {'level':>5s} {'triangles':>9s} {'RMS mean':>9s} {'RMS worst':>9s} "
                     f"{'max worst':>9s}  worst pose")
        for row in chain:
            level = str(row["level"]) if row["in_chain"] else "-"  # a file of one level has no level number
            lines.append(f"{Path(row['file']).name[-28:]:28s} {level:>5s} {row['triangles']:9d} "
                         f"{row['mean_rms_percent']:9.4f} {row['worst_rms_percent']:9.4f} "
                         f"{row['worst_max_percent']:9.4f}  {_worst(row)}")
    for entry in table["files"]:
        for row in entry.get("levels", []):
            if "note" in row:
                lines.append(f"note: {Path(entry['file']).name} level {row['level']}: no whole-file row "
                             f"({row['note']})")
    return lines


def _worst(row: dict) -> str:
    """The worst pose's label, or '-' where every pose is exact (a full-detail level)."""
    return row["worst_pose"] if row["worst_rms_percent"] > 1e-9 else "-"

"""``skinlod evaluate``: the surface error of simplified files against their original, over test poses."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from skinlod.errors import InputError
from skinlod.evaluate import evaluate_files, plot_pose_errors

from .inspect import json_default
from .options import pose_spec
from .paths import check_folder


def add_parser(sub) -> None:
    p = sub.add_parser("evaluate", help="surface error of a simplified file against its original, over poses",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog="examples:\n  skinlod evaluate CesiumMan.glb CesiumMan_LOD2.glb --poses anim:32\n"
                              "  skinlod evaluate body.glb body_lo.glb --poses random:16:40:7 --json\n"
                              "  skinlod evaluate Fox.glb fox_skinlod.glb fox_static.glb --plot fox.png   # methods side by side\n")
    p.add_argument("original", type=Path, help="the input file the LODs were made from")
    p.add_argument("simplified", type=Path, nargs="+", help="one or more simplified files (e.g. one per method)")
    p.add_argument("--poses", type=pose_spec, default="auto", metavar="SPEC",
                   help="test poses (default: 32 held-out animation frames, or 32 random poses with seed 1000)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("--plot", type=Path, metavar="PNG", help="write the error per pose as a plot (needs matplotlib)")
    p.set_defaults(run=run_evaluate)


def run_evaluate(args) -> int:
    for path in (args.original, *args.simplified):
        if not path.exists():
            raise InputError(f"{path}: no such file")
    if args.plot:  # before the work, as for -o: the folder is made, a file in the way is an error
        check_folder(args.plot)
        args.plot.parent.mkdir(parents=True, exist_ok=True)
    table = evaluate_files(args.original, args.simplified, poses=args.poses)
    if args.json:
        print(json.dumps(table, indent=2, default=json_default))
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
        plot_pose_errors(table, args.plot)
        if not args.json:
            print(f"wrote {args.plot}")
    return 0

"""``skinlod inspect``: what a skinned file holds (triangles, joints, influences, weights, topology)."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from skinlod.errors import InputError
from skinlod.io import inspect, read_gltf
from skinlod.io.summary import format_inspect

from .fbx import refuse_fbx
from .options import add_allow_path
from .output import say


def add_parser(sub) -> None:
    p = sub.add_parser("inspect", help="what a skinned file holds: triangles, joints, influences, weights, topology",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog="examples:\n  skinlod inspect CesiumMan.glb\n"
                              "  skinlod inspect RobotExpressive.glb --json > robot.json\n")
    p.add_argument("input", type=Path, help="input .glb or .gltf")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    add_allow_path(p)
    p.set_defaults(run=run_inspect)


def run_inspect(args) -> int:
    refuse_fbx(args, args.input)
    if not args.input.exists():
        raise InputError(f"{args.input}: no such file")
    info = inspect(read_gltf(args.input, allowed_roots=args.allow_path))
    if args.json:
        print(json.dumps(info, indent=2, default=json_default))  # ASCII: control characters come out escaped
    else:
        say(format_inspect(info))
    return 0


def json_default(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(type(x))

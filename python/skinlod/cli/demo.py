"""``skinlod demo``: the project's procedural creature, simplified into an LOD chain and reported."""
from __future__ import annotations

import argparse
from pathlib import Path

from skinlod.demo import run_demo


def add_parser(sub) -> None:
    p = sub.add_parser("demo", help="build the project's procedural creature, simplify it into an LOD chain, report",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog="examples:\n  skinlod demo\n  skinlod demo -o /tmp/creature --quiet\n")
    p.add_argument("-o", "--output", type=Path, default=Path("demo_out"), help="output folder (default demo_out)")
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(run=run)


def run(args) -> int:
    return run_demo(args.output, quiet=args.quiet)

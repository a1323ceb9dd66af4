"""Paired timing of core_driver builds on one dumped input: the builds alternate run by run, so a
shared machine's slow spells fall on all of them alike. Also checks that they made the same levels.

    python bench/profile/ab.py /tmp/sub2_16.bin 10000 OLD/core_driver NEW/core_driver --runs 5

Each driver is a build of bench/profile (e.g. ``git archive REV cpp bench/profile`` built elsewhere).
Prints per driver the median and minimum of the total and of the decimation stage, and exits 1 if
the drivers' level digests differ.
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys


def run(driver: str, data: str, target: str, threads: str | None) -> dict[str, str]:
    env = dict(os.environ, **({"THREADS": threads} if threads else {}))
    out = subprocess.run([driver, data, target], capture_output=True, text=True, env=env, check=True).stdout
    words = out.split()
    return dict(zip(words[::2], words[1::2]))  # "seconds 16.4 setup 4.4 decimate 11.8 ... digest ..."


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("data")
    ap.add_argument("target")
    ap.add_argument("drivers", nargs="+")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--threads", help="THREADS for the drivers (default: all)")
    args = ap.parse_args()
    results: dict[str, list[dict[str, str]]] = {d: [] for d in args.drivers}
    for _ in range(args.runs):
        for driver in args.drivers:
            results[driver].append(run(driver, args.data, args.target, args.threads))
    for driver, runs in results.items():
        total = [float(r["seconds"]) for r in runs]
        decimate = [float(r["decimate"]) for r in runs]
        print(f"{driver}: total median {statistics.median(total):.2f} s (min {min(total):.2f}), "
              f"decimate median {statistics.median(decimate):.2f} s (min {min(decimate):.2f}), "
              f"solves {runs[0]['solves']}, digest {runs[0]['digest']}")
    digests = {r["digest"] for runs in results.values() for r in runs}
    if len(digests) > 1:
        print(f"the levels differ: digests {sorted(digests)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

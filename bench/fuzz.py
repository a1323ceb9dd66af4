"""The fuzz suite's long run: many seeds of tests/fuzz_engine.py, counts by outcome and failure class.

    python bench/fuzz.py                          # seeds 1..8, 1,000 random cases each (+ fixed families)
    python bench/fuzz.py --seeds 5 --cases 1000          # the long run of issue 25: every output validated
    python bench/fuzz.py --out bench/results/fuzz.json

Exit 1 when any case falls in a failure class (the failing cases are listed).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from common import DATA, REPO, write_results

sys.path.insert(0, str(REPO / "tests"))
from fuzz_engine import FAILURES, OUTCOMES, generate_cases, run_cases  # noqa: E402


def _markdown(results: dict) -> str:
    lines = ["# Fuzz runs (bench/fuzz.py)", "", "| run | cases | seconds | " + " | ".join(OUTCOMES)
             + " | outputs validated | passthrough | new validator errors | failures |",
             "|---|---:|---:|" + "---:|" * len(OUTCOMES) + "---:|---:|---:|---:|"]
    for name, run in results.items():
        counts = run["counts"]
        lines.append(f"| {name} | {run['cases']} | {run['seconds']:.0f} | "
                     + " | ".join(str(counts[k]) for k in OUTCOMES) + f" | {run['validated']} | {counts['passthrough']} | "
                     f"{counts['new-validator-error']} | {sum(counts[f] for f in FAILURES)} |")
    return "\n".join(lines) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=8, help="seeds 1..N (default 8)")
    parser.add_argument("--first-seed", type=int, default=1)
    parser.add_argument("--cases", type=int, default=1000, help="random cases per seed (default 1000)")
    parser.add_argument("--validate", type=int, default=None, help="validate only the first N outputs of a seed with "
                        "the Khronos validator (default: every output)")
    parser.add_argument("--timeout", type=float, default=60.0, help="seconds before a case counts as a hang")
    parser.add_argument("--out", type=str, help="write the counts as JSON (and .md) here")
    args = parser.parse_args()
    results = {}
    total = {name: 0 for name in OUTCOMES + FAILURES}
    failed = []
    started = time.monotonic()
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        cases = generate_cases(seed, args.cases, DATA)
        run = run_cases(cases, timeout=args.timeout, validate_outputs=args.validate)
        results[f"seed {seed}"] = {k: run[k] for k in ("counts", "seconds", "cases", "validated")}
        for key, value in run["counts"].items():
            total[key] += value
        failed += run["failures"]
        print(f"seed {seed}: {run['cases']} cases, {run['seconds']:.0f} s: "
              + ", ".join(f"{k} {v}" for k, v in run["counts"].items() if v), flush=True)
    results["all"] = {"counts": total, "seconds": time.monotonic() - started,
                      "cases": sum(r["cases"] for r in results.values()),
                      "validated": sum(r["validated"] for r in results.values())}
    print("all: " + ", ".join(f"{k} {v}" for k, v in total.items() if v))
    for name, problems, detail in failed:
        print(f"FAILED {name}: {problems}: {detail[-300:]}")
    if args.out:
        write_results(Path(args.out), results, _markdown)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

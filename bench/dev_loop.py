"""The developer loop and the release artefacts: how long `scripts/dev` takes before real work starts,
and the wheel's tag and size.

    python bench/dev_loop.py                    # no-change setup / test start / demo start, C++ edit rebuild
    python bench/dev_loop.py --wheel            # also `scripts/dev wheel` (a full compile): tag and size
    python bench/dev_loop.py --baseline main    # also the old set-up (pip install .[test]) of a git ref

Every figure is the median of --repeat runs (default 3) in fresh processes; the machine may be shared,
so the baseline, when asked for, is measured in the same run. Results: bench/results/dev_loop.json, .md.
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import REPO, write_results

DEV = REPO / "scripts" / "dev"
EDITED = REPO / "cpp" / "skinlod" / "closest_point.cc"


def seconds(cmd: list[str], cwd: Path = REPO, until_line: str | None = None) -> float:
    """Wall time of ``cmd``, or until its stdout prints a line starting with ``until_line`` (then it is
    stopped); a failing command stops the benchmark."""
    start = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if until_line is not None:
        for line in proc.stdout:
            if line.startswith(until_line):
                elapsed = time.perf_counter() - start
                proc.kill()
                proc.wait()
                return elapsed
    out, err = proc.communicate()
    if proc.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed ({proc.returncode}): {err[-2000:]}")
    if until_line is not None:
        sys.exit(f"{' '.join(cmd)} never printed a line starting with {until_line!r}")
    return time.perf_counter() - start


def median_of(repeat: int, run) -> dict:
    runs = [run() for _ in range(repeat)]
    return {"median_s": round(statistics.median(runs), 2), "runs_s": [round(r, 2) for r in runs]}


def demo_start() -> float:
    with tempfile.TemporaryDirectory(prefix="skinlod-demo-") as out:
        return seconds(["bash", str(DEV), "demo", "-o", out], until_line="built ")


def loop_figures(repeat: int) -> dict:
    seconds(["bash", str(DEV), "setup"])  # whatever the tree is now: built, so the next calls change nothing
    out = {
        "setup_no_change": median_of(repeat, lambda: seconds(["bash", str(DEV), "setup"])),
        # everything `scripts/dev test` does before its first test: set-up check, pytest start, collection
        "test_until_first_test": median_of(repeat, lambda: seconds(["bash", str(DEV), "test", "--collect-only", "-q"])),
        # `scripts/dev demo` until the demo prints its first line (the character is built)
        "demo_until_first_output": median_of(repeat, demo_start),
    }
    original = EDITED.read_bytes()
    try:  # one C++ file edited: the set-up must rebuild (incrementally) before anything runs
        EDITED.write_bytes(original + b"\n// dev_loop.py: an edit that must be rebuilt\n")
        out["setup_after_cpp_edit"] = {"median_s": round(seconds(["bash", str(DEV), "setup"]), 2),
                                       "file": str(EDITED.relative_to(REPO))}
    finally:
        EDITED.write_bytes(original)
        seconds(["bash", str(DEV), "setup"])
    return out


def wheel_figures() -> dict:
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        proc = subprocess.run(["bash", str(DEV), "wheel", out], cwd=REPO, capture_output=True, text=True)
        elapsed = time.perf_counter() - start
        if proc.returncode != 0:
            sys.exit(f"scripts/dev wheel failed: {proc.stderr[-2000:]}")
        wheel = next(Path(out).glob("*manylinux*.whl"))
        sdist = next(Path(out).glob("*.tar.gz"))
        return {"wheel": wheel.name, "tag": wheel.stem.split("-")[-1], "wheel_bytes": wheel.stat().st_size,
                "sdist": sdist.name, "sdist_bytes": sdist.stat().st_size, "build_s": round(elapsed, 1)}


def baseline_figures(ref: str) -> dict:
    """The set-up before this change: `pip install .[test]` (isolated build) on an unchanged tree."""
    with tempfile.TemporaryDirectory() as work:
        tree, venv = Path(work) / "tree", Path(work) / "venv"
        tree.mkdir()
        archive = subprocess.run(["git", "-C", str(REPO), "archive", ref], capture_output=True, check=True)
        subprocess.run(["tar", "-x", "-C", str(tree)], input=archive.stdout, check=True)
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        install = [str(venv / "bin" / "python"), "-m", "pip", "install", "-q", "--disable-pip-version-check", ".[test]"]
        first = seconds(install, cwd=tree)
        again = seconds(install, cwd=tree)
        return {"ref": ref, "first_install_s": round(first, 1), "setup_no_change_s": round(again, 1)}


def markdown(results: dict) -> str:
    loop = results["loop"]
    lines = ["# The developer loop (`bench/dev_loop.py`)", "",
             f"Medians of {results['repeat']} runs; the machine was shared with other jobs.", "",
             "| what | seconds |", "|---|---:|"]
    names = {"setup_no_change": "`scripts/dev setup`, unchanged tree",
             "test_until_first_test": "`scripts/dev test` until its first test (set-up check + collection)",
             "demo_until_first_output": "`scripts/dev demo` until its first line",
             "setup_after_cpp_edit": "`scripts/dev setup` after editing one C++ file (incremental rebuild)"}
    lines += [f"| {names[k]} | {v['median_s']} |" for k, v in loop.items()]
    if "baseline" in results:
        b = results["baseline"]
        lines += [f"| before (`pip install .[test]` of {b['ref']}), unchanged tree | {b['setup_no_change_s']} |"]
    if "wheel" in results:
        w = results["wheel"]
        lines += ["", f"`scripts/dev wheel`: {w['wheel']} ({w['wheel_bytes']:,} bytes, tag `{w['tag']}`), "
                      f"{w['sdist']} ({w['sdist_bytes']:,} bytes), {w['build_s']} s including the compile."]
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--wheel", action="store_true", help="also build the wheel (a full compile)")
    parser.add_argument("--baseline", metavar="REF", help="also time the old set-up of this git ref")
    parser.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "dev_loop.json")
    args = parser.parse_args()
    results: dict = {"repeat": args.repeat, "loop": loop_figures(args.repeat)}
    if args.baseline:
        results["baseline"] = baseline_figures(args.baseline)
    if args.wheel:
        results["wheel"] = wheel_figures()
    print(markdown(results))
    write_results(args.out, results, markdown)


if __name__ == "__main__":
    main()

"""skinlod batch over a generated library of >= 60 assets (bench/batch_corpus.py, in a temporary folder):
throughput with --jobs 1, --jobs 2 and --ray (a local 2-CPU Ray on 127.0.0.1), peak memory per worker,
the second run skipping everything, a run killed at a random moment then resumed (byte-identical to
an uninterrupted run), the outputs checked (levels within 2 % of their budgets, the Khronos validator on
the originals' outputs), --targets within 2 %, --max-error levels under E on held-out poses.

    python bench/batch.py [--copies 4] [--quick] [--out bench/results/batch.json]

The machine may be shared: the three throughput runs are measured in the same session, one after the
other, and the report says so.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from batch_corpus import make_corpus
from common import DATA, REPO, write_results

from skinlod.io.validator import validate

os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
SKINLOD = [sys.executable, "-m", "skinlod.cli", "batch"]


def _batch(corpus: Path, out: Path, *extra: str) -> tuple[float, int]:
    seconds, code, _ = _batch_output(corpus, out, *extra)
    return seconds, code


def _batch_output(corpus: Path, out: Path, *extra: str) -> tuple[float, int, str]:
    start = time.perf_counter()
    done = subprocess.run([*SKINLOD, str(corpus), "-o", str(out), "-q", *extra], capture_output=True, text=True)
    return time.perf_counter() - start, done.returncode, done.stdout.splitlines()[0] if done.stdout else done.stderr


def _records(out: Path) -> dict[str, dict]:
    return {r["asset"]: r for r in json.loads((out / "manifest.json").read_text())["assets"]}


def _outputs(out: Path) -> dict[str, bytes]:
    return {p.relative_to(out).as_posix(): p.read_bytes() for p in sorted(out.rglob("*.glb"))}


def _throughput(name: str, seconds: float, records: dict[str, dict]) -> dict:
    peaks: dict[int, float] = {}
    for r in records.values():
        if r.get("worker") is not None:
            peaks[r["worker"]] = max(peaks.get(r["worker"], 0.0), r.get("peak_memory_mb") or 0.0)
    return {"backend": name, "seconds": round(seconds, 2), "assets": len(records),
            "assets_per_minute": round(60.0 * len(records) / seconds, 2), "workers": len(peaks),
            "peak_memory_per_worker_mb": sorted(peaks.values(), reverse=True)}


def _kill_and_resume(corpus: Path, out: Path, duration: float, seed: int) -> dict:
    delay = random.Random(seed).uniform(0.1, 0.9) * duration
    process = subprocess.Popen([*SKINLOD, str(corpus), "-o", str(out), "-q"], stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL, start_new_session=True)
    time.sleep(delay)
    os.killpg(process.pid, signal.SIGKILL)  # the batch and its workers, mid-write or not
    process.wait()
    done_before = len(_records(out)) if (out / "manifest.json").exists() else 0
    seconds, code = _batch(corpus, out)
    leftovers = [p.name for p in out.rglob("*") if p.name.endswith(".tmp") or ".skinlod-staging" in p.parts]
    return {"killed_after_s": round(delay, 2), "assets_done_before_kill": done_before,
            "resume_seconds": round(seconds, 2), "resume_exit_code": code, "leftover_partial_files": leftovers}


def _stalled(record: dict, level: int) -> bool:
    """The pipeline's own note that a level could not get lower (closed parts, seam rules)."""
    return any(note.startswith(f"level {level}: ") and "could not remove more" in note for note in record["notes"])


def _check_levels(records: dict[str, dict], budgets) -> dict:
    """Levels within 2 % of their budget; the misses the pipeline reported as stalls; the others."""
    within, stalls, misses = 0, [], []
    for name, r in records.items():
        if r["status"] != "ok":
            continue
        levels = [lv["triangles"] for lv in r["levels"]]
        for i, got in enumerate(levels[1:], 1):
            want = budgets(levels[0], i)
            miss = 100.0 * (got - want) / want
            if abs(got - want) <= max(2, 0.02 * want):
                within += 1
            elif _stalled(r, i):
                stalls.append(f"{name} level {i}: {got} for {want:.0f} ({miss:+.1f} %)")
            else:
                misses.append(f"{name} level {i}: {got} for {want:.0f} ({miss:+.1f} %)")
    return {"within_2_percent": within, "stalled": stalls, "missed": misses}


def _validate(out: Path, records: dict[str, dict]) -> dict:
    errors, files = 0, 0
    for name, r in records.items():
        if r["status"] == "ok" and name.startswith("original/"):
            for output in r["outputs"]:
                errors += validate(out / output)["errors"]
                files += 1
    return {"files": files, "errors": errors}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--copies", type=int, default=4, help="renamed copies of each shared file (default 4)")
    parser.add_argument("--quick", action="store_true", help="small files only (fewer than 60 assets)")
    parser.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "batch.json")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="skinlod-batch-bench-"))
    try:
        corpus = work / "corpus"
        names = make_corpus(DATA, corpus, copies=args.copies, larger=not args.quick)
        total = len(names["good"]) + len(names["broken"])
        print(f"corpus: {total} assets ({len(names['broken'])} broken) in {corpus}", flush=True)
        results: dict = {"corpus": {"assets": total, "broken": len(names["broken"]), "copies": args.copies},
                         "machine": f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} when the runs started"}
        runs = {}
        for label, extra in (("jobs1", ["--jobs", "1"]), ("jobs2", ["--jobs", "2"]), ("ray2", ["--ray", "--jobs", "2"])):
            seconds, code = _batch(corpus, work / label, *extra)
            records = _records(work / label)
            runs[label] = _throughput(label, seconds, records)
            runs[label]["exit_code"] = code
            print(runs[label], flush=True)
        runs["speedup_jobs2_over_jobs1"] = round(runs["jobs1"]["seconds"] / runs["jobs2"]["seconds"], 3)
        runs["speedup_ray2_over_jobs1"] = round(runs["jobs1"]["seconds"] / runs["ray2"]["seconds"], 3)
        results["throughput"] = runs
        reference = _records(work / "jobs1")
        failed = sorted(k for k, r in reference.items() if r["status"] != "ok")
        results["correctness"] = {
            "failed": failed, "failed_are_the_broken_ones": failed == sorted(names["broken"]),
            "levels": _check_levels(reference, lambda total, i: [0.5, 0.25, 0.1, 0.05][i - 1] * total),
            "validator_on_originals": _validate(work / "jobs1", reference),
            "jobs2_identical_to_jobs1": _outputs(work / "jobs2") == _outputs(work / "jobs1"),
            "ray_identical_to_jobs1": _outputs(work / "ray2") == _outputs(work / "jobs1"),
        }
        seconds, code, summary = _batch_output(corpus, work / "jobs2", "--jobs", "2")
        results["second_run"] = {"seconds": round(seconds, 2), "exit_code": code, "summary": summary}
        kill = _kill_and_resume(corpus, work / "killed", runs["jobs1"]["seconds"], seed=13)
        kill["identical_to_uninterrupted"] = _outputs(work / "killed") == _outputs(work / "jobs1")
        results["kill_and_resume"] = kill
        print(results["second_run"], kill, flush=True)
        # --targets and --max-error on the shared files themselves.
        originals = corpus / "original"
        _batch(originals, work / "targets", "--targets", "2000,800,300", "--jobs", "2")
        results["targets"] = _check_levels(_records(work / "targets"),
                                           lambda total, i: min([2000, 800, 300][i - 1], total))
        bound = 0.5
        _batch(originals, work / "max_error", "--max-error", str(bound), "--evaluate", "--jobs", "2",
               "--ratios", "0.25,0.1,0.05")
        worst = {name: max(lv.get("held_out_rms_percent", 0.0) for lv in r["levels"])
                 for name, r in _records(work / "max_error").items() if r["status"] == "ok"}
        results["max_error"] = {"bound_percent": bound, "worst_held_out_percent": worst,
                                "all_under": all(v <= bound for v in worst.values())}
        print(results["targets"], results["max_error"], flush=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    write_results(args.out, results, _markdown)
    return 0


def _markdown(results: dict) -> str:
    t = results["throughput"]
    lines = [f"# skinlod batch ({results['corpus']['assets']} assets, {results['corpus']['broken']} broken)", "",
             f"Machine: {results['machine']}.", "",
             "| backend | seconds | assets/min | workers | peak memory per worker (MB) |", "|---|---:|---:|---:|---|"]
    for key in ("jobs1", "jobs2", "ray2"):
        r = t[key]
        lines.append(f"| {key} | {r['seconds']} | {r['assets_per_minute']} | {r['workers']} | "
                     f"{', '.join(str(m) for m in r['peak_memory_per_worker_mb'])} |")
    lines += ["", f"Speed-up --jobs 2 / --jobs 1: {t['speedup_jobs2_over_jobs1']}x; --ray (2 CPUs) / --jobs 1: "
              f"{t['speedup_ray2_over_jobs1']}x.", "", "```", json.dumps({k: v for k, v in results.items()
                                                                              if k not in ("throughput",)}, indent=1),
              "```", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())

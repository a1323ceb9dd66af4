"""The FBX path run many times, as a user runs it (the ``skinlod`` entry), under a parallel CPU load and
with the output and TMPDIR on a nearly full filesystem: counts of exit codes and of deaths by a signal.

    python bench/fbx_signals.py                                  # 300 simplify runs under load + disk phases
    python bench/fbx_signals.py --runs 300 --streams 3 --load 1 --out bench/results/fbx_signals.json

The FBX is made from khronos/Fox.glb by Blender (tests/blender_driver.py make-fbx). Each run is
``skinlod simplify Fox.fbx -o out/Fox_25.fbx --ratio 0.25`` (the issue's command); a death by a signal
shows as the entry's one line ``died of SIG...`` and exit 1 (:mod:`skinlod._entry`), or as a negative
return code if the entry itself died. The load is ``--load`` busy Python processes for the whole run.
The full-disk phases (root only: a tmpfs mounted for the phase) put TMPDIR, then the output, on a
filesystem with ``--free-kb`` left. Exit 1 when any run died of a signal or broke the exit-code table.
"""
from __future__ import annotations

import argparse
import collections
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from common import DATA, REPO, write_results

BURN = "import time\nend = time.monotonic() + float(__import__('sys').argv[1])\nwhile time.monotonic() < end:\n    sum(i * i for i in range(10000))\n"


def _skinlod() -> list[str]:
    """The ``skinlod`` command's entry (:mod:`skinlod._entry`, what the console script runs)."""
    return [sys.executable, "-m", "skinlod"]


def make_fbx(folder: Path) -> Path:
    fbx = folder / "Fox.fbx"
    env = {**os.environ, "BLENDER_USER_RESOURCES": str(folder / "blender_user")}
    subprocess.run([sys.executable, str(REPO / "tests" / "blender_driver.py"), "make-fbx", str(DATA / "khronos/Fox.glb"),
                    str(fbx)], check=True, env=env, capture_output=True)
    return fbx


def run_once(argv: list[str], env: dict) -> dict:
    started = time.monotonic()
    done = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=600)
    errors = [line for line in done.stderr.splitlines() if line.startswith("skinlod")]
    return {"code": done.returncode, "seconds": time.monotonic() - started,
            "signal": done.returncode < 0 or any("died of SIG" in line for line in errors),
            "one_line": done.returncode == 0 or len(errors) == 1, "error": errors[-1] if errors else ""}


def phase(name: str, argv_of, runs: int, env: dict, out: Path, streams: int = 1) -> dict:
    """``runs`` runs in ``streams`` parallel streams (each the others' CPU load), each in its own folder."""
    rows, lock = [], threading.Lock()

    def stream(number: int, count: int) -> None:
        folder = out.with_name(f"{out.name}{number}")
        for _ in range(count):
            shutil.rmtree(folder, ignore_errors=True)
            folder.mkdir(parents=True)
            row = run_once(argv_of(folder), env)
            with lock:
                rows.append(row)
                if len(rows) % 25 == 0 or len(rows) == runs:
                    codes = collections.Counter(r["code"] for r in rows)
                    print(f"{name}: {len(rows)}/{runs} runs, exit codes {dict(codes)}, signals "
                          f"{sum(r['signal'] for r in rows)}", flush=True)

    threads = [threading.Thread(target=stream, args=(i, runs // streams + (i < runs % streams)))
               for i in range(streams)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    codes = collections.Counter(r["code"] for r in rows)
    return {"runs": len(rows), "streams": streams, "exit_codes": {str(k): v for k, v in sorted(codes.items())},
            "signals": sum(r["signal"] for r in rows), "not_one_line": sum(not r["one_line"] for r in rows),
            "errors": sorted({r["error"] for r in rows if r["error"]})[:10],
            "seconds_median": sorted(r["seconds"] for r in rows)[len(rows) // 2] if rows else 0.0}


def _tmpfs(path: Path, size_kb: int, free_kb: int) -> bool:
    """A tmpfs of ``size_kb`` at ``path`` filled up to ``free_kb`` free (root only)."""
    if os.geteuid() != 0:
        return False
    path.mkdir(parents=True, exist_ok=True)
    if subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size_kb}k", "tmpfs", str(path)]).returncode != 0:
        return False
    filler = path / "filler"
    with open(filler, "wb") as handle:
        handle.write(b"\0" * ((size_kb - free_kb) * 1024))
    return True


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=300, help="simplify runs under the CPU load (default 300)")
    parser.add_argument("--lod-runs", type=int, default=20, help="lod runs under the CPU load (default 20)")
    parser.add_argument("--disk-runs", type=int, default=10, help="runs per full-disk phase (default 10)")
    parser.add_argument("--load", type=int, default=1, help="busy processes beside the runs (default 1)")
    parser.add_argument("--streams", type=int, default=1, help="simplify runs in this many parallel streams, each "
                        "the others' CPU load too (default 1)")
    parser.add_argument("--free-kb", type=int, default=64, help="free space left on the full filesystem")
    parser.add_argument("--out", type=str, help="write the counts as JSON (and .md) here")
    args = parser.parse_args()
    entry = _skinlod()
    results = {"command": " ".join(entry) + " simplify Fox.fbx -o OUT/Fox_25.fbx --ratio 0.25",
               "load_processes": args.load, "machine_load_at_start": os.getloadavg()[0]}
    with tempfile.TemporaryDirectory(prefix="skinlod-fbx-signals-") as scratch:
        scratch = Path(scratch)
        fbx = make_fbx(scratch)
        env = {**os.environ, "BLENDER_USER_RESOURCES": str(scratch / "blender_user")}
        simplify = lambda out: [*entry, "simplify", str(fbx), "-o", str(out / "Fox_25.fbx"), "--ratio", "0.25"]  # noqa: E731
        lod = lambda out: [*entry, "lod", str(fbx), "-o", str(out / "Fox.fbx"), "--ratios", "0.5,0.25"]  # noqa: E731
        burners = [subprocess.Popen([sys.executable, "-c", BURN, "36000"]) for _ in range(args.load)]
        try:
            results["simplify under load"] = phase("simplify under load", simplify, args.runs, env, scratch / "out",
                                                   streams=args.streams)
            results["lod under load"] = phase("lod under load", lod, args.lod_runs, env, scratch / "out")
            full = scratch / "full"
            if args.disk_runs and _tmpfs(full, 4096, args.free_kb):
                try:
                    results["TMPDIR nearly full"] = phase("TMPDIR nearly full", simplify, args.disk_runs,
                                                          {**env, "TMPDIR": str(full)}, scratch / "out")
                    results["output nearly full"] = phase("output nearly full", simplify, args.disk_runs, env,
                                                          full / "out")
                    results["output nearly full"]["leftover_files"] = sorted(
                        p.name for p in (full / "out").iterdir()) if (full / "out").exists() else []
                finally:
                    subprocess.run(["umount", str(full)])
            else:
                results["full disk"] = "skipped (needs root to mount a tmpfs)"
        finally:
            for burner in burners:
                burner.kill()
                burner.wait()
    failed = sum(v["signals"] + v["not_one_line"] + sum(n for c, n in v["exit_codes"].items() if c not in ("0", "1"))
                 for v in results.values() if isinstance(v, dict))
    print(f"signals or broken exit codes: {failed}")
    if args.out:
        write_results(Path(args.out), results, _markdown)
    return 1 if failed else 0


def _markdown(results: dict) -> str:
    lines = ["# FBX path under load and with a full disk (bench/fbx_signals.py)", "",
             f"Command: `{results['command']}`, beside {results['load_processes']} busy process(es) and the other "
             "streams of runs.", "",
             "| phase | runs | exit codes | signals | not one line | median s | errors |", "|---|---:|---|---:|---:|---:|---|"]
    for name, value in results.items():
        if isinstance(value, dict):
            lines.append(f"| {name} | {value['runs']} | {value['exit_codes']} | {value['signals']} | "
                         f"{value['not_one_line']} | {value['seconds_median']:.1f} | {'; '.join(value['errors'])[:300]} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())

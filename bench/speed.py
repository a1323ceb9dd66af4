"""Speed and memory of the skinned decimater, against OpenMesh's stock decimater and gltfpack.

    python bench/speed.py                 # the full suite (about 10 minutes on 2 cores)
    python bench/speed.py --quick         # main case only, one repeat
    python bench/speed.py --out bench/results/speed.json

Every measurement runs in a fresh worker process so that its peak memory (ru_maxrss) is its own.
The machines are noisy: each case is repeated (--repeat, default 3) and the median is reported, and
the skinned run is reported as a ratio to the stock DecimaterT + ModQuadricT run on the same rest
mesh to the same triangle count, measured in the same session.

Cases
  main     MakeHuman subdiv2 (428k triangles, 163 bones, up to 12 influences) -> 10,000 triangles,
           16 seeded random poses, 4 influences: skinlod, static-optimal, stock, gltfpack
  poses    MakeHuman subdiv1 (107k) -> 10,000 triangles with 1, 4, 16, 64 poses
  size     MakeHuman base / subdiv1 / subdiv2 -> 10 % with 16 poses, skinlod and stock
  cap      MakeHuman subdiv1 -> 10,000 with 16 poses and 1, 2, 4, 8 influences or none
  host     MakeHuman base -> 10 %: the same modules in OpenMesh's DecimaterT vs skinlod's EdgeDecimaterT
           (time and held-out error)
  attributes  MakeHuman subdiv1 -> 10,000 with 16 poses: attribute-blind, wedge tracking (corner groups),
           and 2 UV channels in the cost (planar-projected UVs; the file has none)
  command  the whole `skinlod simplify FILE -o OUT --ratio 0.1 -q` (defaults) on CesiumMan and MakeHuman
           subdiv2: wall seconds and peak memory of the process; with --baseline-src DIR also the same
           command from another version's python/ folder (e.g. `git archive main python`, the built
           _core copied in), runs alternating, medians compared (not in the default --cases)
  lod      the whole `skinlod lod subdiv2 --ratios 0.5,0.25,0.1` as a user runs it (a fresh process):
           wall time, peak memory, and its read / decimate / write stages from --timings-json; beside it,
           alternating, the same command with --no-refit (the cost of the levels' refit: issue 28's
           targets, at most +25 % time and +30 % peak memory)

With --baseline-src DIR the main case also runs skinlod (16 poses) from DIR's package and the lod and
command cases run DIR's CLI too, alternating with the current one: the same run as the baseline.

The cases run replace their entries in --out; the others are kept.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

from common import DATA, REPO, write_results

MAKEHUMAN = {
    "base": DATA / "makehuman" / "MakeHuman_default_body.glb",
    "subdiv1": DATA / "makehuman" / "derived" / "MakeHuman_default_body_subdiv1.glb",
    "subdiv2": DATA / "makehuman" / "derived" / "MakeHuman_default_body_subdiv2.glb",
}
GLTFPACK = REPO / "tools" / "node_modules" / "gltfpack" / "cli.js"


def worker(job: dict) -> dict:
    """One measurement in this (fresh) process."""
    import numpy as np

    from skinlod import _core, simplify
    from skinlod.io import read_gltf
    from skinlod.poses import random_poses

    t0 = time.perf_counter()
    asset = read_gltf(job["file"])
    mesh = asset.meshes[0]
    out = {"read_s": time.perf_counter() - t0, "input_triangles": int(len(mesh.faces))}
    target = job["target"] if job["target"] > 1 else int(round(job["target"] * len(mesh.faces)))
    out["target"] = target
    rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    if job["kind"] == "stock":
        t0 = time.perf_counter()
        r = _core.stock_decimate(mesh.vertices, mesh.faces, target)
        out["seconds"] = time.perf_counter() - t0
        out["collapses"] = int(r["collapses"])
        out["triangles"] = int(len(r["faces"]))
    else:
        poses = random_poses(asset, mesh.skin_index, job["poses"], max_angle_deg=45.0, seed=0).matrices
        extra = {}
        if job.get("attributes", "none") != "none":  # seam tracking, and planar-projected UVs in the cost
            extra["corner_groups"] = np.zeros_like(mesh.faces)
            if job["attributes"] == "uv":
                lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
                extra["corner_attributes"] = ((mesh.vertices[:, :2] - lo[:2]) / (hi[:2] - lo[:2]))[mesh.faces]
                extra["attribute_weights"] = 0.1
        t0 = time.perf_counter()
        r = simplify(mesh.vertices, mesh.faces, mesh.joints, mesh.weights, poses, target_faces=target,
                     method=job["kind"], max_influences=job.get("cap", 4), host=job.get("host", "edge"), **extra)
        out["seconds"] = time.perf_counter() - t0
        out["collapses"] = int(r.stats["collapses"])
        out["solves"] = int(r.stats["solves"])
        out["seconds_setup"] = float(r.stats["seconds_setup"])
        out["triangles"] = int(len(r.faces))
        if job.get("held_out"):
            from skinlod.evaluate import pose_errors

            held = random_poses(asset, mesh.skin_index, 16, max_angle_deg=45.0, seed=1).matrices
            out["held_out_rms_percent"] = float(pose_errors(mesh, r, held, samples_per_pose=5000).mean_rms)
    out["collapses_per_second"] = out["collapses"] / out["seconds"]
    out["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    out["rss_after_read_mb"] = rss_before / 1024.0
    del np
    return out


def python_code(source: str | None, code: str) -> list[str]:
    """argv of a fresh interpreter running ``code``: this one's skinlod, or the package in ``source``
    (a folder holding ``skinlod/`` with its built ``_core``). With a source, ``-S`` keeps site's
    path hooks (the editable install's finder, which would win over sys.path) out, and the
    environment's packages are put back behind the source; the code checks which skinlod it got."""
    if source is None:
        return [sys.executable, "-c", code]
    purelib = sysconfig.get_paths()["purelib"]
    prelude = (f"import sys; sys.path[:0] = [{source!r}, {purelib!r}]; import skinlod; "
               f"assert skinlod.__file__.startswith({source!r}), skinlod.__file__; ")
    return [sys.executable, "-S", "-c", prelude + code]


CLI = "import sys; from skinlod.cli import main; sys.argv[0] = 'skinlod'; sys.exit(main())"


def run_worker(job: dict, source: str | None = None) -> dict:
    here = str(Path(__file__).resolve().parent)
    code = f"import runpy, sys; sys.path.insert(0, {here!r}); sys.argv = [{__file__!r}, '--worker', {json.dumps(job)!r}]; " \
           f"runpy.run_path({__file__!r}, run_name='__main__')"
    proc = subprocess.run(python_code(source, code), capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"worker failed for {job}:\n{proc.stderr}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def run_gltfpack(file: Path, ratio: float) -> dict:
    """gltfpack -si R (what game developers use today), timed as a whole command."""
    node = shutil.which("node")
    if node is None or not GLTFPACK.exists():
        return {"skipped": "node or tools/node_modules/gltfpack missing (scripts/dev setup installs it)"}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out.glb"
        t0 = time.perf_counter()
        proc = subprocess.run([node, str(GLTFPACK), "-i", str(file), "-o", str(out), "-si", f"{ratio:.6f}", "-noq"],
                              capture_output=True, text=True)
        seconds = time.perf_counter() - t0
        if proc.returncode != 0:
            return {"error": proc.stderr.strip()[-400:]}
        return {"seconds": seconds, "bytes": out.stat().st_size}


def run_command(file: Path, source: str | None) -> dict:
    """``skinlod simplify`` with its defaults in a fresh process (from ``source``'s package if given)."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        proc = subprocess.Popen(python_code(source, CLI) + ["simplify", str(file), "-o", str(Path(tmp) / "out.glb"),
                                                           "--ratio", "0.1", "-q"], stderr=subprocess.PIPE)
        _, status, usage = os.wait4(proc.pid, 0)
        seconds = time.perf_counter() - t0
        if status != 0:
            raise RuntimeError(f"skinlod simplify {file} failed: {proc.stderr.read().decode()[-400:]}")
        return {"seconds": seconds, "peak_rss_mb": usage.ru_maxrss / 1024.0}


COMMAND_FILES = {"CesiumMan": DATA / "khronos" / "CesiumMan.glb", "subdiv2": MAKEHUMAN["subdiv2"]}


def command_case(repeat: int, baseline: str | None, names: list[str]) -> dict:
    out = {}
    for name, file in ((n, COMMAND_FILES[n]) for n in names):
        runs = {"current": [], **({"baseline": []} if baseline else {})}
        for _ in range(repeat):  # alternating, so that the machine's load hits both alike
            runs["current"].append(run_command(file, None))
            if baseline:
                runs["baseline"].append(run_command(file, baseline))
        entry = {kind: {"seconds": statistics.median(r["seconds"] for r in rs),
                        "peak_rss_mb": statistics.median(r["peak_rss_mb"] for r in rs),
                        "runs_seconds": [round(r["seconds"], 3) for r in rs]} for kind, rs in runs.items()}
        if baseline:
            entry["seconds_ratio"] = entry["current"]["seconds"] / entry["baseline"]["seconds"]
            entry["memory_ratio"] = entry["current"]["peak_rss_mb"] / entry["baseline"]["peak_rss_mb"]
        out[name] = entry
        print(f"command {name}: " + "; ".join(f"{k} {v['seconds']:.2f} s {v['peak_rss_mb']:.0f} MB"
                                             for k, v in entry.items() if isinstance(v, dict))
              + (f"; current / baseline {entry['seconds_ratio']:.3f}x time, {entry['memory_ratio']:.3f}x memory"
                 if baseline else ""), flush=True)
    return out


def run_lod_command(file: Path, ratios: str, source: str | None = None, extra: tuple[str, ...] = ()) -> dict:
    """`skinlod lod FILE --ratios R [EXTRA]` in a fresh interpreter (this one's skinlod, or ``source``'s),
    timed as a whole, with its stages and the process's peak memory."""
    with tempfile.TemporaryDirectory() as tmp:
        timings = Path(tmp) / "timings.json"
        t0 = time.perf_counter()
        proc = subprocess.Popen(python_code(source, CLI) + ["lod", str(file), "-o", str(Path(tmp) / "out.glb"),
                                                           "--ratios", ratios, "-q", "--timings-json", str(timings),
                                                           *extra],
                                stderr=subprocess.PIPE)
        _, status, usage = os.wait4(proc.pid, 0)
        seconds = time.perf_counter() - t0
        if status != 0:
            raise RuntimeError(f"skinlod lod failed: {proc.stderr.read().decode()[-400:]}")
        written = json.loads(timings.read_text())
    return {"seconds": seconds, "cpu_seconds": usage.ru_utime + usage.ru_stime, "peak_rss_mb": usage.ru_maxrss / 1024.0,
            "stages": {k: float(v) for k, v in written["seconds"].items()},
            "refit_seconds": float(written.get("refit_seconds", 0.0))}


def lod_summary(runs: list[dict], ratios: str) -> dict:
    stage_names = sorted({k for r in runs for k in r["stages"]})
    return {"ratios": ratios, "seconds": statistics.median(r["seconds"] for r in runs),
            "cpu_seconds": statistics.median(r.get("cpu_seconds", 0.0) for r in runs),
            "refit_seconds": statistics.median(r.get("refit_seconds", 0.0) for r in runs),
            "peak_rss_mb": statistics.median(r["peak_rss_mb"] for r in runs),
            "runs_seconds": [round(r["seconds"], 3) for r in runs],
            "stages": {k: statistics.median(r["stages"].get(k, 0.0) for r in runs) for k in stage_names},
            "read_plus_write": statistics.median(r["stages"].get("read", 0.0) + r["stages"].get("write", 0.0)
                                                 for r in runs)}


def median_of(job: dict, repeat: int, source: str | None = None) -> dict:
    runs = [run_worker(job, source) for _ in range(repeat)]
    med = dict(runs[0])
    for key in ("seconds", "collapses_per_second", "peak_rss_mb", "read_s", "seconds_setup"):
        if key in med:
            med[key] = statistics.median(r[key] for r in runs)
    med["runs_seconds"] = [round(r["seconds"], 3) for r in runs]
    med["job"] = job
    return med


def fmt(r: dict) -> str:
    return (f"{r['seconds']:7.2f} s  {r['collapses_per_second']:9.0f} collapses/s  peak {r['peak_rss_mb']:6.0f} MB"
            f"  -> {r['triangles']} triangles")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--quick", action="store_true", help="main case only, one repeat")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--cases", default="main,poses,size,cap,host,attributes,lod")
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "speed.json")
    ap.add_argument("--baseline-src", help="main, lod and command cases: also run skinlod from this folder's package "
                                           "(a folder holding skinlod/ with its built _core, e.g. `git archive "
                                           "OLD python | tar -x` plus the old build's _core*.so), alternating")
    ap.add_argument("--command-files", default="CesiumMan,subdiv2", help="command case: which files")
    args = ap.parse_args()
    if args.worker:
        print(json.dumps(worker(json.loads(args.worker))))
        return 0
    missing = [str(p) for p in MAKEHUMAN.values() if not p.exists()]
    if missing:
        print(f"speed.py: data not found: {', '.join(missing)} (set SKINLOD_DATA)", file=sys.stderr)
        return 2
    repeat = 1 if args.quick else args.repeat
    cases = ["main"] if args.quick else args.cases.split(",")
    results: dict = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                                 "platform": platform.platform()}, "repeat": repeat}

    if "main" in cases:
        f = str(MAKEHUMAN["subdiv2"])
        main_case = {}
        for kind in ("stock", "skinlod", "static-optimal"):
            main_case[kind] = median_of({"file": f, "kind": kind, "target": 10000, "poses": 16}, repeat)
            print(f"main {kind:15s} {fmt(main_case[kind])}", flush=True)
        if args.baseline_src:
            main_case["baseline"] = median_of({"file": f, "kind": "skinlod", "target": 10000, "poses": 16}, repeat,
                                              args.baseline_src)
            print(f"main {'baseline':15s} {fmt(main_case['baseline'])}", flush=True)
        stock = main_case["stock"]["seconds"]
        main_case["skinlod_over_stock"] = main_case["skinlod"]["seconds"] / stock
        if args.baseline_src:
            main_case["baseline_over_stock"] = main_case["baseline"]["seconds"] / stock
        main_case["static_over_stock"] = main_case["static-optimal"]["seconds"] / stock
        ratio = 10000 / main_case["stock"]["input_triangles"]
        main_case["gltfpack"] = run_gltfpack(MAKEHUMAN["subdiv2"], ratio)
        print(f"main skinlod / stock = {main_case['skinlod_over_stock']:.2f}x (target <= 5), "
              f"static / stock = {main_case['static_over_stock']:.2f}x (target <= 1), "
              f"gltfpack {main_case['gltfpack']}", flush=True)
        results["main"] = main_case

    if "poses" in cases:
        f = str(MAKEHUMAN["subdiv1"])
        sweep = {}
        for p in (1, 4, 16, 64):
            sweep[p] = median_of({"file": f, "kind": "skinlod", "target": 10000, "poses": p}, repeat)
            print(f"poses {p:3d}   {fmt(sweep[p])}", flush=True)
        sweep["stock"] = median_of({"file": f, "kind": "stock", "target": 10000, "poses": 1}, repeat)
        print(f"poses stock {fmt(sweep['stock'])}", flush=True)
        results["poses"] = sweep

    if "size" in cases:
        sizes = {}
        for name, path in MAKEHUMAN.items():
            sizes[name] = {kind: median_of({"file": str(path), "kind": kind, "target": 0.1, "poses": 16}, repeat)
                           for kind in ("skinlod", "stock")}
            s = sizes[name]
            print(f"size {name:8s} skinlod {fmt(s['skinlod'])} | stock {s['stock']['seconds']:.2f} s "
                  f"| ratio {s['skinlod']['seconds'] / s['stock']['seconds']:.2f}x", flush=True)
        results["size"] = sizes

    if "cap" in cases:
        f = str(MAKEHUMAN["subdiv1"])
        caps = {}
        for cap in (1, 2, 4, 8, None):
            caps[str(cap)] = median_of({"file": f, "kind": "skinlod", "target": 10000, "poses": 16, "cap": cap}, repeat)
            print(f"cap {str(cap):5s} {fmt(caps[str(cap)])}", flush=True)
        results["cap"] = caps

    if "attributes" in cases:
        # What wedge tracking (corner groups) and an attribute cost (2 UV channels) add.
        f = str(MAKEHUMAN["subdiv1"])
        modes = {}
        for mode in ("none", "groups", "uv"):
            modes[mode] = median_of({"file": f, "kind": "skinlod", "target": 10000, "poses": 16, "attributes": mode},
                                    repeat)
            print(f"attributes {mode:6s} {fmt(modes[mode])}", flush=True)
        results["attributes"] = modes

    if "host" in cases:
        # The same modules hosted by OpenMesh's DecimaterT (halfedge-collapse host) vs EdgeDecimaterT.
        f = str(MAKEHUMAN["base"])
        hosts = {h: median_of({"file": f, "kind": "skinlod", "target": 0.1, "poses": 16, "host": h,
                               "held_out": True}, repeat) for h in ("edge", "openmesh")}
        for h, r in hosts.items():
            print(f"host {h:9s} {fmt(r)}  held-out RMS {r['held_out_rms_percent']:.4f} %", flush=True)
        results["host"] = hosts

    if "command" in cases:
        results["command"] = command_case(repeat, args.baseline_src, args.command_files.split(","))
    if "lod" in cases:
        ratios = "0.5,0.25,0.1"
        runs: dict[str, list[dict]] = {"current": [], "no_refit": [], **({"baseline": []} if args.baseline_src else {})}
        for _ in range(repeat):  # alternating, so that the machine's load hits all alike
            runs["current"].append(run_lod_command(MAKEHUMAN["subdiv2"], ratios))
            runs["no_refit"].append(run_lod_command(MAKEHUMAN["subdiv2"], ratios, extra=("--no-refit",)))
            if args.baseline_src:
                runs["baseline"].append(run_lod_command(MAKEHUMAN["subdiv2"], ratios, args.baseline_src))
        command = lod_summary(runs["current"], ratios)
        command["no_refit"] = lod_summary(runs["no_refit"], ratios)
        # Paired ratios (run i with refit over run i without), median: the machine's load cancels.
        command["refit_time_ratio"] = statistics.median(a["seconds"] / b["seconds"]
                                                        for a, b in zip(runs["current"], runs["no_refit"]))
        command["refit_memory_ratio"] = statistics.median(a["peak_rss_mb"] / b["peak_rss_mb"]
                                                          for a, b in zip(runs["current"], runs["no_refit"]))
        # CPU seconds of the process (less moved by other work on a shared machine than the wall clock).
        command["refit_cpu_ratio"] = statistics.median(a["cpu_seconds"] / b["cpu_seconds"]
                                                       for a, b in zip(runs["current"], runs["no_refit"]))
        if args.baseline_src:
            command["baseline"] = lod_summary(runs["baseline"], ratios)
        print(f"command skinlod lod subdiv2: refit / --no-refit time {command['refit_time_ratio']:.3f}x (target <= 1.25; "
              f"CPU time {command['refit_cpu_ratio']:.3f}x; the refit {command['refit_seconds']:.2f} s of "
              f"{command['seconds']:.2f} s), peak memory {command['refit_memory_ratio']:.3f}x (target <= 1.30)",
              flush=True)
        for label, c in (("", command), (" (--no-refit)", command["no_refit"]), (" (baseline)", command.get("baseline"))):
            if c is not None:
                print(f"command skinlod lod subdiv2 --ratios {ratios}{label}: {c['seconds']:.2f} s, "
                      f"peak {c['peak_rss_mb']:.0f} MB (stages {', '.join(f'{k} {v:.2f}' for k, v in c['stages'].items())}; "
                      f"read + write {c['read_plus_write']:.2f} s)", flush=True)
        results["lod"] = command

    write_results(args.out, results, keep_others=True, indent=2)  # the cases run replace theirs only
    return 0


if __name__ == "__main__":
    sys.exit(main())

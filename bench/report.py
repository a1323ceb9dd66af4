"""The HTML report (`skinlod view`): its size, the seconds to write it, and the seconds until the page
shows its first animated frame in Debian's headless Chromium (tools/report_browser.mjs).

    python bench/report.py                       # the four files below; bench/results/report.json/.md
    python bench/report.py --files Fox --repeat 1
    python bench/report.py --files subdiv2 --ratios 0.1,0.05   # a 428k-triangle original, drawn decimated

Per file: `skinlod lod FILE --ratios 0.5,0.25,0.1` (defaults otherwise) makes LOD0..3, then
write_report(original, [LOD1, LOD2, LOD3]) writes the page (median seconds of --repeat runs) and the
browser opens it --repeat times (median of the page's own first-frame time, milliseconds since
navigation started, and of the wall time from navigation to that frame). Two screenshots per file are
kept in bench/results/report/: playback and the error colours. The machine may be shared: the
seconds are medians of one run each unless --repeat says otherwise.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

from common import DATA, REPO, write_results

FILES = {"CesiumMan": "khronos/CesiumMan.glb", "Fox": "khronos/Fox.glb",
         "Male_Adult_08": "rocketbox/Male_Adult_08.glb", "RobotExpressive": "threejs/RobotExpressive.glb",
         "subdiv2": "makehuman/derived/MakeHuman_default_body_subdiv2.glb"}
DEFAULT_FILES = "CesiumMan,Fox,Male_Adult_08,RobotExpressive"
DRIVER = REPO / "tools" / "report_browser.mjs"


def markdown(results: dict) -> str:
    lines = ["# skinlod view: the HTML report", "",
             "`python bench/report.py` (levels from `skinlod lod --ratios 0.5,0.25,0.1`, the page shows the original "
             "and LOD1-3; Debian Chromium headless with SwiftShader WebGL; a shared 2-core machine, medians; 'load' is the 1-minute load average when the page was written, 'CPU' the process's CPU seconds over all threads).", "",
             "| file (triangles) | levels | HTML size | three.js / models / errors in it | write (s) | write, CPU (s) | load | first animated frame (s) | wall to first frame (s) | screenshots |",
             "|---|---|---:|---|---:|---:|---:|---:|---:|---|"]
    for name, r in results.items():
        sizes = " / ".join(f"{r['sizes'].get(k, 0) / 1e6:.2f}" for k in ("three.js", "models", "errors"))
        shots = ", ".join(f"`{p}`" for p in r["screenshots"])
        lines.append(f"| {name} ({r['triangles']:,}) | {r['levels']} | {r['html_bytes'] / 1e6:.2f} MB | {sizes} MB | "
                     f"{r['write_seconds']:.2f} | {r['write_cpu_seconds']:.2f} | {r['load_average']:.1f} | {r['first_frame_seconds']:.2f} | {r['wall_first_frame_seconds']:.2f} | {shots} |")
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--files", default=DEFAULT_FILES, help=f"comma-separated names of {', '.join(FILES)}")
    ap.add_argument("--ratios", default="0.5,0.25,0.1")
    ap.add_argument("--repeat", type=int, default=1, help="runs per measure (median)")
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "report.json")
    args = ap.parse_args()
    from skinlod.cli import main as skinlod
    from skinlod.io import read_gltf
    from skinlod.report import write_report

    shots_dir = args.out.parent / "report"
    shots_dir.mkdir(parents=True, exist_ok=True)
    results = {}
    with tempfile.TemporaryDirectory(prefix="bench-report-") as tmp:
        for name in [n for n in args.files.split(",") if n]:
            source = DATA / FILES[name]
            out = Path(tmp) / name
            assert skinlod(["lod", str(source), "-o", str(out / f"{name}.glb"), "--ratios", args.ratios, "-q"]) == 0
            levels = sorted(out.glob(f"{name}_LOD*.glb"))[1:]
            page = Path(tmp) / f"{name}.html"
            write_seconds, write_cpu = [], []
            for _ in range(args.repeat):
                t0, c0 = time.perf_counter(), time.process_time()
                info = write_report(source, levels, page)
                write_seconds.append(time.perf_counter() - t0)
                write_cpu.append(time.process_time() - c0)
            first, wall, result = [], [], {}
            for run in range(args.repeat):
                proc = subprocess.run(["node", str(DRIVER), str(page), str(Path(tmp) / f"shots_{name}_{run}"), "800"],
                                      capture_output=True, text=True, timeout=900)
                if proc.returncode != 0:
                    raise SystemExit(f"{name}: the browser driver failed: {proc.stderr.strip()}")
                result = json.loads(proc.stdout)
                if result.get("driverError") or result.get("loadError") or result["consoleErrors"]:
                    raise SystemExit(f"{name}: the page failed: {result.get('driverError') or result.get('loadError') or result['consoleErrors']}")
                first.append(result["firstFrameMs"] / 1000)
                wall.append(result["wallToFirstFrameMs"] / 1000)
            kept = []
            for shot in ("playing_b", "errors"):
                target = shots_dir / f"{name}_{shot}.png"
                shutil.copyfile(result["screenshots"][shot], target)
                kept.append(str(target.relative_to(REPO)))
            results[name] = {
                "file": FILES[name], "triangles": sum(len(m.faces) for m in read_gltf(source).all_meshes),
                "levels": ", ".join(f"{r.label} {r.triangles:,}" for r in info.rows[1:]),
                "html_bytes": info.bytes, "sizes": info.sizes, "write_seconds": statistics.median(write_seconds),
                "write_cpu_seconds": statistics.median(write_cpu), "load_average": os.getloadavg()[0],
                "first_frame_seconds": statistics.median(first), "wall_first_frame_seconds": statistics.median(wall),
                "notes": info.notes, "screenshots": kept, "repeat": args.repeat,
            }
            print(f"{name}: {info.bytes / 1e6:.2f} MB, write {results[name]['write_seconds']:.2f} s, "
                  f"first frame {results[name]['first_frame_seconds']:.2f} s", flush=True)
    write_results(args.out, results, markdown, keep_others=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

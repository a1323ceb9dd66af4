"""Budgets check (issue 28): a smaller ratio never writes more triangles.

    python bench/budgets.py                          # every .glb of ../shared/data
    python bench/budgets.py --files Knight,character-female-a --ratios 0.25,0.1,0.05,0.02

On every file, the installed console script as a user types it, with no other flag:
``skinlod simplify IN -o OUT --ratio R`` for each ratio (one process each), and the chain
``skinlod lod IN -o OUT --ratios 0.25,0.1,0.05,0.02`` (its LOD1..LOD4). The written files are read back
and their triangles counted: the whole file (every mesh, skinned and rigid, once per node that draws it)
and its skinned meshes alone. Both counts must be non-increasing as the ratio falls, in each series;
a rise is reported with both counts. The budget (ratio x the input's triangles) is shown beside them.

Writes bench/results/budgets.json and .md.
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import DATA, REPO, write_results

RATIOS = [0.25, 0.1, 0.05, 0.02]


def triangles(path: Path) -> tuple[int, int]:
    """(whole file, skinned meshes) triangles drawn by a written file."""
    from skinlod.io import read_gltf

    asset = read_gltf(path)
    skinned = sum(len(m.faces) for m in asset.meshes)
    return skinned + sum(len(m.faces) * len(m.node_indices) for m in asset.rigid_meshes), skinned


def rises(counts: list[tuple[int, int]], ratios: list[float]) -> list[str]:
    """Where a smaller ratio wrote more triangles (whole file or skinned meshes)."""
    out = []
    for (a, b), r0, r1 in zip(zip(counts, counts[1:]), ratios, ratios[1:]):
        for k, what in enumerate(("file", "skinned")):
            if b[k] > a[k]:
                out.append(f"{what}: {r1:g} -> {b[k]:,} > {r0:g} -> {a[k]:,}")
    return out


def run(cmd: list[str]) -> tuple[int, str, float]:
    t = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    return proc.returncode, proc.stderr.strip()[-400:], time.perf_counter() - t


def check(exe: str, path: Path, ratios: list[float], folder: Path) -> dict:
    row: dict = {"file": str(path.relative_to(DATA)), "input": triangles(path), "simplify": {}, "seconds": {}}
    for r in ratios:
        out = folder / f"{path.stem}_{r:g}.glb"
        code, err, seconds = run([exe, "simplify", str(path), "-o", str(out), "--ratio", str(r), "-q"])
        row["seconds"][f"simplify {r:g}"] = round(seconds, 2)
        row["simplify"][f"{r:g}"] = triangles(out) if code == 0 else f"exit {code}: {err}"
    out = folder / f"{path.stem}.glb"
    code, err, seconds = run([exe, "lod", str(path), "-o", str(out), "--ratios", ",".join(map(str, ratios)), "-q"])
    row["seconds"]["lod"] = round(seconds, 2)
    row["lod"] = ({f"{r:g}": triangles(out.with_name(f"{out.stem}_LOD{i + 1}{out.suffix}"))
                   for i, r in enumerate(ratios)} if code == 0 else f"exit {code}: {err}")
    row["rises"] = {}
    for series in ("simplify", "lod"):
        values = row[series] if isinstance(row[series], dict) else {}
        counts = [values.get(f"{r:g}") for r in ratios]
        if all(isinstance(c, tuple) for c in counts):
            row["rises"][series] = rises(counts, ratios)
        else:
            row["rises"][series] = ["failed"]
    return row


def markdown(results: dict) -> str:
    ratios = results["ratios"]
    head = " | ".join(f"{r:g}" for r in ratios)
    lines = ["## Budgets: triangles written (whole file / skinned meshes), no flags", "",
             f"| file | input | series | {head} | monotonic |", "|---|---:|---|" + "---:|" * len(ratios) + "---|"]
    for row in results["files"]:
        for series in ("simplify", "lod"):
            values = row[series]
            if not isinstance(values, dict):
                lines.append(f"| {row['file']} | {row['input'][0]:,} | {series} | {values} |")
                continue
            cells = " | ".join(f"{values[f'{r:g}'][0]:,} / {values[f'{r:g}'][1]:,}" for r in ratios)
            problems = row["rises"][series]
            lines.append(f"| {row['file']} | {row['input'][0]:,} | {series} | {cells} | "
                         f"{'yes' if not problems else 'NO: ' + '; '.join(problems)} |")
    lines += ["", f"Budgets (ratio x input) are {', '.join(f'{r:g}' for r in ratios)} of the input's triangles.",
              f"Files with a rise: {sum(1 for r in results['files'] if any(r['rises'].values()))} "
              f"of {len(results['files'])}.", ""]
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--files", default="", help="comma-separated file name fragments (default: every .glb)")
    ap.add_argument("--ratios", default=",".join(map(str, RATIOS)), help="largest first")
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "budgets.json")
    args = ap.parse_args()
    ratios = [float(x) for x in args.ratios.split(",")]
    exe = shutil.which("skinlod") or str(Path(sys.executable).with_name("skinlod"))
    wanted = [s for s in args.files.split(",") if s]
    files = sorted(p for p in DATA.rglob("*.glb") if "source" not in p.parts
                   and (not wanted or any(s in p.name for s in wanted)))
    t0 = time.perf_counter()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for path in files:
            row = check(exe, path, ratios, Path(tmp))
            rows.append(row)
            problems = [f"{k}: {'; '.join(v)}" for k, v in row["rises"].items() if v]
            print(f"{row['file']:48s} simplify {[v[0] if isinstance(v, tuple) else v for v in row['simplify'].values()]} "
                  f"lod {[v[0] for v in row['lod'].values()] if isinstance(row['lod'], dict) else row['lod']} "
                  f"{'ok' if not problems else 'RISE ' + ' | '.join(problems)}  {sum(row['seconds'].values()):.1f} s",
                  flush=True)
    write_results(args.out, {"ratios": ratios, "files": rows}, markdown)
    print(f"{time.perf_counter() - t0:.1f} s")
    return 0 if not any(any(r["rises"].values()) for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())

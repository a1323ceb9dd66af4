"""`skinlod lod` on every file of ../shared/data: time per stage and the validator's verdict per output.

    python bench/files.py                      # ratios 0.5,0.25,0.1; writes bench/results/files.json/.md
    python bench/files.py --ratios 0.5,0.1 --skip subdiv2

Runs the installed console script (a fresh process per file, as a user would), with --timings-json,
then the Khronos glTF Validator on every output file.
"""
from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from common import DATA, REPO



def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ratios", default="0.5,0.25,0.1")
    ap.add_argument("--skip", default="", help="comma-separated name fragments to leave out")
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "files.json")
    args = ap.parse_args()
    exe = shutil.which("skinlod") or str(Path(sys.executable).with_name("skinlod"))
    from skinlod.io.validator import ValidatorUnavailable, validate

    files = sorted(p for p in DATA.rglob("*.glb") if "source" not in p.parts)
    skip = [s for s in args.skip.split(",") if s]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for path in files:
            if any(s in path.name for s in skip):
                continue
            out = Path(tmp) / path.name
            timings = Path(tmp) / f"{path.stem}.json"
            proc = subprocess.run([exe, "lod", str(path), "-o", str(out), "--ratios", args.ratios, "-q",
                                   "--timings-json", str(timings)], capture_output=True, text=True)
            row = {"file": str(path.relative_to(DATA)), "exit": proc.returncode}
            if proc.returncode != 0:
                row["error"] = proc.stderr.strip()
                rows.append(row)
                print(f"{path.name}: exit {proc.returncode}: {row['error']}", flush=True)
                continue
            t = json.loads(timings.read_text())
            row["seconds"] = {k: round(v, 3) for k, v in t["seconds"].items()}
            row["triangles"] = t.get("triangles")
            row["budgets"] = t.get("budgets")
            verdicts = []
            for i in range(len(args.ratios.split(",")) + 1):
                lod = out.with_name(f"{out.stem}_LOD{i}{out.suffix}")
                try:
                    v = validate(lod)
                    verdicts.append({"errors": v["errors"], "warnings": v["warnings"]})
                except ValidatorUnavailable as exc:
                    verdicts.append({"skipped": str(exc)})
            row["validator"] = verdicts
            rows.append(row)
            s = row["seconds"]
            print(f"{path.name:42s} read {s.get('read', 0):.2f} poses {s.get('poses', 0):.2f} "
                  f"decimate {s.get('decimate', 0):.2f} write {s.get('write', 0):.2f} s  triangles {row['triangles']} "
                  f"validator errors {[v.get('errors') for v in verdicts]}", flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(rows, indent=1))
    lines = ["| file | triangles per level (budget) | read | poses | decimate | write | validator errors / warnings |",
             "|---|---|---:|---:|---:|---:|---|"]
    for r in rows:
        if r["exit"] != 0:
            lines.append(f"| {r['file']} | exit {r['exit']}: {r.get('error', '')} | | | | | |")
            continue
        s = r["seconds"]
        tri = " / ".join(f"{t} ({b})" for t, b in zip(r["triangles"] or [], r["budgets"] or r["triangles"] or []))
        val = ", ".join(f"{v.get('errors', '-')}/{v.get('warnings', '-')}" for v in r["validator"])
        lines.append(f"| {r['file']} | {tri} | {s.get('read', 0):.2f} | {s.get('poses', 0):.2f} | "
                     f"{s.get('decimate', 0):.2f} | {s.get('write', 0):.2f} | {val} |")
    args.out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0 if all(r["exit"] == 0 for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())

"""Flag quality or speed regressions between two benchmark results (for CI of downstream users).

    python bench/compare.py OLD.json NEW.json                 # quality.json or speed.json, either kind
    python bench/compare.py old/quality.json new/quality.json --quality-tol 0.05

Quality (bench/quality.py output): every (file, method, ratio) whose held-out mean RMS grew by more
than --quality-tol (relative, default 5 %), or whose triangle count moved by more than 2 %.
Speed (bench/speed.py output): the time RATIOS to OpenMesh's stock decimater measured in the same run
(skinlod / stock, static / stock, per case), which are robust to the machine, growing by more than
--speed-tol (default 15 %); and peak memory growing by more than --memory-tol (default 15 %).

Exit status: 0 no regression, 1 at least one regression (each printed on one line), 2 bad usage.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def kind_of(result: dict) -> str:
    if "files" in result and "ratios" in result:
        return "quality"
    if "main" in result or "poses" in result or "size" in result:
        return "speed"
    raise ValueError("neither a bench/quality.py nor a bench/speed.py result")


def compare_quality(old: dict, new: dict, tol: float) -> list[str]:
    problems = []
    for name, new_file in new["files"].items():
        old_file = old["files"].get(name)
        if old_file is None:
            continue
        for method, levels in new_file["methods"].items():
            old_levels = old_file["methods"].get(method, {})
            for ratio, level in levels.items():
                before = old_levels.get(ratio)
                if not isinstance(level, dict) or not isinstance(before, dict) or "mean_rms" not in level:
                    continue
                if "mean_rms" not in before:
                    continue
                if level["mean_rms"] > before["mean_rms"] * (1.0 + tol) + 1e-9:
                    problems.append(f"quality {name} {method} ratio {ratio}: held-out RMS {before['mean_rms']:.4f} -> "
                                    f"{level['mean_rms']:.4f} % (+{100 * (level['mean_rms'] / before['mean_rms'] - 1):.1f} %)")
                if abs(level["triangles"] - before["triangles"]) > 0.02 * before["triangles"] + 1:
                    problems.append(f"quality {name} {method} ratio {ratio}: triangles {before['triangles']} -> "
                                    f"{level['triangles']}")
    return problems


def _speed_ratios(result: dict) -> dict[str, float]:
    """Time ratios to the stock decimater of the same run, by case."""
    out = {}
    main = result.get("main", {})
    for key in ("skinlod_over_stock", "static_over_stock"):
        if key in main:
            out[f"main {key}"] = main[key]
    poses = result.get("poses", {})
    if "stock" in poses:
        for p, r in poses.items():
            if p != "stock":
                out[f"poses {p} skinlod_over_stock"] = r["seconds"] / poses["stock"]["seconds"]
    for name, pair in result.get("size", {}).items():
        out[f"size {name} skinlod_over_stock"] = pair["skinlod"]["seconds"] / pair["stock"]["seconds"]
    return out


def _memory(result: dict) -> dict[str, float]:
    out = {}
    for kind, r in result.get("main", {}).items():
        if isinstance(r, dict) and "peak_rss_mb" in r:
            out[f"main {kind}"] = r["peak_rss_mb"]
    return out


def compare_speed(old: dict, new: dict, tol: float, memory_tol: float) -> list[str]:
    problems = []
    before, after = _speed_ratios(old), _speed_ratios(new)
    for key, value in after.items():
        if key in before and value > before[key] * (1.0 + tol):
            problems.append(f"speed {key}: {before[key]:.2f}x -> {value:.2f}x (+{100 * (value / before[key] - 1):.0f} %)")
    mem_before, mem_after = _memory(old), _memory(new)
    for key, value in mem_after.items():
        if key in mem_before and value > mem_before[key] * (1.0 + memory_tol):
            problems.append(f"memory {key}: peak {mem_before[key]:.0f} -> {value:.0f} MB")
    return problems


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("old", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("--quality-tol", type=float, default=0.05)
    ap.add_argument("--speed-tol", type=float, default=0.15)
    ap.add_argument("--memory-tol", type=float, default=0.15)
    args = ap.parse_args(argv)
    try:
        old, new = (json.loads(p.read_text()) for p in (args.old, args.new))
        kind = kind_of(new)
        if kind_of(old) != kind:
            raise ValueError(f"{args.old} and {args.new} are results of different benchmarks")
    except (OSError, ValueError) as exc:
        print(f"compare.py: {exc}", file=sys.stderr)
        return 2
    if kind == "quality":
        problems = compare_quality(old, new, args.quality_tol)
    else:
        problems = compare_speed(old, new, args.speed_tol, args.memory_tol)
    for line in problems:
        print(f"REGRESSION {line}")
    if not problems:
        print(f"no {kind} regression ({args.old} -> {args.new})")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())

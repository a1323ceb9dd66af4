"""The refit of every level (issue 28): what it changes, per file, with the flags a user types (none).

    python bench/refit.py                          # the shared characters at 10 % and 5 %
    python bench/refit.py --files Fox,CesiumMan --ratios 0.25,0.1

Each file is simplified twice by ``simplify_asset`` from the same greedy run: with the defaults (the refit
on) and with ``refit=False`` (``--no-refit``). Both are measured on the union of each skin's simplified
meshes, as bench/defaults.py measures them (skinlod.evaluate.pose_errors, two-sided surface distance in %
of the rest diagonal, 10,000 area samples per pose):
  example   the example poses the run fitted (anim:16, or random:16:45 without animation)
  held-out  bench/defaults.py's: 10 frames per clip between the example frames, and 10 random 30-degree
            poses (seed 7)
RMS is the mean over the poses (a file's value: its skins' combined by area), Hausdorff the worst pose's
sampled maximum. "refit's own" is the example-pose error the refit reports for the level (its rest-pose
correspondences, point-to-plane; % of the posed diagonal), before and after.

Results: bench/results/refit.json and .md (a run replaces the entries of the files it ran).
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from common import DATA, REPO, write_results
from bone_lod import held_out
from quality import union

FILES = {
    "CesiumMan": "khronos/CesiumMan.glb",
    "Fox": "khronos/Fox.glb",
    "Male_Adult_08": "rocketbox/Male_Adult_08.glb",
    "male_base_mesh": "orange_juice_games/male_base_mesh.glb",
    "MakeHuman": "makehuman/MakeHuman_default_body.glb",
    "MakeHuman_subdiv1": "makehuman/derived/MakeHuman_default_body_subdiv1.glb",  # the paper's scale (107k)
    "Knight": "kaykit/Knight.glb",
    "Mech_George": "quaternius/Mech_George.glb",
    "character-female-a": "kenney/mini_characters/character-female-a.glb",
}


def skin_levels(asset, run, n_levels: int) -> dict[int, list]:
    """Per skin, per level: the union of the skin's simplified meshes (vertices, faces, joints, weights)."""
    per_mesh = {m.mesh.mesh_index: m.geometries for m in run.meshes if m.mesh.is_skinned}
    out: dict[int, list] = {}
    for m in asset.meshes:
        if m.is_skinned and m.mesh_index in per_mesh:
            out.setdefault(m.skin_index, []).append(per_mesh[m.mesh_index])
    return {s: [union([(g[i].vertices, g[i].faces, g[i].joints, g[i].weights) for g in meshes]) for i in range(n_levels)]
            for s, meshes in out.items()}


def measure(asset, originals, levels, poses, rest, samples: int) -> tuple[float, float]:
    """(RMS over the poses, skins combined by area; worst pose's Hausdorff) of one level."""
    from skinlod.evaluate import pose_errors

    rms, area, worst = 0.0, 0.0, 0.0
    for s, original in originals.items():
        e = pose_errors(original, levels[s], poses[s], samples_per_pose=samples, seed=1, rest_pose=rest[s])
        v, f = original[0], original[1]
        a = float(np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1).sum())
        rms += a * e.mean_rms ** 2
        area += a
        worst = max(worst, e.worst_max)
    return math.sqrt(rms / area), worst


def run_file(name: str, ratios: list[float], samples: int) -> dict:
    from skinlod.io import posing, read_gltf
    from skinlod.pipeline import simplify_asset
    from skinlod.poses import parse_pose_spec

    asset = read_gltf(DATA / FILES[name])
    skinned = [m for m in asset.meshes if m.is_skinned]  # rigid parts are not refitted against poses here
    skins = sorted({m.skin_index for m in skinned})
    originals = {s: union([(m.vertices, m.faces, m.joints, m.weights) for m in skinned if m.skin_index == s])
                 for s in skins}
    spec = "anim:16" if asset.animations else "random:16:45"
    example = {s: parse_pose_spec(spec, asset, s).matrices for s in skins}
    held = {s: held_out(asset, s)["all"] for s in skins}  # bench/bone_lod.py's: clip frames between the examples, random
    rest = {s: posing.bone_matrices(asset, s) for s in skins}
    entry: dict = {"input_triangles": int(sum(len(m.faces) for m in asset.meshes)), "ratios": {}}
    runs = {}
    for variant, refit in (("no-refit", False), ("refit", True)):
        t0 = time.perf_counter()
        run = simplify_asset(asset, ratios, refit=refit)
        entry.setdefault("seconds", {})[variant] = round(time.perf_counter() - t0, 2)
        runs[variant] = run
    for i, r in enumerate(ratios):
        row = {}
        for variant, run in runs.items():
            levels = {s: ls[i] for s, ls in skin_levels(asset, run, len(ratios)).items()}
            ex_rms, ex_max = measure(asset, originals, levels, example, rest, samples)
            ho_rms, ho_max = measure(asset, originals, levels, held, rest, samples)
            row[variant] = {"triangles": run.file_triangle_counts()[i], "example_rms": ex_rms, "example_hausdorff": ex_max,
                            "held_out_rms": ho_rms, "held_out_hausdorff": ho_max}
            own = run.refit_errors()[i]
            if own is not None:
                row[variant]["refit_own"] = {"before": own[0], "after": own[1]}
        for key in ("example_rms", "held_out_rms", "held_out_hausdorff"):
            row[f"{key}_change_pct"] = 100.0 * (row["refit"][key] / row["no-refit"][key] - 1.0)
        entry["ratios"][str(r)] = row
        print(name, r, {k: round(v, 2) for k, v in row.items() if k.endswith("_pct")},
              {v: (round(row[v]["held_out_rms"], 4), round(row[v]["held_out_hausdorff"], 3)) for v in runs}, flush=True)
    return entry


def markdown(results: dict) -> str:
    lines = ["## The refit: example-pose and held-out error without and with it (no flags)", "",
             "| file | ratio | triangles | example RMS | held-out RMS | held-out worst-pose Hausdorff | refit's own |",
             "|---|---:|---:|---|---|---|---|"]
    for name, entry in results.get("files", {}).items():
        for r, row in entry["ratios"].items():
            a, b = row["no-refit"], row["refit"]
            own = b.get("refit_own")
            lines.append(
                f"| {name} | {float(r):g} | {b['triangles']} | {a['example_rms']:.4f} -> {b['example_rms']:.4f} "
                f"({row['example_rms_change_pct']:+.1f} %) | {a['held_out_rms']:.4f} -> {b['held_out_rms']:.4f} "
                f"({row['held_out_rms_change_pct']:+.1f} %) | {a['held_out_hausdorff']:.3f} -> "
                f"{b['held_out_hausdorff']:.3f} ({row['held_out_hausdorff_change_pct']:+.1f} %) | "
                + (f"{own['before']:.4f} -> {own['after']:.4f} |" if own else " |"))
    lines.append("")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--files", help=f"comma-separated of {', '.join(FILES)} (default all)")
    ap.add_argument("--ratios", default="0.1,0.05")
    ap.add_argument("--samples", type=int, default=10000, help="surface samples per pose")
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "refit.json")
    args = ap.parse_args()
    names = args.files.split(",") if args.files else list(FILES)
    unknown = [n for n in names if n not in FILES]
    if unknown:
        ap.error(f"unknown files {unknown}")
    ratios = [float(x) for x in args.ratios.split(",")]
    t0 = time.perf_counter()
    files = {name: run_file(name, ratios, args.samples) for name in names}
    previous = {}
    if args.out.exists():
        import json

        previous = json.loads(args.out.read_text()).get("files", {})
    write_results(args.out, {"files": {**previous, **files}}, markdown)
    print(f"{time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Quality under deformation: held-out surface error of every method on every file, at every ratio.

    python bench/quality.py                       # the files of ../shared/data (not the subdivided MakeHumans)
    python bench/quality.py --files CesiumMan,Fox --ratios 0.1,0.05
    python bench/quality.py --all                 # also MakeHuman subdiv1 (slow)

For every skinned mesh: 16 example poses (animation frames uniform in time, or 16 seeded random
poses for files without animation) and 32 held-out poses (frames strictly between the example
times, or random poses with another seed). Each method makes all ratios in one run from the same
examples; every level is deformed with ITS OWN weights and compared with the deformed original
(two-sided, area-sampled, exact point-to-triangle distance; see skinlod.evaluate). A file's number
is the area-weighted RMS over its skinned meshes, averaged over the held-out poses, in percent of
the rest bounding-box diagonal; "max" is the mean over poses of the Hausdorff distance.

Methods: skinlod (Landreneau & Schaefer, 4 influences), skinlod-uncapped, static (rest-pose QEM,
halfedge collapse, weights of the surviving endpoint: what gltfpack/Godot/UnityMeshSimplifier do),
mohr-gleicher (quadrics over the poses, endpoint placement and weights), decoro (quadrics over the
poses, optimal placement, weights interpolated along the edge: our approximation of DeCoro &
Rusinkiewicz 2005), and gltfpack -si R -sa (the npm package, run on the file as a whole).

With --seams every skinlod-family method keeps UV/material seams (corner groups), as the CLI does by
default; without it the methods are compared attribute-blind, as in the paper.

Writes bench/results/quality.json and bench/results/quality_<file>.png (error vs triangle count).
"""
from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from skinlod.io import posing
from common import DATA, REPO

FILES = {
    "RiggedSimple": "khronos/RiggedSimple.glb",
    "RiggedFigure": "khronos/RiggedFigure.glb",
    "Fox": "khronos/Fox.glb",
    "male_base_mesh": "orange_juice_games/male_base_mesh.glb",
    "RobotExpressive": "threejs/RobotExpressive.glb",
    "CesiumMan": "khronos/CesiumMan.glb",
    "Male_Adult_08": "rocketbox/Male_Adult_08.glb",
    "red_robot": "godot_tps_demo/red_robot.glb",
    "MakeHuman": "makehuman/MakeHuman_default_body.glb",
}
SLOW_FILES = {"MakeHuman_subdiv1": "makehuman/derived/MakeHuman_default_body_subdiv1.glb"}
RATIOS = [0.5, 0.25, 0.1, 0.05, 0.02]
METHODS = ["skinlod", "skinlod-uncapped", "static", "mohr-gleicher", "decoro", "gltfpack"]
GLTFPACK = REPO / "tools" / "node_modules" / "gltfpack" / "cli.js"


def method_options(method: str) -> dict:
    if method == "skinlod-uncapped":
        return {"method": "skinlod", "max_influences": None}
    return {"method": method, "max_influences": 4}


def seam_options(mesh, seams: bool) -> dict:
    """--seams: what the CLI does by default (UV/material seams kept), else the attribute-blind method."""
    if not seams:
        return {}
    from skinlod.pipeline import corner_groups

    return {"corner_groups": corner_groups(mesh)}


def pose_sets(asset, mesh, n_examples: int, n_held_out: int):
    from skinlod.poses import held_out_split

    return held_out_split(asset, mesh.skin_index, n_examples, n_held_out, seed=0)


def combine(per_mesh: list[dict]) -> dict:
    """Area-weighted RMS over meshes (per pose), max of the Hausdorff distances."""
    areas = np.array([m["area"] for m in per_mesh])
    rms = np.sqrt(sum(a * np.asarray(m["rms"]) ** 2 for a, m in zip(areas, per_mesh)) / areas.sum())
    mx = np.max([m["max"] for m in per_mesh], axis=0)
    return {"triangles": int(sum(m["triangles"] for m in per_mesh)), "mean_rms": float(rms.mean()),
            "mean_max": float(mx.mean()), "rms_per_pose": [round(float(x), 6) for x in rms]}


def surface_area(vertices: np.ndarray, faces: np.ndarray) -> float:
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    return float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())


def union(surfaces: list[tuple]) -> tuple:
    """Concatenate (vertices, faces, joints, weights) of several meshes of one skin (joint widths padded)."""
    width = max(s[2].shape[1] for s in surfaces)
    verts, faces, joints, weights, offset = [], [], [], [], 0
    for v, f, j, w in surfaces:
        pad = ((0, 0), (0, width - j.shape[1]))
        verts.append(v)
        faces.append(np.asarray(f) + offset)
        joints.append(np.pad(j, pad))
        weights.append(np.pad(w, pad))
        offset += len(v)
    return np.concatenate(verts), np.concatenate(faces), np.concatenate(joints), np.concatenate(weights)


def gltfpack_levels(path: Path, ratios: list[float], asset, aggressive: bool = True
                    ) -> dict[float, dict[int, tuple]] | str:
    """gltfpack -si R -sa (``aggressive``, else -si R alone) per ratio: for each of our skins, the union of gltfpack's meshes skinned to the same
    joints (by name; gltfpack renames and merges meshes), with its bone indices mapped to ours."""
    from skinlod.io import read_gltf

    node = shutil.which("node")
    if node is None or not GLTFPACK.exists():
        return "node or tools/node_modules/gltfpack missing"
    out: dict[float, dict[int, tuple]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for ratio in ratios:
            target = Path(tmp) / f"gp_{ratio}.glb"
            proc = subprocess.run([node, str(GLTFPACK), "-i", str(path), "-o", str(target), "-si", str(ratio),
                                   *(["-sa"] if aggressive else []), "-noq"], capture_output=True, text=True)
            if proc.returncode != 0:
                return f"gltfpack failed: {proc.stderr.strip()[-300:]}"
            packed = read_gltf(target)
            level = {}
            for skin, skeleton in asset.skeletons.items():
                ours = {n: i for i, n in enumerate(skeleton.joint_names)}
                parts = []
                for pm in packed.meshes:
                    theirs = packed.skeletons[pm.skin_index].joint_names
                    if set(theirs) != set(ours):
                        continue
                    remap = np.array([ours[n] for n in theirs])
                    parts.append((pm.vertices, pm.faces, remap[pm.joints], pm.weights))
                if parts:
                    level[skin] = union(parts)
            out[ratio] = level
    return out


def evaluate_file(name: str, path: Path, ratios: list[float], methods: list[str], args) -> dict:
    """Per skin: the union of its meshes, simplified mesh by mesh, measured as one surface."""
    from skinlod import simplify
    from skinlod.evaluate import pose_errors
    from skinlod.io import read_gltf

    asset = read_gltf(path)
    skins = sorted({m.skin_index for m in asset.meshes})
    meshes_of = {s: [m for m in asset.meshes if m.skin_index == s] for s in skins}
    poses = {s: pose_sets(asset, meshes_of[s][0], args.examples, args.held_out) for s in skins}
    originals = {s: union([(m.vertices, m.faces, m.joints, m.weights) for m in meshes_of[s]]) for s in skins}
    first = poses[skins[0]]
    result: dict = {"file": str(path.relative_to(DATA)) if path.is_relative_to(DATA) else str(path),
                    "input_triangles": int(sum(len(m.faces) for m in asset.meshes)),
                    "examples": first[0].labels, "held_out": first[1].labels, "methods": {}}
    packed = gltfpack_levels(path, [1.0] + ratios, asset) if "gltfpack" in methods else {}
    if isinstance(packed, dict) and packed:
        # gltfpack rewrites the scene (merges meshes, may bake transforms, stores weights as u8): compare
        # only where its unsimplified output poses like the original, up to that encoding (about
        # 0.003 % of the diagonal on CesiumMan) and its cap of 4 influences (0.033 % on MakeHuman).
        for s in skins:
            full = packed[1.0].get(s)
            floor = None if full is None else pose_errors(originals[s], full, poses[s][1].matrices[:4],
                                                          samples_per_pose=2000, rest_pose=posing.bone_matrices(asset, s))
            result.setdefault("gltfpack_unsimplified_rms", {})[str(s)] = None if floor is None else floor.mean_rms
            ok = floor is not None and floor.mean_rms < 0.1  # a broken rig is off by percents
            if not ok:
                packed = "gltfpack's unsimplified output does not pose like the input (not comparable)"
                break

    for method in methods:
        if method == "gltfpack" and isinstance(packed, str):
            result["methods"][method] = {"skipped": packed}
            continue
        t0 = time.perf_counter()
        levels: dict[float, list[dict]] = {r: [] for r in ratios}
        for s in skins:
            examples, held = poses[s]
            original = originals[s]
            area = surface_area(original[0], original[1])
            if method == "gltfpack":
                surfaces = [packed[r].get(s) for r in ratios]
            else:
                runs = [simplify(m.vertices, m.faces, m.joints, m.weights, examples.matrices, levels=ratios,
                                 **method_options(method), **seam_options(m, args.seams)) for m in meshes_of[s]]
                surfaces = [union([(lv.vertices, lv.faces, lv.joints, lv.weights) for lv in level])
                            for level in zip(*(run.levels for run in runs))]
            for r, surface in zip(ratios, surfaces):
                if surface is None:
                    continue
                e = pose_errors(original, surface, held.matrices, samples_per_pose=args.samples, seed=1,
                                rest_pose=posing.bone_matrices(asset, s))
                levels[r].append({"area": area, "rms": e.rms, "max": e.max, "triangles": len(surface[1])})
        result["methods"][method] = {str(r): combine(v) for r, v in levels.items() if len(v) == len(skins)}
        result["methods"][method]["seconds"] = round(time.perf_counter() - t0, 2)
        line = "  ".join(f"{r:g}: {result['methods'][method][str(r)]['mean_rms']:.4f}"
                         for r in ratios if str(r) in result["methods"][method])
        print(f"{name:16s} {method:17s} {line}", flush=True)
    return result


def plot(results: dict, out_dir: Path) -> list[Path]:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: no plots", file=sys.stderr)
        return []
    paths = []
    for name, res in results["files"].items():
        fig, ax = plt.subplots(figsize=(6, 4))
        for method, levels in res["methods"].items():
            pts = sorted((v["triangles"], v["mean_rms"]) for k, v in levels.items() if isinstance(v, dict) and "mean_rms" in v)
            if pts:
                ax.plot(*zip(*pts), marker="o", label=method)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("triangles")
        ax.set_ylabel("held-out RMS error (% of bbox diagonal)")
        ax.set_title(f"{name} ({res['input_triangles']} triangles)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        path = out_dir / f"quality_{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def table(results: dict, ratios: list[float]) -> str:
    """Markdown: skinlod's held-out RMS and its ratio to each baseline."""
    lines = ["| file | ratio | triangles | skinlod | uncapped | static | mohr-gleicher | decoro | gltfpack | "
             "skinlod/static | skinlod/M&G | skinlod/gltfpack | cap cost |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for name, res in results["files"].items():
        m = res["methods"]
        for r in ratios:
            get = lambda k: m.get(k, {}).get(str(r), {}).get("mean_rms", math.nan)  # noqa: E731
            s = get("skinlod")
            tri = m.get("skinlod", {}).get(str(r), {}).get("triangles", 0)
            row = [get(k) for k in ("skinlod", "skinlod-uncapped", "static", "mohr-gleicher", "decoro", "gltfpack")]
            ratio_of = lambda b: s / b if b and not math.isnan(b) else math.nan  # noqa: E731
            cap_cost = s / get("skinlod-uncapped") - 1.0 if get("skinlod-uncapped") else math.nan
            lines.append(f"| {name} | {r:g} | {tri} | " + " | ".join(f"{x:.4f}" for x in row) +
                         f" | {ratio_of(get('static')):.2f} | {ratio_of(get('mohr-gleicher')):.2f} | "
                         f"{ratio_of(get('gltfpack')):.2f} | {100 * cap_cost:+.1f} % |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--files", help="comma-separated names (default: all small files)")
    ap.add_argument("--all", action="store_true", help="include MakeHuman subdiv1")
    ap.add_argument("--ratios", default=",".join(map(str, RATIOS)))
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--examples", type=int, default=16)
    ap.add_argument("--held-out", type=int, default=32)
    ap.add_argument("--samples", type=int, default=10000, help="surface samples per mesh per pose")
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "quality.json")
    ap.add_argument("--no-plots", action="store_true")
    ap.add_argument("--seams", action="store_true",
                    help="keep UV/material seams as the CLI does by default (the method alone is attribute-blind)")
    args = ap.parse_args()

    files = dict(FILES)
    if args.all:
        files.update(SLOW_FILES)
    if args.files:
        wanted = args.files.split(",")
        files = {k: v for k, v in {**FILES, **SLOW_FILES}.items() if k in wanted}
    ratios = [float(x) for x in args.ratios.split(",")]
    methods = args.methods.split(",")
    results = {"ratios": ratios, "methods": methods, "examples": args.examples, "held_out": args.held_out,
               "seams": args.seams, "files": {}}
    t0 = time.perf_counter()
    for name, rel in files.items():
        path = DATA / rel
        if not path.exists():
            print(f"skip {name}: {path} not found", file=sys.stderr)
            continue
        results["files"][name] = evaluate_file(name, path, ratios, methods, args)
    results["seconds"] = round(time.perf_counter() - t0, 1)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=1))
    md = table(results, ratios)
    args.out.with_suffix(".md").write_text(md + "\n")
    print(md)
    if not args.no_plots:
        for p in plot(results, args.out.parent):
            print(f"wrote {p}")
    print(f"wrote {args.out} ({results['seconds']} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

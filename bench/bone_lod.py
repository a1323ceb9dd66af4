"""Bone LOD: held-out error of re-solved weights, of reparenting, and of keeping every joint.

    python bench/bone_lod.py                                   # Male_Adult_08 and MakeHuman
    python bench/bone_lod.py --files MakeHuman --samples 2000  # quicker

For every file: 16 example poses and 32 held-out ones (skinlod.poses.held_out_split: clip frames
strictly between the examples, or seeded random poses for files without animation; ``--random``
takes random poses for animated files too). One decimation run per (file, joint fraction, method)
makes the 25 % and 10 % levels, each keeping that fraction of the skin's joints (``joint_budgets``), with
the command line's ``joint_target`` (reduced for random example poses, original for clip frames).
"solve" re-solves the weights of every vertex that loses a bone (the default), "reparent" gives the
weight to the nearest kept ancestor (``--joint-removal reparent``: before each level's collapses, which
then adapt to it), "reparent after" is what engines do: the level made with every joint, then the
removed joints' weights moved to the nearest kept ancestor (the same joints as "solve" keeps); "all"
keeps every joint. Error: mean over
the held-out poses of the two-sided RMS surface distance, % of the rest bounding-box diagonal
(skinlod.evaluate.pose_errors). Also per level: joints kept, skinning cost (vertices x influences,
matrices uploaded) and the seconds the joint reduction took inside the run.

Writes bench/results/bone_lod.json and .md.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from common import DATA, REPO, write_results

FILES = {"Male_Adult_08": "rocketbox/Male_Adult_08.glb", "MakeHuman": "makehuman/MakeHuman_default_body.glb"}
RATIOS = [0.25, 0.1]
JOINT_FRACTIONS = [0.5, 0.25]


def measure_file(name: str, args) -> dict:
    from skinlod import simplify
    from skinlod.bone_lod import skinning_cost
    from skinlod.evaluate import pose_errors
    from skinlod.io import posing, read_gltf
    from skinlod.poses import held_out_split, random_poses
    from skinlod.skeleton import joint_parents

    asset = read_gltf(DATA / FILES[name])
    mesh = asset.meshes[0]
    if args.random:
        examples = random_poses(asset, mesh.skin_index, args.examples, seed=0)
        held = random_poses(asset, mesh.skin_index, args.held_out, seed=1)
    else:
        examples, held = held_out_split(asset, mesh.skin_index, args.examples, args.held_out, seed=0)
    parents = joint_parents(asset, mesh.skin_index)
    # What the command line does (simplify_asset's joint_target "auto"): with random example poses the
    # collapses keep the reduced skeleton's deformation, with clip frames the original's.
    target = "reduced" if all(label.startswith("random") for label in examples.labels) else "original"
    n_bones = len(parents)
    original = (mesh.vertices, mesh.faces, mesh.joints, mesh.weights)
    rest = posing.bone_matrices(asset, mesh.skin_index)

    def evaluate(level) -> float:
        return float(pose_errors(original, level, held.matrices, samples_per_pose=args.samples, seed=1,
                                 rest_pose=rest).mean_rms)

    def run(fraction, removal):
        options = {} if fraction is None else {"joint_parents": parents, "joint_budgets": [fraction] * len(RATIOS),
                                                "joint_removal": removal, "joint_target": target}
        t0 = time.perf_counter()
        result = simplify(*original, examples.matrices, levels=RATIOS, **options)
        seconds = time.perf_counter() - t0
        levels = []
        for ratio, level in zip(RATIOS, result.levels):
            levels.append({"ratio": ratio, "triangles": len(level.faces), "mean_rms": evaluate(level),
                           **skinning_cost(level.joints, level.weights, level.kept_joints, n_bones)})
        joint_seconds = float(result.stats.get("seconds_joints", 0.0))
        return result, {"seconds": round(seconds, 3), "seconds_joints": round(joint_seconds, 3), "levels": levels}

    def reparented_after(full_levels, kept_levels) -> list[float]:
        """The engines' order: the level made with every joint, then each removed joint's weight given to
        its nearest kept ancestor (LBS sums repeated joints, so the rows need no merging)."""
        out = []
        for level, kept in zip(full_levels, kept_levels):
            keep = np.zeros(n_bones, dtype=bool)
            keep[kept] = True
            heir = np.arange(n_bones)
            for b in range(n_bones):
                while not keep[heir[b]]:
                    heir[b] = parents[heir[b]]
            out.append(evaluate((level.vertices, level.faces, heir[level.joints], level.weights)))
        return out

    full, everything = run(None, None)
    out = {"file": FILES[name], "joints": n_bones, "input_triangles": int(len(mesh.faces)), "joint_target": target,
           "examples": examples.labels[:3] + ["..."], "held_out": len(held.labels), "all": everything, "cases": {}}
    print(f"{name}: all joints {[round(x['mean_rms'], 4) for x in out['all']['levels']]}", flush=True)
    for fraction in JOINT_FRACTIONS:
        runs = {m: run(fraction, m) for m in ("solve", "reparent")}
        case = {m: r[1] for m, r in runs.items()}
        after = reparented_after(full.levels, [lv.kept_joints for lv in runs["solve"][0].levels])
        for i, _ in enumerate(RATIOS):
            case["solve"]["levels"][i]["reparent_after"] = after[i]
            case["solve"]["levels"][i]["increase_over_reparent_after"] = \
                (case["solve"]["levels"][i]["mean_rms"] - out["all"]["levels"][i]["mean_rms"]) / \
                (after[i] - out["all"]["levels"][i]["mean_rms"]) if after[i] > out["all"]["levels"][i]["mean_rms"] else None
            base = out["all"]["levels"][i]["mean_rms"]
            solve = case["solve"]["levels"][i]["mean_rms"] - base
            reparent = case["reparent"]["levels"][i]["mean_rms"] - base
            case["solve"]["levels"][i]["increase"] = solve
            case["reparent"]["levels"][i]["increase"] = reparent
            case["solve"]["levels"][i]["increase_over_reparent"] = solve / reparent if reparent > 0 else None
        out["cases"][str(fraction)] = case
        print(f"{name}: {fraction:.0%} joints solve {[round(x['mean_rms'], 4) for x in case['solve']['levels']]} "
              f"reparent {[round(x['mean_rms'], 4) for x in case['reparent']['levels']]} "
              f"reparent after {[round(x, 4) for x in after]}", flush=True)
    return out


def markdown(results: dict) -> str:
    lines = ["# Bone LOD (bench/bone_lod.py)", "",
             f"{results['examples']} example poses, {results['held_out']} held-out, {results['samples']} samples per "
             f"pose; poses: {results['poses']}; joint target: " + ", ".join(
                 f"{n} {f['joint_target']}" for n, f in results["files"].items()) +
             ". Error: mean held-out RMS, % of the rest bounding-box diagonal.", "",
             "| file | triangles | joints kept | all joints | solve | reparent | reparent after (engines) "
             "| solve increase / reparent increase | solve increase / reparent-after increase "
             "| vertices x influences (solve / all) | matrices | joint seconds (solve / reparent) |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for name, f in results["files"].items():
        for fraction, case in f["cases"].items():
            for i, level in enumerate(case["solve"]["levels"]):
                base = f["all"]["levels"][i]
                rep = case["reparent"]["levels"][i]
                ratio, after = level["increase_over_reparent"], level["increase_over_reparent_after"]
                lines.append(
                    f"| {name} | {level['ratio']:.0%} ({level['triangles']}) | {float(fraction):.0%} "
                    f"({level['matrices']} of {f['joints']}) | {base['mean_rms']:.4f} | {level['mean_rms']:.4f} | "
                    f"{rep['mean_rms']:.4f} | {level['reparent_after']:.4f} | {'n/a' if ratio is None else f'{ratio:.2f}'} "
                    f"({level['increase']:+.4f} / {rep['increase']:+.4f}) | {'n/a' if after is None else f'{after:.2f}'} "
                    f"| {level['influences']} / {base['influences']} "
                    f"| {level['matrices']} / {base['matrices']} | {case['solve']['seconds_joints']:.3f} / "
                    f"{case['reparent']['seconds_joints']:.3f} |")
    lines += ["", "Run seconds (whole simplify of both levels; shared machine, one run each): " + "; ".join(
        f"{n} all {f['all']['seconds']:.2f}, " + ", ".join(
            f"{float(k):.0%} solve {c['solve']['seconds']:.2f} / reparent {c['reparent']['seconds']:.2f}"
            for k, c in f["cases"].items()) for n, f in results["files"].items()), ""]
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--files", default=",".join(FILES), help="comma-separated: " + ", ".join(FILES))
    parser.add_argument("--examples", type=int, default=16)
    parser.add_argument("--held-out", type=int, default=32)
    parser.add_argument("--samples", type=int, default=5000, help="surface samples per pose")
    parser.add_argument("--random", action="store_true", help="random poses for animated files too")
    parser.add_argument("--out", default=str(REPO / "bench" / "results" / "bone_lod.json"))
    args = parser.parse_args()
    names = [n for n in args.files.split(",") if n]
    unknown = [n for n in names if n not in FILES]
    if unknown:
        parser.error(f"unknown file(s) {unknown}; choose from {', '.join(FILES)}")
    results = {"examples": args.examples, "held_out": args.held_out, "samples": args.samples,
               "poses": "random (seed 0 / 1)" if args.random else "held_out_split (clip frames, random without clips)",
               "files": {n: measure_file(n, args) for n in names}}
    out = Path(args.out)
    if args.random:
        out = out.with_name(out.stem + "_random.json")
    write_results(out, results, markdown)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

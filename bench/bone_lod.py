"""Bone LOD: held-out error of re-solved weights against the engines' rule, and of keeping every joint.

    python bench/bone_lod.py                                   # every file below
    python bench/bone_lod.py --files MakeHuman --samples 2000  # quicker

For every file (its largest skinned mesh): 16 example poses and 32 held-out ones
(skinlod.poses.held_out_split: clip frames strictly between the examples, or seeded random poses for
files without animation; ``--random`` takes random poses for animated files too). One decimation run
per (file, joint fraction, method) makes the 25 % and 10 % levels, each keeping that fraction of the
skin's joints (``joint_budgets``), with the command line's ``joint_target`` (reduced for random
example poses, original for clip frames). Methods:
  "solve"           skinlod's default: every vertex that loses a bone re-solved over the remaining ones;
  "engines"         the issue's baseline, what engines do (Unreal's bone reduction): the level made with
                    every joint, then each removed joint's weight on its nearest kept ancestor (the
                    same joints as "solve" keeps). The headline ratio is against this one;
  "reparent inside" ``--joint-removal reparent``: the ancestor rule before each level's collapses, which
                    then see the reduced skeleton (an extra column: it is skinlod's, not the engines');
  "all"             every joint kept.
Error: mean over the held-out poses of the two-sided RMS surface distance, % of the rest bounding-box
diagonal (skinlod.evaluate.pose_errors). Also per level: joints kept, skinning cost (vertices x
influences, matrices uploaded), the seconds the joint reduction took inside the run, and how many
vertices the safety net (skinlod.bone_lod.JointPlan.on_kept_joints) had to move (0 expected).

Writes bench/results/bone_lod.json and .md.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from common import DATA, REPO, write_results

FILES = {"Male_Adult_08": "rocketbox/Male_Adult_08.glb", "MakeHuman": "makehuman/MakeHuman_default_body.glb",
         "red_robot": "godot_tps_demo/red_robot.glb", "Fox": "khronos/Fox.glb", "CesiumMan": "khronos/CesiumMan.glb"}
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
    mesh = max((m for m in asset.meshes if m.is_skinned), key=lambda m: len(m.faces))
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
        net = sum(int(line.split(": ")[1].split()[0]) for line in result.report if "on a removed joint" in line)
        levels = []
        for ratio, level in zip(RATIOS, result.levels):
            levels.append({"ratio": ratio, "triangles": len(level.faces), "mean_rms": evaluate(level),
                           **skinning_cost(level.joints, level.weights, level.kept_joints, n_bones)})
        joint_seconds = float(result.stats.get("seconds_joints", 0.0))
        return result, {"seconds": round(seconds, 3), "seconds_joints": round(joint_seconds, 3), "levels": levels,
                        "safety_net_vertices": net}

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
    out = {"file": FILES[name], "mesh": mesh.name, "joints": n_bones, "input_triangles": int(len(mesh.faces)), "joint_target": target,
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


def random_pose_bound(max_angle_deg: float = 45.0, chain: int = 1) -> dict:
    """What any non-negative, sum-to-one combination of kept bones can gain over the ancestor when a
    removed joint's rotation R is independent of every kept joint's (random poses: uniform axis, angle
    uniform in [0, max_angle]). The best predictor of R independent of it is E[R] = a I with
    a = (1 + 2 E[cos t]) / 3, E[cos t] = sin(m) / m; a blend of independent bones only adds variance.
    E|R - I|^2 = 6 (1 - a) (the ancestor), E|R - a I|^2 = 3 (1 - a^2): the squared error falls by at
    most 1 - (1 - a^2) / (2 (1 - a)) = (1 - a) / 2, the RMS by 1 - sqrt((1 + a) / 2). A removed chain
    of k joints below the kept ancestor rotates by a product of k such rotations: a^k for a."""
    m = np.radians(max_angle_deg)
    a = ((1.0 + 2.0 * np.sin(m) / m) / 3.0) ** chain
    squared = 1.0 - (1.0 - a * a) / (2.0 * (1.0 - a))
    return {"a": a, "squared": squared, "rms": 1.0 - np.sqrt(1.0 - squared)}


def _ratio(num: float, den: float) -> str:
    return f"{num / den:.2f}" if den > 0 else "n/a"


def markdown(results: dict) -> str:
    files = results["files"]
    lines = ["# Bone LOD (bench/bone_lod.py)", "",
             f"{results['examples']} example poses, {results['held_out']} held-out, {results['samples']} samples per "
             f"pose; poses: {results['poses']}; joint target: " + ", ".join(
                 f"{n} {f['joint_target']}" for n, f in files.items()) +
             ". Error: mean held-out RMS, % of the rest bounding-box diagonal; each file's largest skinned mesh.", "",
             "Which is which:", "",
             "- **engines**: the issue's baseline, what engines do (Unreal's bone reduction): the level made with "
             "every joint, then each removed joint's weight handed to its nearest kept ancestor (the joints "
             "\"solve\" keeps).",
             "- **solve**: skinlod's default, every vertex that loses a joint re-solved over the remaining ones "
             "before the level's collapses, which then see the reduced skeleton.",
             "- **reparent inside**: `--joint-removal reparent`, the ancestor rule inside skinlod's pipeline "
             "(before the collapses, which adapt to it). Not the engines' behaviour; an extra column.",
             "- **headline** = (solve - all joints) / (engines - all joints): the share of the engines' error "
             "increase that skinlod's re-solved level still pays (the issue asks <= 0.5; below 0 the level "
             "is better than keeping every joint).", "",
             "| file | triangles | joints kept | all joints | solve | engines | **solve increase / engines increase** "
             "| reparent inside | solve increase / reparent-inside increase | vertices x influences (solve / all) "
             "| matrices | joint seconds (solve / reparent inside) |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for name, f in files.items():
        for fraction, case in f["cases"].items():
            for i, level in enumerate(case["solve"]["levels"]):
                base = f["all"]["levels"][i]
                rep = case["reparent"]["levels"][i]
                engines = level["reparent_after"] - base["mean_rms"]
                lines.append(
                    f"| {name} | {level['ratio']:.0%} ({level['triangles']}) | {float(fraction):.0%} "
                    f"({level['matrices']} of {f['joints']}) | {base['mean_rms']:.4f} | {level['mean_rms']:.4f} | "
                    f"{level['reparent_after']:.4f} | **{_ratio(level['increase'], engines)}** "
                    f"({level['increase']:+.4f} / {engines:+.4f}) | {rep['mean_rms']:.4f} "
                    f"| {_ratio(level['increase'], rep['increase'])} ({level['increase']:+.4f} / {rep['increase']:+.4f}) "
                    f"| {level['influences']} / {base['influences']} "
                    f"| {level['matrices']} / {base['matrices']} | {case['solve']['seconds_joints']:.3f} / "
                    f"{case['reparent']['seconds_joints']:.3f} |")
    lines += ["", "Headline per file, the increases summed over its four cases (solve / engines):"]
    met: list[str] = []
    for name, f in files.items():
        solve = sum(lv["increase"] for c in f["cases"].values() for lv in c["solve"]["levels"])
        engines = sum(lv["reparent_after"] - f["all"]["levels"][i]["mean_rms"]
                      for c in f["cases"].values() for i, lv in enumerate(c["solve"]["levels"]))
        lines.append(f"- {name}: {solve:+.4f} / {engines:+.4f} = **{_ratio(solve, engines)}**")
        if engines > 0 and solve <= 0.5 * engines:
            met.append(name)
    lines.append(f"Files at or under the issue's 0.5: {', '.join(met) or 'none'}.")
    net = sum(c[m]["safety_net_vertices"] for f in files.values() for c in f["cases"].values() for m in c)
    lines += ["", f"Safety net (`JointPlan.on_kept_joints`, weight left on a removed joint): {net} vertices moved "
              "over all runs.", ""]
    if "MakeHuman" in files:
        one, two = random_pose_bound(45.0, 1), random_pose_bound(45.0, 2)
        mh = files["MakeHuman"]
        ratios = [lv["increase"] / (lv["reparent_after"] - mh["all"]["levels"][i]["mean_rms"])
                  for c in mh["cases"].values() for i, lv in enumerate(c["solve"]["levels"])
                  if lv["reparent_after"] > mh["all"]["levels"][i]["mean_rms"]]
        lines += [
            "Why MakeHuman cannot show a large gain: it has no animation, so its example and held-out poses are "
            "independent random rotations of every joint (uniform axis, angle uniform in [0, 45°]). A removed "
            "joint's rotation R is then independent of every kept joint's, and no non-negative, sum-to-one "
            "combination of kept bones predicts it better than its ancestor beyond shrinking toward the mean "
            "rotation E[R] = a·I, a = (1 + 2 E[cos θ]) / 3 = "
            f"{one['a']:.4f} (E[cos θ] = sin(π/4) / (π/4)): a blend of independent bones only adds variance. "
            "Against the ancestor (E|R - I|² = 6(1 - a)) the best squared error is 3(1 - a²), a reduction of at "
            f"most 1 - (1 - a²) / (2(1 - a)) = (1 - a) / 2 = {one['squared']:.1%} ({one['rms']:.1%} in RMS; "
            f"{two['squared']:.1%} / {two['rms']:.1%} for a removed chain of two joints, a²), so solve / engines "
            f"cannot go below about {1 - one['rms']:.2f}-{1 - two['rms']:.2f} on it even with unlimited "
            "examples. Measured: " + ", ".join(f"{r:.2f}" for r in ratios) +
            " (16 examples for 163 independent joints: the re-solve also fits their noise, which the held-out "
            "poses do not repeat). Clip frames move joints together, so there the bound does not hold, but "
            "the per-file headline above shows how much of that the remaining bones actually follow.", ""]
    lines += ["Run seconds (whole simplify of both levels; one run each): " + "; ".join(
        f"{n} all {f['all']['seconds']:.2f}, " + ", ".join(
            f"{float(k):.0%} solve {c['solve']['seconds']:.2f} / reparent inside {c['reparent']['seconds']:.2f}"
            for k, c in f["cases"].items()) for n, f in files.items()), ""]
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

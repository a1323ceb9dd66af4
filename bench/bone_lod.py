"""Bone LOD: held-out error of re-solved weights against reparenting, and of keeping every joint.

    python bench/bone_lod.py                                   # the three files below
    python bench/bone_lod.py --files Knight --samples 2000     # quicker
    python bench/bone_lod.py --files Male_Adult_08 --spread 4  # the ratios again on 4 jittered copies

What a user types, and nothing else: per file ``skinlod lod FILE --ratios 0.25,0.1 --max-joints
B1,B2`` with ``--joint-removal solve`` (the default) and ``reparent``, and without ``--max-joints``
(every joint kept); that is simplify_asset(asset, [1.0, 0.25, 0.1], joint_budgets=[None, B1, B2]).
Budgets: 40,20 of 80 (Male_Adult_08) and of 163 (MakeHuman); the KayKit Knight has 41 joints, 20
of them weighted, so it takes 0.5,0.25 (20 and 10 joints).

Held-out poses, never example poses (the examples are the command's default, anim:16, or
random:16:45 without animation): "clip", 10 frames of the file's clips strictly between the example
frames (skinlod.poses.held_out_split; none for MakeHuman, which has no animation); "random", 10
random poses rotating every joint by up to 30 degrees (seed 7, as bench/defaults.py). "all" pools
both. Error: the mean over the poses of the two-sided RMS surface distance (skinlod.evaluate.
pose_errors) in % of the rest bounding-box diagonal, over the union of the file's skinned meshes
(area-weighted), each level deformed with its own weights.

Columns per level: kept (every joint), solve, reparent (--joint-removal reparent: its own choice of
joints, the ancestor rule before the level's collapses), engines (what engines do: the level made
with every joint, then each removed joint's weight given to its nearest kept ancestor, with the
joints solve keeps), and the ratios of the increases over kept, solve / reparent and solve / engines
("-" where the denominator is not positive). Also per level: joints kept, skinning cost (vertices x
influences), the strengths the cross-validation chose, and the seconds of the joint reduction.

Writes bench/results/bone_lod.json and .md.
"""
from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from common import DATA, REPO, write_results
from quality import union

FILES = {"Male_Adult_08": ("rocketbox/Male_Adult_08.glb", [40, 20]),
         "MakeHuman": ("makehuman/MakeHuman_default_body.glb", [40, 20]),
         "Knight": ("kaykit/Knight.glb", [0.5, 0.25]),
         # Each of the Knight's skinned meshes uses at most 4 of its 41 joints (20 weighted in all), and a
         # mesh's budget counts its own skin: 0.5,0.25 keep every joint a mesh weights. 5,3 remove some.
         "Knight-tight": ("kaykit/Knight.glb", [5, 3])}
RATIOS = [0.25, 0.1]
HELD_CLIP, HELD_RANDOM, RANDOM_ANGLE, RANDOM_SEED = 10, 10, 30.0, 7
METHODS = ("solve", "reparent")
JITTER = 1e-7  # of each mesh's bounding-box diagonal (the noise floor's runs)
ZERO = 1e-6  # an increase (% of the diagonal) below this is no increase: no ratio


def held_out(asset, skin: int) -> dict[str, np.ndarray]:
    from skinlod.poses import held_out_split, random_poses

    out = {}
    if asset.animations:
        out["clip"] = held_out_split(asset, skin, 16, HELD_CLIP)[1].matrices
    out["random"] = random_poses(asset, skin, HELD_RANDOM, RANDOM_ANGLE, seed=RANDOM_SEED).matrices
    out["all"] = np.concatenate(list(out.values()))
    return out


def reparented(joints: np.ndarray, parents, kept) -> np.ndarray:
    """``joints`` with each removed joint replaced by its nearest kept ancestor (LBS sums repeated joints)."""
    keep = np.zeros(len(parents), dtype=bool)
    keep[kept] = True
    heir = np.arange(len(parents))
    for b in range(len(parents)):
        while not keep[heir[b]]:
            heir[b] = parents[heir[b]]
    return heir[joints]


def engines_levels(asset, kept_run, solve_run, n_levels: int) -> dict[int, list]:
    """The engines' order, per mesh: its level made with every joint, then each joint that mesh's
    solve level removed handed to its nearest kept ancestor (LBS sums repeated joints)."""
    from skinlod.skeleton import joint_parents

    out: dict[int, list] = {}
    for full, solved in zip(kept_run.meshes, solve_run.meshes):
        if not full.mesh.is_skinned:
            continue
        parents = joint_parents(asset, full.mesh.skin_index)
        levels = []
        for i in range(n_levels):
            g = full.geometries[i]
            kept = solved.result.levels[i].kept_joints
            joints = g.joints if kept is None else reparented(g.joints, parents, kept)
            levels.append((g.vertices, g.faces, joints, g.weights))
        out[full.mesh.mesh_index] = levels
    return out


def jittered_copy(path: str, seed: int):
    """The file with every vertex moved by JITTER of its mesh's diagonal (seeded): what no user could see."""
    from skinlod.io import read_gltf

    copy = read_gltf(DATA / path)
    rng = np.random.default_rng(seed)
    for m in copy.meshes:  # one offset per position, so that the vertices a seam splits stay welded
        scale = JITTER * float(np.linalg.norm(np.ptp(m.vertices, axis=0)))
        _, at = np.unique(m.vertices, axis=0, return_inverse=True)
        m.vertices[:] = m.vertices + rng.normal(size=(int(at.max()) + 1, 3))[at.ravel()] * scale
    return copy


def skin_levels(run, n_levels: int) -> dict[int, list]:
    return {m.mesh.mesh_index: [(g.vertices, g.faces, g.joints, g.weights) for g in m.geometries[:n_levels]]
            for m in run.meshes if m.mesh.is_skinned}


def measure_file(name: str, args) -> dict:
    from skinlod.bone_lod import skinning_cost
    from skinlod.evaluate import pose_errors
    from skinlod.io import posing, read_gltf
    from skinlod.pipeline import simplify_asset

    path, budgets = FILES[name]
    asset = read_gltf(DATA / path)
    skinned = [m for m in asset.meshes if m.is_skinned]
    skins = sorted({m.skin_index for m in skinned})
    held = {s: held_out(asset, s) for s in skins}
    levels = [1.0, *RATIOS]

    def error(surfaces: dict[int, list], level: int, kind: str) -> float:
        total, area = 0.0, 0.0
        for s in skins:
            meshes = [m for m in skinned if m.skin_index == s]
            original = union([(m.vertices, m.faces, m.joints, m.weights) for m in meshes])
            surface = union([surfaces[m.mesh_index][level] for m in meshes])
            e = pose_errors(original, surface, held[s][kind], samples_per_pose=args.samples, seed=1,
                            rest_pose=posing.bone_matrices(asset, s)).mean_rms
            v, f = original[0], original[1]
            a = float(np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1).sum())
            total += a * e ** 2
            area += a
        return math.sqrt(total / area)

    def options(method: str) -> dict:  # what the command adds for each method
        return {} if method == "kept" else {"joint_budgets": [None, *budgets], "joint_removal": method,
                                            **({"joint_solver": args.solver} if args.solver else {})}

    runs, seconds = {}, {}
    for method in ("kept", *METHODS):
        t0 = time.perf_counter()
        runs[method] = simplify_asset(asset, levels, **options(method))
        seconds[method] = time.perf_counter() - t0
    surfaces = {m: skin_levels(r, len(levels)) for m, r in runs.items()}
    # The noise floor: the kept command on the file with every vertex moved by 1e-7 of the diagonal
    # (nothing a user could see) lands elsewhere by this much; increases below it are not measured.
    jittered = [skin_levels(simplify_asset(jittered_copy(path, seed), levels), len(levels))
                for seed in range(1, args.jitter + 1)]
    surfaces["engines"] = engines_levels(asset, runs["kept"], runs["solve"], len(levels))
    kinds = list(held[skins[0]])
    out = {"file": path, "joints": int(asset.skeletons[skins[0]].bone_count), "budgets": budgets,
           "held_out": {k: int(len(v)) for k, v in held[skins[0]].items()},
           "seconds": {k: round(v, 2) for k, v in seconds.items()}, "levels": []}
    for i, ratio in enumerate(RATIOS, start=1):
        row: dict = {"ratio": ratio, "budget": budgets[i - 1], "errors": {}, "ratios": {}}
        for kind in kinds:
            e = {m: error(surfaces[m], i, kind) for m in ("kept", *METHODS, "engines")}
            row["errors"][kind] = e
            up = {m: e[m] - e["kept"] for m in (*METHODS, "engines")}
            row["ratios"][kind] = {f"solve/{m}": (up["solve"] / up[m] if up[m] > ZERO else None)
                                   for m in ("reparent", "engines")}
            row.setdefault("noise", {})[kind] = max((abs(error(j, i, kind) - e["kept"]) for j in jittered),
                                                    default=None)
        for method in METHODS:
            meshes = [m for m in runs[method].meshes if m.mesh.is_skinned]
            cost = [skinning_cost(m.geometries[i].joints, m.geometries[i].weights, m.result.levels[i].kept_joints,
                                  asset.skeletons[m.mesh.skin_index].bone_count) for m in meshes]
            jl = [lv for m in meshes for lv in [m.result.stats.get("joint_levels", [])] if lv]
            row[method] = {
                "triangles": sum(len(m.geometries[i].faces) for m in meshes),
                "joints_kept": [len(m.result.levels[i].kept_joints) for m in meshes
                                if m.result.levels[i].kept_joints is not None],
                "influences": sum(c["influences"] for c in cost), "matrices": max(c["matrices"] for c in cost),
                "seconds_joints": round(sum(float(m.result.stats.get("seconds_joints", 0.0))
                                            for m in meshes), 3),
                "strengths": [s for levels_ in jl for s in levels_[i].get("removed_strength", [])]
                if method == "solve" else []}
        row["kept_influences"] = sum(int((m.geometries[i].weights > 0).sum()) for m in runs["kept"].meshes
                                     if m.mesh.is_skinned)
        out["levels"].append(row)
        print(f"{name} {ratio:.0%}: " + "; ".join(
            f"{k} kept {v['kept']:.4f} solve {v['solve']:.4f} reparent {v['reparent']:.4f} engines "
            f"{v['engines']:.4f}" for k, v in row["errors"].items()), flush=True)
    # The ratios' spread: the whole comparison again on jittered copies (the same command; the held-out
    # set "all"), seeds apart from the noise floor's.
    for seed in range(101, 101 + args.spread):
        copy = jittered_copy(path, seed)
        spread = {m: skin_levels(simplify_asset(copy, levels, **options(m)), len(levels)) for m in ("kept", *METHODS)}
        ups = [{m: error(spread[m], i, "all") - error(spread["kept"], i, "all") for m in METHODS}
               for i in range(1, len(levels))]
        ratio = [u["solve"] / u["reparent"] if u["reparent"] > ZERO else None for u in ups]
        summed = {m: sum(u[m] for u in ups) for m in METHODS}
        out.setdefault("spread", []).append(
            {"seed": seed, "levels": ratio, "increases": ups,
             "summed": summed["solve"] / summed["reparent"] if summed["reparent"] > ZERO else None})
    for kind in kinds:
        up = {m: sum(r["errors"][kind][m] - r["errors"][kind]["kept"] for r in out["levels"])
              for m in (*METHODS, "engines")}
        out.setdefault("summed", {})[kind] = {"increase": up, **{
            f"solve/{m}": (up["solve"] / up[m] if up[m] > ZERO else None) for m in ("reparent", "engines")}}
    return out


def _r(x) -> str:
    return "-" if x is None else f"{x:.2f}"


def _n(x) -> str:
    return "-" if x is None else f"{x:.4f}"


def markdown(results: dict) -> str:
    lines = ["# Bone LOD (bench/bone_lod.py)", "",
             "`skinlod lod FILE --ratios 0.25,0.1 --max-joints B1,B2` (otherwise defaults) with `--joint-removal "
             "solve` (the default) and `reparent`, against the same command without `--max-joints` (kept). "
             f"Held-out poses: clip = {HELD_CLIP} clip frames between the example frames, random = {HELD_RANDOM} "
             f"random {RANDOM_ANGLE:g}-degree poses (seed {RANDOM_SEED}), all = both. Mean held-out RMS, % of the "
             f"rest bounding-box diagonal, over the file's skinned meshes; {results['samples']} samples per pose. "
             "engines = the kept level with the joints solve removed reparented (the engines' rule after the "
             "fact). Ratios: increase over kept, solve / reparent and solve / engines (at most 1.0 wanted). "
             f"Noise floor: how far the kept level moves when every vertex moves by {JITTER:g} of the diagonal "
             f"(largest of {results['jitter']} runs): increases below it are not measured. Re-solve settings: "
             f"{json.dumps(results['solver']) if results['solver'] else 'the defaults'}.", "",
             "| file | level | joints kept | poses | kept | solve | reparent | engines | **solve / reparent** "
             "| solve / engines | noise floor |",
             "|---|---|---:|---|---:|---:|---:|---:|---:|---:|---:|"]
    for name, f in results["files"].items():
        for row in f["levels"]:
            kept = "/".join(str(k) for k in sorted(set(row["solve"]["joints_kept"]))) or "-"
            for kind, e in row["errors"].items():
                r = row["ratios"][kind]
                lines.append(f"| {name} | {row['ratio']:.0%} ({row['solve']['triangles']} tris) | {kept} of "
                             f"{f['joints']} | {kind} | {e['kept']:.4f} | {e['solve']:.4f} | {e['reparent']:.4f} "
                             f"| {e['engines']:.4f} | **{_r(r['solve/reparent'])}** | {_r(r['solve/engines'])} "
                             f"| {_n(row['noise'][kind])} |")
    lines += ["", "Summed over each file's two levels (increase over kept: solve / reparent / engines; ratios):", ""]
    for name, f in results["files"].items():
        for kind, s in f["summed"].items():
            up = s["increase"]
            lines.append(f"- {name}, {kind}: {up['solve']:+.4f} / {up['reparent']:+.4f} / {up['engines']:+.4f}: "
                         f"solve / reparent **{_r(s['solve/reparent'])}**, solve / engines {_r(s['solve/engines'])}")
    spread = {name: f["spread"] for name, f in results["files"].items() if f.get("spread")}
    if spread:
        lines += ["", f"The ratios' spread: the same comparison (held-out set all) on copies of the file with every "
                  f"vertex moved by {JITTER:g} of the diagonal, one run per seed:", ""]
        for name, runs in spread.items():
            per_level = [[r["levels"][i] for r in runs] for i in range(len(runs[0]["levels"]))]
            shown = "; ".join(f"{ratio:.0%}: " + ", ".join(_r(x) for x in xs) for ratio, xs in zip(RATIOS, per_level))
            lines.append(f"- {name} ({len(runs)} runs): solve / reparent {shown}; summed "
                         + ", ".join(_r(r["summed"]) for r in runs))
    lines += ["", "| file | level | influences solve / reparent / kept | matrices | strengths chosen (index into "
              "the grid; -1 reparented) | joint seconds of the run, solve / reparent | run seconds kept / solve / "
              "reparent |",
              "|---|---|---:|---:|---|---:|---:|"]
    for name, f in results["files"].items():
        for row in f["levels"]:
            chosen = row["solve"]["strengths"]
            hist = ", ".join(f"{g}: {chosen.count(g)}" for g in sorted(set(chosen)))
            lines.append(f"| {name} | {row['ratio']:.0%} | {row['solve']['influences']} / "
                         f"{row['reparent']['influences']} / {row['kept_influences']} | {row['solve']['matrices']} "
                         f"| {hist or '-'} | {row['solve']['seconds_joints']:.3f} / {row['reparent']['seconds_joints']:.3f} "
                         f"| {f['seconds']['kept']:.2f} / {f['seconds']['solve']:.2f} / {f['seconds']['reparent']:.2f} |")
    return "\n".join(lines) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--files", default=",".join(FILES), help="comma-separated: " + ", ".join(FILES))
    parser.add_argument("--samples", type=int, default=5000, help="surface samples per pose")
    parser.add_argument("--jitter", type=int, default=2, help="jittered kept runs for the noise floor (0: none)")
    parser.add_argument("--spread", type=int, default=0,
                        help="jittered copies on which the whole comparison is run again (the ratios' spread)")
    parser.add_argument("--solver", type=json.loads, default=None,
                        help='the re-solve\'s settings as JSON, e.g. \'{"order": "chosen"}\' (skinlod.bone_lod.'
                             'JOINT_SOLVER_KEYS; default: none, the defaults)')
    parser.add_argument("--out", default=str(REPO / "bench" / "results" / "bone_lod.json"))
    args = parser.parse_args()
    names = [n for n in args.files.split(",") if n]
    unknown = [n for n in names if n not in FILES]
    if unknown:
        parser.error(f"unknown file(s) {unknown}; choose from {', '.join(FILES)}")
    results = {"samples": args.samples, "solver": args.solver or {}, "jitter": args.jitter,
               "files": {n: measure_file(n, args) for n in names}}
    write_results(Path(args.out), results, markdown)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Bone LOD's floor: how far below reparenting any weights can go on the held-out poses, for the joints kept.

    python bench/bone_lod_oracle.py                        # Male_Adult_08 and MakeHuman, as bench/bone_lod.py
    python bench/bone_lod_oracle.py --files Male_Adult_08

Issue 26 asks the re-solved weights for at most 0.7x reparenting's held-out error increase summed over
Male_Adult_08's levels. This measures the floor under any method that changes weights only: at full
resolution (no collapse, so the error is the joint removal's alone), with the joints the default run
keeps at each level (``skinlod lod FILE --ratios 0.25,0.1 --max-joints B1,B2``), the error of

  - reparenting: each removed joint's weight to its nearest kept ancestor (the engines' rule);
  - the oracle: per vertex, the weights over the kept joints (non-negative, summing to one, no influence
    cap) that fit the vertex's own positions in the HELD-OUT poses themselves, least squares. No method
    fitted to example poses can predict those poses better, vertex by vertex;

on bench/bone_lod.py's held-out sets (clip frames between the example frames, 10 random 30-degree
poses, both), as two-sided surface RMS in % of the rest diagonal. At a level, whose own error g is
mostly the collapses', a removal that adds j gives an increase of about j^2 / 2g: the ratio of increases
is about the square of the ratio of these errors (the "increase ratio" column).

Writes bench/results/bone_lod_oracle.json and .md.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from bone_lod import FILES, RATIOS, held_out, reparented
from common import DATA, REPO, write_results
from skinlod.evaluate import pose_errors, skin
from skinlod.io import posing, read_gltf
from skinlod.pipeline import simplify_asset
from skinlod.skeleton import joint_parents

ORACLE_FILES = ("Male_Adult_08", "MakeHuman")


def nnls(a: np.ndarray, b: np.ndarray, max_steps: int = 500) -> np.ndarray:
    """(n,) x >= 0 minimising |a x - b| (Lawson-Hanson active set): a (m, n), b (m,)."""
    n = a.shape[1]
    x = np.zeros(n)
    free = np.zeros(n, dtype=bool)
    gradient = a.T @ (b - a @ x)
    for _ in range(max_steps):
        if free.all() or not (gradient[~free] > 1e-12 * max(1.0, float(np.abs(gradient).max()))).any():
            break
        free[int(np.argmax(np.where(free, -np.inf, gradient)))] = True
        while True:
            z = np.zeros(n)
            z[free] = np.linalg.lstsq(a[:, free], b, rcond=None)[0]
            if (z[free] > 0).all():
                break
            shrinking = free & (z <= 0)
            step = float(np.min(x[shrinking] / (x[shrinking] - z[shrinking])))
            x = x + step * (z - x)
            free &= x > 1e-14
        x = z
        gradient = a.T @ (b - a @ x)
    return x


def oracle_weights(vertices, joints, weights, kept: np.ndarray, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per vertex with weight on a removed joint: the simplex weights over ``kept`` that best fit its
    positions in ``poses``; the others keep theirs. Returns (joints, weights), (n, len(kept)) wide."""
    keep = np.zeros(int(poses.shape[1]), dtype=bool)
    keep[kept] = True
    target = skin(vertices, joints, weights, poses)  # (P, n, 3)
    slot = {int(b): i for i, b in enumerate(kept)}
    out_j = np.tile(kept, (len(vertices), 1))
    out_w = np.zeros((len(vertices), len(kept)))
    by_kept = poses[:, kept]  # (P, K, 4, 4)
    for v in range(len(vertices)):
        on = weights[v] > 0
        if keep[joints[v][on]].all():
            for b, w in zip(joints[v][on], weights[v][on]):
                out_w[v, slot[int(b)]] += w
            continue
        # Columns: each kept joint's transform of the rest position, stacked over the poses; the simplex
        # as a heavily weighted row of ones (the sum) on top of the non-negativity.
        cols = np.einsum("pbij,j->pbi", by_kept[..., :3, :3], vertices[v]) + by_kept[..., :3, 3]
        a = cols.transpose(1, 0, 2).reshape(len(kept), -1).T
        row = 1e3 * float(np.abs(a).max())
        x = nnls(np.vstack([a, np.full(len(kept), row)]), np.concatenate([target[:, v].ravel(), [row]]))
        out_w[v] = x / x.sum()
    return out_j, out_w


def measure(name: str, samples: int) -> dict:
    path, budgets = FILES[name]
    asset = read_gltf(DATA / path)
    run = simplify_asset(asset, [1.0, *RATIOS], joint_budgets=[None, *budgets])
    out = {"file": path, "budgets": budgets, "levels": []}
    for m in run.meshes:
        mesh = m.mesh
        if not mesh.is_skinned:
            continue
        held = held_out(asset, mesh.skin_index)
        parents = np.asarray(joint_parents(asset, mesh.skin_index))
        rest = posing.bone_matrices(asset, mesh.skin_index)
        original = (mesh.vertices, mesh.faces, mesh.joints, mesh.weights)
        for i, ratio in enumerate(RATIOS, start=1):
            kept = np.asarray(m.result.levels[i].kept_joints)
            t0 = time.perf_counter()
            oracle = oracle_weights(mesh.vertices, mesh.joints, mesh.weights, kept, held["all"])
            row = {"mesh": mesh.name, "ratio": ratio, "joints_kept": int(len(kept)), "of": int(len(parents)),
                   "seconds_oracle": round(time.perf_counter() - t0, 1), "errors": {}}
            for kind, poses in held.items():
                def error(j, w):
                    return pose_errors(original, (mesh.vertices, mesh.faces, j, w), poses, samples_per_pose=samples,
                                       seed=1, rest_pose=rest).mean_rms
                e_rep = error(reparented(mesh.joints, parents, kept), mesh.weights)
                e_oracle = error(*oracle)
                row["errors"][kind] = {"reparent": e_rep, "oracle": e_oracle, "ratio": e_oracle / e_rep,
                                       "increase_ratio": (e_oracle / e_rep) ** 2}
            out["levels"].append(row)
            print(f"{name} {ratio:.0%} ({len(kept)} joints): " + "; ".join(
                f"{k} reparent {v['reparent']:.4f} oracle {v['oracle']:.4f} ({v['ratio']:.2f}x, increase ~{v['increase_ratio']:.2f}x)"
                for k, v in row["errors"].items()), flush=True)
    return out


def markdown(results: dict) -> str:
    lines = ["# Bone LOD's floor (bench/bone_lod_oracle.py)", "",
             "Full resolution, the joints the default `--max-joints` run keeps per level; error of the joint removal "
             "alone on bench/bone_lod.py's held-out poses (two-sided RMS, % of the rest diagonal). oracle = per-vertex "
             "simplex weights over the kept joints fitted to the held-out poses themselves (set all): what no weights "
             "fitted elsewhere can beat. Increase ratio ~ (oracle / reparent)^2: what the ratio of increases at a "
             "level would be (see the script's docstring).", "",
             "| file | level | joints kept | poses | reparent | oracle | oracle / reparent | increase ratio |",
             "|---|---|---:|---|---:|---:|---:|---:|"]
    for name, r in results["files"].items():
        for row in r["levels"]:
            for kind, e in row["errors"].items():
                lines.append(f"| {name} | {row['ratio']:.0%} | {row['joints_kept']} of {row['of']} | {kind} | "
                             f"{e['reparent']:.4f} | {e['oracle']:.4f} | {e['ratio']:.2f} | {e['increase_ratio']:.2f} |")
    return "\n".join(lines) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--files", default=",".join(ORACLE_FILES), help="comma-separated: " + ", ".join(ORACLE_FILES))
    parser.add_argument("--samples", type=int, default=5000, help="surface samples per pose")
    parser.add_argument("--out", default=str(REPO / "bench" / "results" / "bone_lod_oracle.json"))
    args = parser.parse_args()
    results = {"files": {name: measure(name, args.samples) for name in args.files.split(",")}}
    write_results(Path(args.out), results, markdown)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

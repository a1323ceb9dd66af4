"""bench/defaults.py --part geometry: held-out RMS and worst-pose Hausdorff of the defaults vs three peers.

Whole files are scored (bench/scoring.py): skinned meshes posed by their skin, rigid parts by the joint
that carries them, all together, in % of the file's rest diagonal. Every method simplifies every mesh.
"""
from __future__ import annotations

import hashlib
import statistics
import time

import numpy as np

import peers
import scoring
from common import DATA

PEERS = ("gltfpack", "static-transfer", "meshopt-transfer")
MATCHED = "@default-count"  # a rest-pose peer made at the default's triangle count (where floors kept it above budget)
SUMMARY_RATIOS = ("0.1", "0.05")
MIN_TRIANGLES = 100  # a row counts for the targets when its budget (ratio x the file's triangles) is this many
TARGETS = {"rms_max": 0.7, "rms_median": 0.55, "hausdorff_max": 0.8}


def skinlod_levels(run, n_levels: int) -> list[dict]:
    """Per level, {(kind, mesh index): arrays} of a simplify_asset run."""
    return [{("skinned" if m.mesh.is_skinned else "rigid", m.mesh.mesh_index):
             (m.geometries[i].vertices, m.geometries[i].faces, m.geometries[i].joints, m.geometries[i].weights)
             for m in run.meshes} for i in range(n_levels)]


def diagonal(vertices: np.ndarray) -> float:
    return float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0))) if len(vertices) else 0.0


def mesh_hausdorff(mesh, vertices, faces, samples: int = 5000) -> float:
    """Rest-pose two-sided Hausdorff distance of a level of ``mesh``, in % of the mesh's own diagonal."""
    from skinlod.evaluate import surface_distance

    d = surface_distance((mesh.vertices, mesh.faces), (vertices, faces), samples=samples)
    return 100.0 * d["max"] / max(diagonal(mesh.vertices), 1e-300)


def with_ratios(entry: dict, variants, ratios) -> None:
    """Each variant's RMS and worst-pose Hausdorff over the better peer's in that column (the lowest of
    the peers that land within GLTFPACK_SLACK x the budget). Where the error floors kept the default
    above that (``matched``), its peers are the rest-pose ones made at its own triangle count."""
    for r in map(str, ratios):
        budget = float(r) * entry["input_triangles"]
        for variant in variants:
            row = entry["methods"][variant].get(r)
            if row is None:
                continue
            names, limit = PEERS, budget
            if variant == "default" and r in entry.get("matched", {}):
                names, limit = [p + MATCHED for p in PEERS if p + MATCHED in entry["methods"]], row["triangles"]
                row["peers_at"] = "the default's triangle count"
            rows = {p: entry["methods"][p][r] for p in names if r in entry["methods"].get(p, {})
                    and entry["methods"][p][r]["triangles"] <= peers.GLTFPACK_SLACK * limit}
            if not rows:
                continue
            for column, key in (("mean_rms", "vs_best_peer"), ("worst_hausdorff", "hausdorff_vs_best_peer")):
                best = min(rows, key=lambda p: rows[p][column])
                row[key] = row[column] / rows[best][column]
                row[key.replace("vs_best_peer", "best_peer")] = best


def unique_scores(scorer: scoring.Scorer, levels: dict) -> dict:
    """scorer.score over the distinct surfaces of ``levels`` ((method, ratio) -> arrays); the same per key."""
    digest = {key: hashlib.sha1(b"".join(np.ascontiguousarray(a).tobytes() for a in surface)).hexdigest()
              for key, surface in levels.items()}
    first = {}
    for key, d in digest.items():
        first.setdefault(d, key)
    scores = scorer.score({d: levels[key] for d, key in first.items()})
    return {key: scores[d] for key, d in digest.items()}


def geometry(names: list[str], files: dict, ratios: list[float], variants: list[str], samples: int,
             run_variant) -> dict:
    from skinlod.io import read_gltf

    results = {}
    for name in names:
        path = DATA / files[name]
        asset = read_gltf(path)
        t0 = time.perf_counter()
        scene = scoring.file_scene(asset)
        original = scoring.soup(scoring.asset_parts(scene, asset))
        scorer = scoring.Scorer(scene, original, samples=samples)
        entry: dict = {"input_triangles": int(len(original[1])), "held_out_poses": scene.n_poses,
                       "skinned_meshes": len(asset.meshes),
                       "rigid_parts": sum(len(m.node_indices) for m in asset.rigid_meshes if len(m.faces)),
                       "methods": {}, "per_mesh_hausdorff": {}, "seconds": {}, "report": {}}
        levels: dict[tuple[str, float], scoring.Arrays] = {}
        for variant in variants:
            # one run per ratio, as `skinlod simplify --ratio R` makes each row (a chain of levels from one
            # run can differ where the floors or the budget passes move triangles between meshes)
            t = time.perf_counter()
            for r in ratios:
                run = run_variant(asset, [r], variant)
                levels[variant, r] = scoring.soup(scoring.asset_parts(scene, asset, skinlod_levels(run, 1)[0]))
                for m in run.meshes:
                    entry["per_mesh_hausdorff"].setdefault(variant, {}).setdefault(m.mesh.name, []).append(
                        round(mesh_hausdorff(m.mesh, m.geometries[0].vertices, m.geometries[0].faces), 3))
                entry["report"].setdefault(variant, {})[str(r)] = run.report
            entry["seconds"][variant] = time.perf_counter() - t
        budget = entry["input_triangles"]
        matched = {r: len(levels["default", r][1]) for r in ratios if ("default", r) in levels
                   and len(levels["default", r][1]) > peers.GLTFPACK_SLACK * r * budget}
        entry["matched"] = {str(r): n for r, n in matched.items()}
        for method, make in (("static-transfer", peers.static_transfer_levels),
                             ("meshopt-transfer", peers.meshopt_transfer_levels)):
            t = time.perf_counter()
            for r, level in zip(ratios, make(asset, ratios)):
                levels[method, r] = scoring.soup(scoring.asset_parts(scene, asset, level))
            for r, level in zip(matched, make(asset, [n / budget for n in matched.values()])):
                levels[method + MATCHED, r] = scoring.soup(scoring.asset_parts(scene, asset, level))
            entry["seconds"][method] = time.perf_counter() - t
        entry["meshopt"] = {"package": peers.meshopt_version(), "call": "meshopt_simplify(indices, positions, "
                            "target_index_count=3 x round(ratio x triangles))", **peers.MESHOPT_OPTIONS}
        t = time.perf_counter()
        packed = peers.gltfpack_levels(path, ratios, asset, scene, entry["input_triangles"])
        entry["seconds"]["gltfpack"] = time.perf_counter() - t
        if isinstance(packed, dict):
            for r in ratios:
                levels["gltfpack", r] = scoring.soup(packed[r][0])
            entry["gltfpack_flags"] = {str(r): packed[r][1] for r in ratios}
        else:
            entry["gltfpack"] = packed
        t = time.perf_counter()
        scores = unique_scores(scorer, levels)
        entry["seconds"]["scoring"] = time.perf_counter() - t
        for (method, r), surface in levels.items():
            s = scores[method, r]
            worst = int(np.argmax(s["hausdorff"]))
            entry["methods"].setdefault(method, {})[str(r)] = {
                "triangles": int(len(surface[1])), "mean_rms": float(s["rms"].mean()),
                "worst_rms": float(s["rms"].max()), "mean_hausdorff": float(s["hausdorff"].mean()),
                "worst_hausdorff": float(s["hausdorff"][worst]), "worst_hausdorff_pose": scene.labels[worst]}
        with_ratios(entry, variants, ratios)
        entry["seconds"] = {k: round(v, 2) for k, v in entry["seconds"].items()}
        entry["seconds"]["total"] = round(time.perf_counter() - t0, 2)
        results[name] = entry
        print(name, f"{scene.n_poses} poses", {m: {r: (round(v["mean_rms"], 4), round(v["worst_hausdorff"], 3),
                                                       v["triangles"]) for r, v in row.items()}
                                               for m, row in entry["methods"].items()}, entry["seconds"], flush=True)
    return results


def summary(geometry_results: dict, variant: str = "default") -> dict:
    """The issue's targets over the rows at SUMMARY_RATIOS whose budget is at least MIN_TRIANGLES."""
    rows, left_out = [], []
    for name, entry in geometry_results.items():
        for r in SUMMARY_RATIOS:
            row = entry["methods"].get(variant, {}).get(r)
            if row is None:
                continue
            budget = float(r) * entry["input_triangles"]
            item = {"file": name, "ratio": r, "budget": int(round(budget)), "triangles": row["triangles"],
                    "rms": row["mean_rms"], "worst_hausdorff": row["worst_hausdorff"],
                    "rms_ratio": row.get("vs_best_peer"), "rms_peer": row.get("best_peer"),
                    "hausdorff_ratio": row.get("hausdorff_vs_best_peer"), "hausdorff_peer": row.get("hausdorff_best_peer"),
                    "peers_at": row.get("peers_at", "the budget"),
                    # the error floors kept the level above the budget the peers are held to
                    "over_budget": row["triangles"] > peers.GLTFPACK_SLACK * budget}
            (rows if budget >= MIN_TRIANGLES and item["rms_ratio"] is not None else left_out).append(item)
    out: dict = {"variant": variant, "rows": rows, "left_out": left_out, "targets": TARGETS,
                 "min_triangles": MIN_TRIANGLES}
    if rows:
        rms = [x["rms_ratio"] for x in rows]
        haus = [x["hausdorff_ratio"] for x in rows]
        out.update({"rms_ratio_max": max(rms), "rms_ratio_median": statistics.median(rms),
                    "hausdorff_ratio_max": max(haus),
                    "met": {"rms_max": max(rms) <= TARGETS["rms_max"],
                            "rms_median": statistics.median(rms) <= TARGETS["rms_median"],
                            "hausdorff_max": max(haus) <= TARGETS["hausdorff_max"]}})
    return out


def _f(x, spec=".2f") -> str:
    return "" if x is None else format(x, spec)


def markdown(results: dict) -> list[str]:
    lines = ["## Geometry: held-out RMS and worst-pose Hausdorff (% of the rest diagonal), vs the better peer", "",
             "Whole files (skinned meshes by their skin, rigid parts by their joint). Ratios: the method's value "
             "over the lowest peer's in that column (peers within 1.25 x the budget).", ""]
    info = next((e["meshopt"] for e in results["geometry"].values() if "meshopt" in e), None)
    if info:
        lines += [f"meshopt-transfer: {info['package']}, {info['call']}, target_error {info['target_error']}, "
                  f"options {info['options']}; closest-point weights, 4 influences.", ""]
    lines += ["| file | ratio | method | triangles | RMS | / best peer | worst-pose Hausdorff | / best peer | worst pose |",
              "|---|---:|---|---:|---:|---:|---:|---:|---|"]
    for name, entry in results["geometry"].items():
        for method, row in entry["methods"].items():
            for r, v in row.items():
                lines.append(f"| {name} | {float(r):g} | {method} | {v['triangles']} | {v['mean_rms']:.4f} | "
                             f"{_f(v.get('vs_best_peer'))} | {v['worst_hausdorff']:.3f} | "
                             f"{_f(v.get('hausdorff_vs_best_peer'))} | {v.get('worst_hausdorff_pose', '')} |")
    lines.append("")
    s = results.get("geometry_summary")
    if s and s.get("rows"):
        lines += [f"### Targets ({s['variant']}, rows at 10 % and 5 % with a budget of at least {s['min_triangles']} "
                  "triangles)", "",
                  "| file | ratio | budget | triangles | RMS ratio (peer) | Hausdorff ratio (peer) |",
                  "|---|---:|---:|---:|---:|---:|"]
        for x in s["rows"] + s["left_out"]:
            left = (" (left out)" if x in s["left_out"] else "") + (" (over budget: peers at its count)" if x.get("over_budget") else "")
            lines.append(f"| {x['file']}{left} | {x['ratio']} | {x['budget']} | {x['triangles']} | "
                         f"{_f(x['rms_ratio'])} ({x['rms_peer'] or '-'}) | "
                         f"{_f(x['hausdorff_ratio'])} ({x['hausdorff_peer'] or '-'}) |")
        t, met = s["targets"], s["met"]
        lines += ["", f"- RMS ratio max {s['rms_ratio_max']:.2f} (target <= {t['rms_max']}: "
                      f"{'met' if met['rms_max'] else 'missed'})",
                  f"- RMS ratio median {s['rms_ratio_median']:.2f} (target <= {t['rms_median']}: "
                  f"{'met' if met['rms_median'] else 'missed'})",
                  f"- worst Hausdorff ratio {s['hausdorff_ratio_max']:.2f} (target <= {t['hausdorff_max']}: "
                  f"{'met' if met['hausdorff_max'] else 'missed'})", ""]
    return lines


def print_summary(s: dict) -> None:
    for x in s["rows"] + s["left_out"]:
        print(f"{x['file']:22s} {x['ratio']:>5s} budget {x['budget']:5d} tris {x['triangles']:5d}  RMS ratio "
              f"{_f(x['rms_ratio']):>5s} ({x['rms_peer']})  Hausdorff ratio {_f(x['hausdorff_ratio']):>5s} "
              f"({x['hausdorff_peer']}){'  [left out]' if x in s['left_out'] else ''}"
              f"{'  [over budget: peers at its count]' if x.get('over_budget') else ''}")
    if s.get("rows"):
        print(f"RMS ratio max {s['rms_ratio_max']:.3f} median {s['rms_ratio_median']:.3f}; "
              f"worst Hausdorff ratio {s['hausdorff_ratio_max']:.3f}; met: {s['met']}")

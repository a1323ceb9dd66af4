"""The defaults on real assets (issue 10): what `skinlod simplify IN -o OUT --ratio R` gives with no flag.

    python bench/defaults.py --part geometry      # held-out RMS: default vs gltfpack -si and rest QEM + transfer
    python bench/defaults.py --part texture       # share of the surface displaced > 4 texels (CesiumMan, Fox)
    python bench/defaults.py --part shading       # RobotExpressive: faceting and per-mesh Hausdorff per level
    python bench/defaults.py --part geometry --files Fox --variants default,hard-seams

geometry: on CesiumMan, Fox, Male_Adult_08, male_base_mesh and MakeHuman at 10 % and 5 %. Held-out poses
(never example poses): 10 frames per clip (at (i + 0.25) / 10 of each clip; the examples sit at the
centres of 16 equal parts of all clips) plus 10 random poses of up to 30 degrees (seed 7; the examples of
files without animation are random poses of up to 45 degrees, seed 0). Each level deformed with its own
weights, two-sided surface RMS (area samples, exact point-triangle distance; skinlod.evaluate.pose_errors)
in % of the rest bounding-box diagonal, averaged over the poses; a file's number is over the union of its
skinned meshes. Peers: gltfpack -si R (tools/node_modules/gltfpack, unquantized, the whole file), and
rest-pose QEM (OpenMesh DecimaterT + ModQuadricT, skinlod._core.stock_decimate) with every new vertex
skinned by closest-point transfer from the original surface, 4 influences (skinlod.baselines).
gltfpack -si alone keeps its seams and stops far above the budget on these files (the Fox at 418 of
576 triangles whatever the ratio); where it lands above 1.25 x the budget, -si R -sa is taken instead
(recorded per ratio), so that the peers are compared at the same triangle count.
"ratio" = default / the better peer (target <= 0.8). Per mesh: rest-pose two-sided Hausdorff in % of that
mesh's own bounding-box diagonal.

texture: bench/texture_displacement.py on the written files (default, --method static with the new
defaults and with --hard-seams as it was before them, gltfpack -si).

shading: RobotExpressive at 50 / 25 / 10 %, every mesh (skinned and rigid): the mean angle between each
written corner normal and its own face's normal (degrees), the rest-pose Hausdorff distance in % of the
mesh's own diagonal, the share of faces turned over against their source face, and the run's notes.

Results: bench/results/defaults.json and .md (a part's run replaces its own entries).
"""
from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from common import DATA, REPO, write_results
from quality import gltfpack_levels, union

FILES = {
    "CesiumMan": "khronos/CesiumMan.glb",
    "Fox": "khronos/Fox.glb",
    "Male_Adult_08": "rocketbox/Male_Adult_08.glb",
    "male_base_mesh": "orange_juice_games/male_base_mesh.glb",
    "MakeHuman": "makehuman/MakeHuman_default_body.glb",
    "RobotExpressive": "threejs/RobotExpressive.glb",
}
GEOMETRY_FILES = ["CesiumMan", "Fox", "Male_Adult_08", "male_base_mesh", "MakeHuman"]
TEXTURE_FILES = ["CesiumMan", "Fox"]
# simplify_asset options of the variants a run can compare ("default" is no option at all).
VARIANTS = {
    "default": {},
    "hard-seams": {"hard_seams": True},
    "ignore-seams": {"seams": False},
    "static": {"method": "static"},
    "static-hard": {"method": "static", "hard_seams": True},  # --method static as it was (issue 10's reference)
    "smooth-normals": {"normals": "smooth"},
    "no-refit": {"refit": False},  # the levels as the greedy run leaves them (issue 28's refit off)
}
FRAMES_PER_CLIP = 10
RANDOM_POSES, RANDOM_ANGLE, RANDOM_SEED = 10, 30.0, 7
GLTFPACK_SLACK = 1.25


def held_out_poses(asset, skin: int) -> np.ndarray:
    """(P, B, 4, 4): 10 frames per clip that moves the skin, plus 10 random 30-degree poses."""
    from skinlod.io import posing
    from skinlod.poses import random_poses

    pairs = [(c.index, c.start + (i + 0.25) / FRAMES_PER_CLIP * c.duration)
             for c in asset.animations if c.duration > 0 for i in range(FRAMES_PER_CLIP)]
    parts = [random_poses(asset, skin, RANDOM_POSES, RANDOM_ANGLE, seed=RANDOM_SEED).matrices]
    if pairs:
        frames = posing.skin_matrices(asset, skin, pairs)
        moving = np.abs(frames - posing.bone_matrices(asset, skin)[None]).max(axis=(1, 2, 3)) > 1e-9
        parts.insert(0, frames[moving])
    return np.concatenate(parts)


def run_variant(asset, ratios, variant: str):
    from skinlod.pipeline import simplify_asset

    return simplify_asset(asset, ratios, **VARIANTS[variant])


def skin_levels(asset, run, n_levels: int) -> dict[int, list[tuple]]:
    """skin -> per level the union (v, f, j, w) of that skin's simplified skinned meshes."""
    out: dict[int, list[tuple]] = {}
    for skin in sorted({m.skin_index for m in asset.meshes}):
        lods = [m for m in run.meshes if m.mesh.skin_index == skin]
        out[skin] = [union([(g.vertices, g.faces, g.joints, g.weights) for g in (m.geometries[i] for m in lods)])
                     for i in range(n_levels)]
    return out


def static_transfer_levels(asset, ratios) -> dict[int, list[tuple]]:
    """Rest-pose QEM (OpenMesh stock decimater) + closest-point weight transfer, 4 influences."""
    from skinlod import _core
    from skinlod.baselines import transfer_weights

    out: dict[int, list[tuple]] = {}
    for skin in sorted({m.skin_index for m in asset.meshes}):
        per_level = []
        for r in ratios:
            parts = []
            for m in (m for m in asset.meshes if m.skin_index == skin):
                level = _core.stock_decimate(m.vertices, m.faces, max(1, int(round(r * len(m.faces)))))
                j, w = transfer_weights(m.vertices, m.faces, m.joints, m.weights, level["vertices"], 4)
                parts.append((level["vertices"], level["faces"], j, w))
            per_level.append(union(parts))
        out[skin] = per_level
    return out


def gltfpack_peer(path: Path, ratios, asset, triangles: int):
    """ratio -> (gltfpack's skins, flags): ``-si R``, or ``-si R -sa`` where -si alone stops above
    GLTFPACK_SLACK x the budget (it keeps its UV seams and borders: the Fox stops at 418 of 576
    triangles, CesiumMan at 1,186 of 4,672 at any ratio), so that the peer is at the same count."""
    plain = gltfpack_levels(path, ratios, asset, aggressive=False)
    if isinstance(plain, str):
        return plain
    out = {}
    for r in ratios:
        count = sum(len(level[1]) for level in plain[r].values())
        if count <= GLTFPACK_SLACK * r * triangles:
            out[r] = (plain[r], "-si")
            continue
        aggressive = gltfpack_levels(path, [r], asset, aggressive=True)
        if isinstance(aggressive, str):
            return aggressive
        out[r] = (aggressive[r], "-si -sa")
    return out


def diagonal(vertices: np.ndarray) -> float:
    return float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0))) if len(vertices) else 0.0


def mesh_hausdorff(mesh, vertices, faces, samples: int = 5000) -> float:
    """Rest-pose two-sided Hausdorff distance of a level of ``mesh``, in % of the mesh's own diagonal."""
    from skinlod.evaluate import surface_distance

    d = surface_distance((mesh.vertices, mesh.faces), (vertices, faces), samples=samples)
    return 100.0 * d["max"] / max(diagonal(mesh.vertices), 1e-300)


def geometry(names: list[str], ratios: list[float], variants: list[str], samples: int) -> dict:
    from skinlod.evaluate import pose_errors
    from skinlod.io import posing, read_gltf

    results = {}
    for name in names:
        path = DATA / FILES[name]
        asset = read_gltf(path)
        skins = sorted({m.skin_index for m in asset.meshes})
        originals = {s: union([(m.vertices, m.faces, m.joints, m.weights) for m in asset.meshes if m.skin_index == s])
                     for s in skins}
        held = {s: held_out_poses(asset, s) for s in skins}
        entry: dict = {"input_triangles": int(sum(len(m.faces) for m in asset.meshes)),
                       "held_out_poses": int(len(held[skins[0]])), "methods": {}, "per_mesh_hausdorff": {}}
        methods: dict[str, dict[int, list]] = {}
        seconds = {}
        for variant in variants:
            t0 = time.perf_counter()
            run = run_variant(asset, ratios, variant)
            seconds[variant] = time.perf_counter() - t0
            methods[variant] = skin_levels(asset, run, len(ratios))
            entry["per_mesh_hausdorff"][variant] = {
                m.mesh.name: [round(mesh_hausdorff(m.mesh, g.vertices, g.faces), 3) for g in m.geometries]
                for m in run.meshes}
            entry.setdefault("report", {})[variant] = run.report
        methods["static-transfer"] = static_transfer_levels(asset, ratios)
        packed = gltfpack_peer(path, ratios, asset, entry["input_triangles"])
        if isinstance(packed, dict):
            methods["gltfpack"] = {s: [packed[r][0].get(s) for r in ratios] for s in skins}
            entry["gltfpack_flags"] = {str(r): packed[r][1] for r in ratios}
        else:
            entry["gltfpack"] = packed
        for method, levels in methods.items():
            row = {}
            for i, r in enumerate(ratios):
                rms, area, tris = 0.0, 0.0, 0
                for s in skins:
                    surface = levels[s][i]
                    if surface is None:
                        break
                    e = pose_errors(originals[s], surface, held[s], samples_per_pose=samples, seed=1,
                                    rest_pose=posing.bone_matrices(asset, s))
                    a = float(np.sum(np.linalg.norm(np.cross(*(originals[s][0][originals[s][1][:, k]]
                                                              - originals[s][0][originals[s][1][:, 0]]
                                                              for k in (1, 2))), axis=1)))
                    rms += a * e.mean_rms ** 2
                    area += a
                    tris += len(surface[1])
                else:
                    row[str(r)] = {"mean_rms": math.sqrt(rms / area), "triangles": tris}
            entry["methods"][method] = row
        for variant in variants:
            for r in map(str, ratios):
                # a peer counts where it lands near the budget (gltfpack -sa stops at 104 triangles on the Fox)
                budget = float(r) * entry["input_triangles"]
                peers = [entry["methods"][p][r]["mean_rms"] for p in ("gltfpack", "static-transfer")
                         if r in entry["methods"].get(p, {})
                         and entry["methods"][p][r]["triangles"] <= GLTFPACK_SLACK * budget]
                if peers and r in entry["methods"][variant]:
                    entry["methods"][variant][r]["vs_best_peer"] = entry["methods"][variant][r]["mean_rms"] / min(peers)
        entry["seconds"] = {k: round(v, 2) for k, v in seconds.items()}
        results[name] = entry
        print(name, {m: {r: (round(v["mean_rms"], 4), round(v.get("vs_best_peer", 0), 2), v["triangles"])
                         for r, v in row.items()} for m, row in entry["methods"].items()}, flush=True)
    return results


def write_level(asset, run, level: int, path: Path) -> None:
    from skinlod.io import write_gltf

    write_gltf(asset, path, {m.mesh.mesh_index: m.geometries[level] for m in run.meshes},
               normals=run.writer_normals(), normal_weighting="angle")  # as the CLI writes


def gltfpack_file(source: Path, ratio: float, out: Path, triangles: int) -> str | None:
    """gltfpack -si R on the file (-si R -sa where -si alone stops above GLTFPACK_SLACK x the budget);
    the flags used, or None when gltfpack is not there or failed."""
    import shutil
    import subprocess

    from quality import GLTFPACK
    from skinlod.io import read_gltf

    node = shutil.which("node")
    if node is None or not GLTFPACK.exists():
        return None
    for flags in (["-si", str(ratio)], ["-si", str(ratio), "-sa"]):
        proc = subprocess.run([node, str(GLTFPACK), "-i", str(source), "-o", str(out), *flags, "-noq"],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            return None
        if sum(len(m.faces) for m in read_gltf(out).meshes) <= GLTFPACK_SLACK * ratio * triangles:
            break
    return " ".join(f for f in flags if f.startswith("-"))


def texture(names: list[str], ratios: list[float], variants: list[str]) -> dict:
    from skinlod.io import read_gltf
    from texture_displacement import texture_displacement

    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            path = DATA / FILES[name]
            asset = read_gltf(path)
            entry = {}
            for variant in variants:
                run = run_variant(asset, ratios, variant)
                entry[variant] = {}
                for i, r in enumerate(ratios):
                    out = Path(tmp) / f"{name}_{variant}_{i}.glb"
                    write_level(asset, run, i, out)
                    entry[variant][str(r)] = texture_displacement(path, out)
            entry["gltfpack"] = {}
            for r in ratios:
                out = Path(tmp) / f"{name}_gltfpack_{r}.glb"
                flags = gltfpack_file(path, r, out, sum(len(m.faces) for m in asset.meshes))
                if flags:
                    entry["gltfpack"][str(r)] = {**texture_displacement(path, out), "flags": flags}
            results[name] = entry
            print(name, {v: {r: round(100 * x["share_above_4"], 1) for r, x in row.items()} for v, row in entry.items()},
                  flush=True)
    return results


def faceting(mesh) -> float:
    """Mean angle (degrees) between each corner's NORMAL and its own face's normal (non-degenerate faces)."""
    normals = mesh.wedge_attributes.get("NORMAL")
    if normals is None:
        return math.nan
    tri = mesh.vertices[mesh.faces]
    face_normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(face_normal, axis=1)
    ok = length > 1e-12 * max(diagonal(mesh.vertices), 1e-300) ** 2
    unit = face_normal[ok] / length[ok, None]
    corner = normals[mesh.face_wedges[ok]]
    corner = corner / np.maximum(np.linalg.norm(corner, axis=2, keepdims=True), 1e-300)
    cosine = np.clip(np.einsum("fkd,fd->fk", corner, unit), -1.0, 1.0)
    return float(np.degrees(np.arccos(cosine)).mean())


def flipped_share(mesh, level) -> float:
    """Area share of a level's faces whose normal points against their source face's (rest pose)."""
    def normals(v, f):
        return np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])

    new = normals(level.vertices, level.faces)
    old = normals(mesh.vertices, mesh.faces)[level.source_face]
    area = np.linalg.norm(new, axis=1)
    return float(area[np.einsum("fd,fd->f", new, old) < 0].sum() / max(area.sum(), 1e-300))


def shading(ratios: list[float], variants: list[str]) -> dict:
    from skinlod.io import read_gltf

    path = DATA / FILES["RobotExpressive"]
    asset = read_gltf(path)
    results = {"input_faceting": {m.name: round(faceting(m), 3) for m in asset.all_meshes}}
    with tempfile.TemporaryDirectory() as tmp:
        for variant in variants:
            run = run_variant(asset, ratios, variant)
            entry = {"triangles": run.file_triangle_counts(), "report": run.report, "levels": []}
            for i, r in enumerate(ratios):
                out = Path(tmp) / f"robot_{variant}_{i}.glb"
                write_level(asset, run, i, out)
                written = {m.mesh_index: m for m in read_gltf(out).all_meshes}
                meshes = {}
                for lods in run.meshes:
                    g = lods.geometries[i]
                    meshes[lods.mesh.name] = {
                        "triangles": int(len(g.faces)), "input": int(len(lods.mesh.faces)),
                        "faceting_deg": round(faceting(written[lods.mesh.mesh_index]), 3),
                        "hausdorff_pct": round(mesh_hausdorff(lods.mesh, g.vertices, g.faces), 3),
                        "flipped": round(flipped_share(lods.mesh, lods.result.levels[i]), 4)}
                entry["levels"].append({"ratio": r, "meshes": meshes,
                                        "max_faceting_deg": max(v["faceting_deg"] for v in meshes.values()),
                                        "max_hausdorff_pct": max(v["hausdorff_pct"] for v in meshes.values())})
                print(variant, r, entry["levels"][-1]["max_faceting_deg"], entry["levels"][-1]["max_hausdorff_pct"],
                      flush=True)
            results[variant] = entry
    return results


def markdown(results: dict) -> str:
    lines = []
    if "geometry" in results:
        lines += ["## Geometry: held-out RMS (% of diagonal), default vs the better peer", "",
                  "| file | ratio | method | triangles | RMS | / best peer |", "|---|---:|---|---:|---:|---:|"]
        for name, entry in results["geometry"].items():
            for method, row in entry["methods"].items():
                for r, v in row.items():
                    ratio = f"{v['vs_best_peer']:.2f}" if "vs_best_peer" in v else ""
                    lines.append(f"| {name} | {float(r):g} | {method} | {v['triangles']} | {v['mean_rms']:.4f} | {ratio} |")
        lines.append("")
    if "texture" in results:
        lines += ["## Texture: surface displaced > 4 texels (median, p95 in texels)", "",
                  "| file | ratio | method | > 4 texels | median | p95 |", "|---|---:|---|---:|---:|---:|"]
        for name, entry in results["texture"].items():
            for method, row in entry.items():
                for r, v in row.items():
                    lines.append(f"| {name} | {float(r):g} | {method} | {100 * v['share_above_4']:.1f} % | "
                                 f"{v['median']:.2f} | {v['p95']:.1f} |")
        lines.append("")
    if "shading" in results:
        lines += ["## RobotExpressive: faceting (deg) and Hausdorff (% of own diagonal), worst mesh per level", "",
                  "| variant | ratio | triangles | max faceting | max Hausdorff | worst mesh |", "|---|---:|---:|---:|---:|---|"]
        for variant, entry in results["shading"].items():
            if variant == "input_faceting":
                continue
            for level, tris in zip(entry["levels"], entry["triangles"]):
                worst = max(level["meshes"], key=lambda k: level["meshes"][k]["hausdorff_pct"])
                lines.append(f"| {variant} | {level['ratio']:g} | {tris} | {level['max_faceting_deg']:.2f} | "
                             f"{level['max_hausdorff_pct']:.1f} | {worst} |")
        lines.append("")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--part", choices=["geometry", "texture", "shading"], required=True)
    ap.add_argument("--files", help="comma-separated names (default: the part's files)")
    ap.add_argument("--ratios", help="default 0.1,0.05 (geometry), 0.25,0.1 (texture), 0.5,0.25,0.1 (shading)")
    ap.add_argument("--variants", default="default", help=f"comma-separated of {', '.join(VARIANTS)}")
    ap.add_argument("--samples", type=int, default=10000, help="surface samples per pose (geometry)")
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "defaults.json")
    args = ap.parse_args()
    variants = args.variants.split(",")
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        ap.error(f"unknown variants {unknown}")
    ratios = [float(x) for x in args.ratios.split(",")] if args.ratios else None
    t0 = time.perf_counter()
    if args.part == "geometry":
        names = args.files.split(",") if args.files else GEOMETRY_FILES
        part = geometry(names, ratios or [0.1, 0.05], variants, args.samples)
    elif args.part == "texture":
        names = args.files.split(",") if args.files else TEXTURE_FILES
        part = texture(names, ratios or [0.25, 0.1], variants + [v for v in ("static", "static-hard") if v not in variants])
    else:
        part = shading(ratios or [0.5, 0.25, 0.1], variants)
    previous = {}
    if args.out.exists():
        import json

        previous = json.loads(args.out.read_text()).get(args.part, {})
    merged = {**previous, **part} if args.part != "shading" else part
    write_results(args.out, {args.part: merged}, markdown, keep_others=True)
    print(f"{time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

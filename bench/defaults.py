"""The defaults on real assets (issue 10): what `skinlod simplify IN -o OUT --ratio R` gives with no flag.

    python bench/defaults.py --part geometry      # held-out RMS and worst-pose Hausdorff: default vs the peers
    python bench/defaults.py --part texture       # share of the surface displaced > 4 texels (CesiumMan, Fox and the low-poly game characters)
    python bench/defaults.py --part shading       # RobotExpressive: faceting and per-mesh Hausdorff per level
    python bench/defaults.py --part geometry --files Fox --variants default,hard-seams

geometry: on CesiumMan, Fox, Male_Adult_08, male_base_mesh, MakeHuman and the low-poly game characters
(KayKit Knight, Quaternius Mech_George, Kenney character-female-a) at 10 % and 5 % of the file's
triangles, each ratio by its own run (what `skinlod simplify --ratio R` writes). Held-out poses (never
example poses, bench/scoring.py): 10 frames per clip (at (i + 0.25) / 10
of each clip, a single-key clip once; the examples sit at the centres of 16 equal parts of all clips) plus
10 random poses of up to 30 degrees (seed 7; the examples of files without animation are random poses of
up to 45 degrees, seed 0). Each level deformed with its own weights; per pose the two-sided surface RMS
and the two-sided Hausdorff distance (area samples on both posed surfaces plus their vertices, exact
point-triangle distance), in % of the file's rest bounding-box diagonal; RMS averaged over the poses,
Hausdorff the worst pose's.
Files with rigid parts (the Knight's shields, swords, helmet and cape, parented to joints) are scored
whole, as ``skinlod evaluate``'s whole-file rows: every skinned mesh posed by its skin and every rigid
part by the joint that carries it, all in one surface against the level's. Every method simplifies
every mesh, skinned and rigid, and is scored on the same meshes.
Peers: gltfpack -si R (tools/node_modules/gltfpack, unquantized, the whole file); rest-pose QEM (OpenMesh
DecimaterT + ModQuadricT, skinlod._core.stock_decimate, "static-transfer"); meshoptimizer's
meshopt_simplify (PyPI meshoptimizer, what gltfpack and Godot build on; index target 3 x round(R x the
mesh's triangles), target error 1.0, no option flags: "meshopt-transfer"). The last two run per mesh on
the reader's welded positions and give every new vertex closest-point weights from the original surface,
4 influences (skinlod.baselines.transfer_weights); see bench/peers.py.
gltfpack -si alone keeps its seams and stops far above the budget on these files (the Fox at 418 of
576 triangles whatever the ratio); where it lands above 1.25 x the budget, -si R -sa is taken instead
(recorded per ratio), so that the peers are compared at the same triangle count.
Ratios: a variant's RMS over the better peer's (the lowest RMS among the peers within 1.25 x the
budget), and its worst-pose Hausdorff over the better peer's in that column. Where the error floors keep
the default above 1.25 x the budget (the Knight: 1,304 triangles at 10 % and 5 %), its peers are the two
rest-pose ones made again at its own triangle count ("...@default-count"), not those at the budget. The summary takes the rows
at 10 % and 5 % whose budget is at least 100 triangles (targets of issue 28: RMS ratio <= 0.7 in every
row, median <= 0.55; Hausdorff ratio <= 0.8 in every row). Per mesh: rest-pose two-sided Hausdorff in %
of that mesh's own bounding-box diagonal.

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

import defaults_geometry
from common import DATA, REPO, write_results
from defaults_geometry import diagonal, mesh_hausdorff
from peers import GLTFPACK_SLACK

FILES = {
    "CesiumMan": "khronos/CesiumMan.glb",
    "Fox": "khronos/Fox.glb",
    "Male_Adult_08": "rocketbox/Male_Adult_08.glb",
    "male_base_mesh": "orange_juice_games/male_base_mesh.glb",
    "MakeHuman": "makehuman/MakeHuman_default_body.glb",
    "RobotExpressive": "threejs/RobotExpressive.glb",
    "Knight": "kaykit/Knight.glb",
    "Mech_George": "quaternius/Mech_George.glb",
    "Kenney_female_a": "kenney/mini_characters/character-female-a.glb",
}
GEOMETRY_FILES = ["CesiumMan", "Fox", "Male_Adult_08", "male_base_mesh", "MakeHuman", "Knight", "Mech_George",
                  "Kenney_female_a"]
TEXTURE_FILES = ["CesiumMan", "Fox", "Knight", "Mech_George", "Kenney_female_a"]
# simplify_asset options of the variants a run can compare ("default" is no option at all).
VARIANTS = {
    "default": {},
    "hard-seams": {"hard_seams": True},
    "ignore-seams": {"seams": False},
    "static": {"method": "static"},
    "static-hard": {"method": "static", "hard_seams": True},  # --method static as it was (issue 10's reference)
    "smooth-normals": {"normals": "smooth"},
    "no-refit": {"refit": False},  # --no-refit: the levels as the greedy run leaves them
}


def run_variant(asset, ratios, variant: str):
    from skinlod.pipeline import simplify_asset

    return simplify_asset(asset, ratios, **VARIANTS[variant])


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
        lines += defaults_geometry.markdown(results)
    if "texture" in results:
        lines += ["## Texture: surface displaced > 4 texels (median, mean, p95 in texels)", "",
                  "| file | ratio | method | > 4 texels | median | mean | p95 |", "|---|---:|---|---:|---:|---:|---:|"]
        for name, entry in results["texture"].items():
            for method, row in entry.items():
                for r, v in row.items():
                    mean = f"{v['mean']:.2f}" if "mean" in v else "-"  # runs before the mean was kept
                    lines.append(f"| {name} | {float(r):g} | {method} | {100 * v['share_above_4']:.1f} % | "
                                 f"{v['median']:.2f} | {mean} | {v['p95']:.1f} |")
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
        part = defaults_geometry.geometry(names, FILES, ratios or [0.1, 0.05], variants, args.samples, run_variant)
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
    written = {args.part: merged}
    if args.part == "geometry":
        written["geometry_summary"] = defaults_geometry.summary(merged)
        defaults_geometry.print_summary(written["geometry_summary"])
    write_results(args.out, written, markdown, keep_others=True)
    print(f"{time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Attributes in the collapse cost: what they buy (renders, morph targets) and what they cost (geometry, time).

    python bench/attributes.py                         # textures (CesiumMan, Fox) and morphs (RobotExpressive)
    python bench/attributes.py --part morphs --morph-weights 0,0.25,1,4
    python bench/attributes.py --part textures --ratios 0.25,0.1
    python bench/attributes.py --part scale            # a 107k-triangle textured character: time per stage

Every level is made by `skinlod.pipeline.simplify_asset` (what the CLI runs: 16 example frames, seams
kept), written to .glb and read back, so the numbers are those of the files a user gets.

textures: per configuration (attribute mode, UV weight), the textured render of the level against the
original's (numpy rasteriser, unlit base colour, 320 px, mean |difference| in 8-bit levels over the
pixels both cover) in the rest pose and at 30 % / 70 % of clip 0; the held-out geometric error (32
frames between the examples, mean RMS in % of the diagonal); the UV distortion at the corners
(skinlod.attributes.uv_distortion, in UV units); the seam edges left without their twin; decimate time.

scale: MakeHuman subdiv1 with planar UVs (the file has none) through simplify_asset per attribute mode:
the seconds of the whole call and of the core.

morphs: per MORPH weight (each morph target counts like that many example poses), on the meshes with
morph targets: the surface error of the level deformed by each target at weight 1 against the
deformed original (two-sided RMS, % of the diagonal, bind space), the rest error, the held-out skinned
error, and the decimate time.

Writes bench/results/attributes.json and attributes.md.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from skinlod.io import posing
from common import DATA, REPO, write_results

TEXTURED = {"CesiumMan": "khronos/CesiumMan.glb", "Fox": "khronos/Fox.glb"}
MORPHED = {"RobotExpressive": "threejs/RobotExpressive.glb"}
# (label, simplify_asset options): the CLI default, the UV cost with solved values, attribute-blind.
TEXTURE_CONFIGS = [
    ("interpolate", {"attributes": "interpolate"}),
    ("solved 0.1", {"attributes": "solved"}),
    ("solved 0.3", {"attributes": "solved", "attribute_weights": {"TEXCOORD_0": 0.3, "COLOR_0": 0.3}}),
    ("blind", {"seams": False}),
]


def held_out_error(asset, run, level: int, held) -> float:
    """Area-weighted held-out RMS over the simplified skinned meshes (per pose, then the mean)."""
    from skinlod.evaluate import pose_errors

    total, area = 0.0, 0.0
    for lods in run.meshes:
        mesh = lods.mesh
        if not mesh.is_skinned:
            continue
        g = lods.geometries[level]
        e = pose_errors((mesh.vertices, mesh.faces, mesh.joints, mesh.weights), (g.vertices, g.faces, g.joints, g.weights),
                        held[mesh.skin_index].matrices, samples_per_pose=4000, seed=1,
                        rest_pose=posing.bone_matrices(asset, mesh.skin_index))
        a = _area(mesh.vertices, mesh.faces)
        total += a * np.mean(np.asarray(e.rms) ** 2)
        area += a
    return float(np.sqrt(total / area))


def _area(v: np.ndarray, f: np.ndarray) -> float:
    a, b, c = (v[f[:, i]] for i in range(3))
    return float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())


def held_out_poses(asset) -> dict:
    from skinlod.poses import held_out_split

    return {s: held_out_split(asset, s, 16, 32, seed=0)[1] for s in {m.skin_index for m in asset.meshes}}


def textures(names: list[str], ratios: list[float], folder: Path) -> dict:
    from skinlod.attributes import seam_check, uv_distortion
    from skinlod.io import read_gltf, write_gltf
    from skinlod.pipeline import simplify_asset
    from skinlod.render import reference_views

    out = {}
    for name in names:
        asset = read_gltf(DATA / TEXTURED[name])
        mesh = asset.meshes[0]
        views = reference_views(asset, mesh)
        held = held_out_poses(asset)
        rows = {}
        for label, options in TEXTURE_CONFIGS:
            t0 = time.perf_counter()
            run = simplify_asset(asset, ratios, **options)
            seconds = time.perf_counter() - t0
            per_ratio = {}
            for i, ratio in enumerate(ratios):
                geometry = run.meshes[0].geometries[i]
                path = folder / f"{name}_{label.replace(' ', '_')}_{ratio}.glb"
                write_gltf(asset, path, {mesh.mesh_index: geometry})
                lod = read_gltf(path)
                lod_mesh = lod.meshes[0]
                renders = views.compare(lod, lod_mesh)
                uv = uv_distortion(mesh, geometry)
                level = run.meshes[0].result.levels[i]
                seams = seam_check(mesh, geometry, level.source_face)
                per_ratio[str(ratio)] = {
                    "triangles": int(len(geometry.faces)),
                    "render_diff": [round(float(d["mean_abs_diff"]), 3) for d in renders],
                    "silhouette_iou": [round(float(d["silhouette_iou"]), 4) for d in renders],
                    "held_out_rms": round(held_out_error(asset, run, i, held), 5),
                    "uv_distortion_mean": round(float(uv.mean), 6), "uv_distortion_max": round(float(uv.max), 6),
                    "seam_edges": int(seams.seam_edges), "seam_edges_twinned": int(seams.twinned),
                }
            rows[label] = {"decimate_seconds": round(seconds, 3), "ratios": per_ratio}
            line = "  ".join(f"{r}: render {np.mean(v['render_diff']):.2f} geo {v['held_out_rms']:.4f} "
                             f"uv {v['uv_distortion_mean']:.4f}" for r, v in per_ratio.items())
            print(f"{name:10s} {label:12s} {seconds:6.2f} s  {line}", flush=True)
        out[name] = rows
    return out


def with_planar_uvs(source: Path, out: Path) -> Path:
    """``source`` with a TEXCOORD_0 projected on its xy bounding box (MakeHuman has none): a large
    textured character for the timing of the attribute stages. Written with pygltflib."""
    import pygltflib

    from skinlod.io import read_gltf

    mesh = read_gltf(source).meshes[0]
    v = mesh.vertices[mesh.wedge_vertex]
    lo, hi = v.min(axis=0), v.max(axis=0)
    uv = ((v[:, :2] - lo[:2]) / (hi[:2] - lo[:2])).astype(np.float32)
    gltf = pygltflib.GLTF2().load(str(source))
    blob = bytearray(gltf.binary_blob())
    offset = (len(blob) + 3) // 4 * 4
    blob += bytes(offset - len(blob)) + uv.tobytes()
    gltf.bufferViews.append(pygltflib.BufferView(buffer=0, byteOffset=offset, byteLength=uv.nbytes, target=34962))
    gltf.accessors.append(pygltflib.Accessor(bufferView=len(gltf.bufferViews) - 1, componentType=5126,
                                             count=len(uv), type="VEC2"))
    for primitive in gltf.meshes[mesh.mesh_index].primitives:
        primitive.attributes.TEXCOORD_0 = len(gltf.accessors) - 1
    gltf.buffers[0].byteLength = len(blob)
    gltf.set_binary_blob(bytes(blob))
    gltf.save_binary(str(out))
    return out


def scale(ratios: list[float], folder: Path) -> dict:
    """simplify_asset on MakeHuman subdiv1 (107k triangles) with planar UVs, per attribute mode:
    the whole call and the core's part (the rest is the corners' attributes and the level geometry)."""
    from skinlod.io import read_gltf
    from skinlod.pipeline import simplify_asset

    path = with_planar_uvs(DATA / "makehuman/derived/MakeHuman_default_body_subdiv1.glb", folder / "uv_subdiv1.glb")
    asset = read_gltf(path)
    out = {}
    for mode in ("copy", "interpolate", "solved"):
        t0 = time.perf_counter()
        run = simplify_asset(asset, ratios, attributes=mode)
        total = time.perf_counter() - t0
        core = sum(m.result.stats["seconds_setup"] + m.result.stats["seconds_decimate"] for m in run.meshes)
        out[mode] = {"seconds": round(total, 3), "core_seconds": round(core, 3),
                     "triangles": [int(len(g.faces)) for g in run.meshes[0].geometries]}
        print(f"scale {mode:12s} {total:6.2f} s (core {core:.2f} s) -> {out[mode]['triangles']}", flush=True)
    return out


def _soup(vertices: np.ndarray, faces: np.ndarray, face_wedges: np.ndarray, deltas: np.ndarray | None):
    corners = vertices[faces].reshape(-1, 3).copy()
    if deltas is not None:
        corners += np.nan_to_num(deltas[face_wedges.ravel()])
    return corners, np.arange(len(corners)).reshape(-1, 3)


def morphs(names: list[str], ratios: list[float], weights: list[float], folder: Path) -> dict:
    from skinlod.api import bounding_diagonal
    from skinlod.evaluate import surface_distance
    from skinlod.io import read_gltf, write_gltf
    from skinlod.pipeline import simplify_asset

    out = {}
    for name in names:
        asset = read_gltf(DATA / MORPHED[name])
        held = held_out_poses(asset)
        rows = {}
        for w in weights:
            t0 = time.perf_counter()
            run = simplify_asset(asset, ratios, attribute_weights={"MORPH": w})
            seconds = time.perf_counter() - t0
            per_ratio = {}
            for i, ratio in enumerate(ratios):
                path = folder / f"{name}_morph{w}_{ratio}.glb"
                write_gltf(asset, path, {m.mesh.mesh_index: m.geometries[i] for m in run.meshes})
                lod = read_gltf(path)
                meshes = []
                for original in asset.all_meshes:
                    if not original.morph_targets:
                        continue
                    simplified = next(m for m in lod.all_meshes if m.mesh_index == original.mesh_index)
                    diagonal = bounding_diagonal(original.vertices, original.faces)

                    def err(target):
                        a = _soup(original.vertices, original.faces, original.face_wedges,
                                  None if target is None else original.morph_targets[target]["POSITION"])
                        b = _soup(simplified.vertices, simplified.faces, simplified.face_wedges,
                                  None if target is None else simplified.morph_targets[target]["POSITION"])
                        return 100.0 * surface_distance(a, b, samples=20000, rng=1)["rms"] / diagonal

                    targets = [round(err(t), 4) for t in range(len(original.morph_targets))]
                    meshes.append({"mesh": original.name, "triangles": int(len(simplified.faces)),
                                   "rest_rms": round(err(None), 4), "morph_rms": targets})
                per_ratio[str(ratio)] = {"meshes": meshes, "held_out_rms": round(held_out_error(asset, run, i, held), 5)}
            rows[str(w)] = {"decimate_seconds": round(seconds, 3), "ratios": per_ratio}
            line = "  ".join(f"{r}: morph {np.mean([np.mean(m['morph_rms']) for m in v['meshes']]):.3f} "
                             f"rest {np.mean([m['rest_rms'] for m in v['meshes']]):.3f} "
                             f"geo {v['held_out_rms']:.4f}" for r, v in per_ratio.items())
            print(f"{name:16s} MORPH {w:<5g} {seconds:6.2f} s  {line}", flush=True)
        out[name] = rows
    return out


def _table(title: str, columns: list[str]) -> list[str]:
    return [f"## {title}", "", "| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]


def markdown(results: dict) -> str:
    lines = ["# Attributes in the collapse cost (bench/attributes.py)", ""]
    for name, rows in results.get("textures", {}).items():
        lines += _table(f"{name}: render difference (rest, 30 %, 70 % of clip 0; 8-bit levels), held-out RMS "
                        "(% diag), UV distortion (mean / max, UV units), seams twinned",
                        ["configuration", "ratio", "triangles", "render diff", "held-out RMS", "UV distortion", "seams",
                         "decimate s"])
        for label, row in rows.items():
            for ratio, v in row["ratios"].items():
                lines.append(f"| {label} | {ratio} | {v['triangles']} | {', '.join(f'{d:.2f}' for d in v['render_diff'])} "
                             f"| {v['held_out_rms']:.4f} | {v['uv_distortion_mean']:.4f} / {v['uv_distortion_max']:.4f} "
                             f"| {v['seam_edges_twinned']}/{v['seam_edges']} | {row['decimate_seconds']:.2f} |")
        lines.append("")
    if "scale" in results:
        lines += _table("MakeHuman subdiv1 (107k triangles) with planar UVs, levels 50/25/10 %: simplify_asset "
                        "seconds", ["attributes", "total", "core", "attributes + level geometry"])
        for mode, row in results["scale"].items():
            lines.append(f"| {mode} | {row['seconds']:.2f} | {row['core_seconds']:.2f} | "
                         f"{row['seconds'] - row['core_seconds']:.2f} |")
        lines.append("")
    for name, rows in results.get("morphs", {}).items():
        lines += _table(f"{name}: morph targets at weight 1 vs the morphed original (RMS % diag, per target), "
                        "rest RMS, held-out skinned RMS",
                        ["MORPH weight", "ratio", "mesh", "triangles", "per-target RMS", "rest RMS",
                         "held-out RMS (all skinned)", "decimate s"])
        for w, row in rows.items():
            for ratio, v in row["ratios"].items():
                for m in v["meshes"]:
                    lines.append(f"| {w} | {ratio} | {m['mesh']} | {m['triangles']} | "
                                 f"{', '.join(f'{x:.3f}' for x in m['morph_rms'])} | {m['rest_rms']:.3f} | "
                                 f"{v['held_out_rms']:.4f} | {row['decimate_seconds']:.2f} |")
        lines.append("")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--part", choices=["textures", "morphs", "scale", "all"], default="all")
    ap.add_argument("--files", default="", help="comma-separated names (default: every file of the part)")
    ap.add_argument("--ratios", default="0.25,0.1")
    ap.add_argument("--morph-ratios", default="0.5,0.25,0.1")
    ap.add_argument("--morph-weights", default="0,0.25,1,4")
    ap.add_argument("--scale-ratios", default="0.5,0.25,0.1")
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "attributes.json")
    args = ap.parse_args()
    if not DATA.exists():
        print(f"no data at {DATA} (set SKINLOD_DATA)", file=sys.stderr)
        return 2
    chosen = [s for s in args.files.split(",") if s]
    results: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        if args.part in ("textures", "all"):
            names = [n for n in TEXTURED if not chosen or n in chosen]
            results["textures"] = textures(names, [float(r) for r in args.ratios.split(",")], Path(tmp))
        if args.part in ("morphs", "all"):
            names = [n for n in MORPHED if not chosen or n in chosen]
            results["morphs"] = morphs(names, [float(r) for r in args.morph_ratios.split(",")],
                                       [float(w) for w in args.morph_weights.split(",")], Path(tmp))
        if args.part in ("scale", "all"):
            results["scale"] = scale([float(r) for r in args.scale_ratios.split(",")], Path(tmp))
    write_results(args.out, results, markdown, keep_others=args.part != "all")  # a part replaces its own entry
    return 0


if __name__ == "__main__":
    sys.exit(main())

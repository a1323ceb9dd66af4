"""Seconds per LOD chain inside Blender (the add-on's operator) against the command line, same files and settings.

    python bench/blender.py                     # CesiumMan and Male_Adult_08, ratios 0.5,0.25,0.1, 3 runs
    python bench/blender.py --repeat 5 --ratios 0.5,0.1

Blender: the glTF file imported with Blender's importer (not timed), then "Generate Skinned LODs" timed
as a user sees it (bake the actions, simplify, measure the error shown in the panel, create the
objects), in one bpy process per file; the stages are timed once more with skinlod.blender.lods.
Command line: ``skinlod lod FILE --ratios ...`` in a fresh process per run (start-up included), and its
own stage total (--timings-json). Both: medians. Also the triangle counts and held-out errors of both
chains (32 frames between the 16 example frames, 10,000 samples per pose). Writes
bench/results/blender.json and .md.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import DATA, REPO, write_results

FILES = {"CesiumMan": "khronos/CesiumMan.glb", "Male_Adult_08": "rocketbox/Male_Adult_08.glb"}


def inside_blender(path: Path, ratios: str, repeat: int, out: Path) -> None:
    """Runs in the bpy subprocess."""
    t0 = time.perf_counter()
    import bpy
    import numpy as np

    bpy_seconds = time.perf_counter() - t0
    sys.path.insert(0, str(REPO / "blender"))
    import skinlod_lod
    from skinlod.blender.asset import LodSettings, parse_levels
    from skinlod.blender.lods import LodJob, held_out_poses
    from skinlod.blender.scene import deformed_meshes
    from skinlod.evaluate import pose_errors

    skinlod_lod.register()
    operator, stages, errors, triangles = [], {}, [], []
    for run in range(repeat + 1):  # the last run is the stage-by-stage one
        bpy.ops.wm.read_homefile(use_empty=True)
        bpy.ops.import_scene.gltf(filepath=str(path))
        scene = bpy.context.scene
        source = deformed_meshes(list(scene.objects))[0]
        for obj in scene.objects:
            obj.select_set(obj == source)
        if run < repeat:
            scene.skinlod_lod.ratios = ratios
            t0 = time.perf_counter()
            bpy.ops.object.skinlod_generate_lods()
            operator.append(time.perf_counter() - t0)
            continue
        job = LodJob.read(source, LodSettings(levels=parse_levels(ratios, False)), scene)
        job.simplify()
        job.write(scene)
        stages = job.seconds
        triangles = job.triangles
        poses = held_out_poses(job.asset, 32)
        for name in job.lod_names:
            obj = bpy.data.objects[name]
            bones = job.bone_names
            index = {b: i for i, b in enumerate(bones)}
            n = len(obj.data.vertices)
            co = np.array([v.co for v in obj.data.vertices], dtype=np.float64)
            obj.data.calc_loop_triangles()
            faces = np.array([t.vertices[:] for t in obj.data.loop_triangles], dtype=np.int64)
            joints, weights = np.zeros((n, 4), dtype=np.int64), np.zeros((n, 4))
            for v in obj.data.vertices:
                for k, g in enumerate(v.groups):
                    joints[v.index, k], weights[v.index, k] = index[obj.vertex_groups[g.group].name], g.weight
            errors.append(float(pose_errors(job.asset.meshes[0], (co, faces, joints, weights), poses).mean_rms))
    out.write_text(json.dumps({"bpy_import": bpy_seconds, "operator": operator, "stages": stages,
                               "triangles": triangles, "held_out_rms_percent": errors}))


def command_line(path: Path, ratios: str, repeat: int, tmp: Path) -> dict:
    exe = shutil.which("skinlod") or str(Path(sys.executable).with_name("skinlod"))
    from skinlod.evaluate import pose_errors
    from skinlod.io import read_gltf
    from skinlod.poses import held_out_split

    wall, total = [], []
    for _ in range(repeat):
        timings = tmp / "timings.json"
        t0 = time.perf_counter()
        subprocess.run([exe, "lod", str(path), "-o", str(tmp / "out.glb"), "--ratios", ratios, "-q",
                        "--timings-json", str(timings)], check=True)
        wall.append(time.perf_counter() - t0)
        total.append(json.loads(timings.read_text())["seconds"]["total"])
    original = read_gltf(path)
    mesh = original.meshes[0]
    poses = held_out_split(original, mesh.skin_index, 16, 32)[1].matrices
    triangles, errors = [], []
    for i in range(1, len(ratios.split(",")) + 1):
        level = read_gltf(tmp / f"out_LOD{i}.glb").meshes[0]
        triangles.append(len(level.faces))
        errors.append(float(pose_errors(mesh, (level.vertices, level.faces, level.joints, level.weights),
                                        poses).mean_rms))
    return {"wall": wall, "stages_total": total, "triangles": triangles, "held_out_rms_percent": errors}


def markdown(results: dict) -> str:
    lines = [f"# LOD chains inside Blender vs the command line (ratios {results['ratios']}, medians of "
             f"{results['repeat']} runs; 2 shared cores, timings perturbed by other work)", "",
             "| file | Blender operator (s) | bake / simplify / error / objects (s) | CLI command (s) | CLI stages (s) "
             "| bpy import (s) | triangles Blender / CLI | held-out RMS % Blender / CLI |",
             "|---|---:|---|---:|---:|---:|---|---|"]
    for name, r in results["files"].items():
        b, c = r["blender"], r["cli"]
        s = b["stages"]
        stages = " / ".join(f"{s.get(k, 0):.2f}" for k in ("read", "simplify", "evaluate", "write"))
        lines.append(f"| {name} | {statistics.median(b['operator']):.2f} | {stages} | {statistics.median(c['wall']):.2f} "
                     f"| {statistics.median(c['stages_total']):.2f} | {b['bpy_import']:.1f} "
                     f"| {'/'.join(map(str, b['triangles']))} / {'/'.join(map(str, c['triangles']))} "
                     f"| {', '.join(f'{e:.4f}' for e in b['held_out_rms_percent'])} / "
                     f"{', '.join(f'{e:.4f}' for e in c['held_out_rms_percent'])} |")
    lines += ["", "Blender operator: bake the actions (frame_set per key), run the pipeline, measure the error the "
              "panel shows (8 held-out frames, 4,000 samples), create the objects. CLI command: a fresh "
              "process (Python start-up and imports included) reading and writing .glb files.", ""]
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ratios", default="0.5,0.25,0.1")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "blender.json")
    ap.add_argument("--inside", type=Path, help=argparse.SUPPRESS)
    ap.add_argument("--inside-out", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.inside is not None:
        inside_blender(args.inside, args.ratios, args.repeat, args.inside_out)
        return 0
    results = {"ratios": args.ratios, "repeat": args.repeat, "files": {}}
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        env = {**os.environ, "BLENDER_USER_RESOURCES": str(tmp / "blender_user")}
        for name, relative in FILES.items():
            path = DATA / relative
            inside = tmp / f"{name}.json"
            subprocess.run([sys.executable, __file__, "--inside", str(path), "--inside-out", str(inside),
                            "--ratios", args.ratios, "--repeat", str(args.repeat)], check=True, env=env,
                           stdout=subprocess.DEVNULL)
            results["files"][name] = {"blender": json.loads(inside.read_text()),
                                      "cli": command_line(path, args.ratios, args.repeat, tmp)}
    write_results(args.out, results, markdown)
    print(markdown(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""``skinlod demo``: the whole product on the project's own procedural creature.

1. builds the creature (about 7,000 triangles, 20 bones, an animation clip) and writes it as glTF;
2. reads it back like any user file and takes 16 example frames of its animation;
3. makes an LOD chain (100 / 50 / 25 / 10 / 5 %) in one decimation run, writes one file per level
   and one file with all levels (level 0 plus MSFT_lod levels);
4. measures every level on held-out poses (animation frames between the examples, and random poses)
   against the static-QEM baseline, validates the files with the Khronos validator when available,
   and writes ``report.md`` / ``report.json`` next to the files.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

from skinlod import characters
from skinlod.errors import SkinlodError
from skinlod.evaluate import pose_errors
from skinlod.files import FileGuard
from skinlod.io import read_gltf, write_gltf
from skinlod.io.character_export import write_character_glb
from skinlod.io.validator import ValidatorUnavailable, validate
from skinlod.pipeline import simplify_asset
from skinlod.poses import held_out_split, random_poses, union

RATIOS = [1.0, 0.5, 0.25, 0.1, 0.05]


def run_demo(output: Path, quiet: bool = False) -> int:
    say = (lambda *a: None) if quiet else print
    output = Path(output)
    output.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()

    source = write_character_glb(characters.creature(), output / "creature.glb")
    asset = read_gltf(source)
    mesh = asset.meshes[0]
    say(f"built {source}: {len(mesh.faces)} triangles, {len(mesh.vertices)} vertices, "
        f"{asset.skeletons[mesh.skin_index].bone_count} bones, animation '{asset.animations[0].name}'")

    examples, held_frames = held_out_split(asset, mesh.skin_index, 16, 16)
    held_out = union(held_frames, random_poses(asset, mesh.skin_index, 16, max_angle_deg=35.0, seed=101))
    spec = "anim:16"  # the same 16 frames held_out_split took as examples

    runs = {}
    for method in ("skinlod", "static"):
        runs[method] = simplify_asset(asset, RATIOS, poses=spec, method=method)
    chain = runs["skinlod"]
    assert chain.pose_labels[mesh.skin_index] == examples.labels

    paths = [output / f"creature_LOD{i}.glb" for i in range(len(RATIOS))]
    replacements = chain.replacements()
    guard = FileGuard()  # every file of the demo written once, never over the creature it read
    for i, path in enumerate(paths):
        write_gltf(asset, path, {k: [v[i]] for k, v in replacements.items()}, layout="replace", guard=guard)
    single = output / "creature_lods.glb"
    write_gltf(asset, single, replacements, layout="lod_siblings", guard=guard)

    original = (mesh.vertices, mesh.faces, mesh.joints, mesh.weights)
    rows = []
    for i, ratio in enumerate(RATIOS):
        row = {"level": i, "ratio": ratio}
        for method, run in runs.items():
            g = run.meshes[0].geometries[i]
            errors = pose_errors(original, (g.vertices, g.faces, g.joints, g.weights), held_out.matrices)
            row[f"{method}_triangles"] = int(len(g.faces))
            row[f"{method}_rms_percent"] = float(errors.mean_rms)
            row[f"{method}_max_percent"] = float(errors.mean_max)
        rows.append(row)

    validation = _validate(paths + [single], say)
    report = {
        "character": {"triangles": int(len(mesh.faces)), "vertices": int(len(mesh.vertices)),
                      "bones": int(asset.skeletons[mesh.skin_index].bone_count)},
        "example_poses": examples.labels,
        "held_out_poses": held_out.labels,
        "levels": rows,
        "files": [str(p) for p in paths + [single]],
        "validator": validation,
        "seconds": round(time.perf_counter() - t_start, 2),
        "seconds_decimate_skinlod": round(chain.seconds["decimate"], 3),
    }
    guard.write_text(output / "report.json", json.dumps(report, indent=2))
    guard.write_text(output / "report.md", _markdown(report))
    say(_markdown(report))
    return 0


def _validate(paths: list[Path], say) -> dict[str, str]:
    """Validator verdict per file name; without the validator, one line says how to get it (no verdicts)."""
    out = {}
    for path in paths:
        try:
            result = validate(path)
        except ValidatorUnavailable as exc:  # optional: the demo's result does not depend on it
            say(f"files not validated: {exc}")
            return {}
        except SkinlodError as exc:  # a validator that fails on one file says so for that file only
            out[path.name] = f"validator failed ({exc})"
            continue
        out[path.name] = f"{result['errors']} errors, {result['warnings']} warnings"
    return out


def _markdown(report: dict) -> str:
    c = report["character"]
    lines = [
        "# skinlod demo: procedural creature",
        "",
        f"{c['triangles']} triangles, {c['vertices']} vertices, {c['bones']} bones; "
        f"{len(report['example_poses'])} example frames, {len(report['held_out_poses'])} held-out poses "
        "(frames between the examples and random joint rotations).",
        "",
        "Mean over held-out poses of the two-sided surface distance to the deformed original, "
        "in % of the bounding-box diagonal (RMS / Hausdorff):",
        "",
        "| LOD | ratio | triangles | skinlod RMS | static RMS | skinlod / static | skinlod max | static max |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in report["levels"]:
        ratio = r["skinlod_rms_percent"] / r["static_rms_percent"] if r["static_rms_percent"] > 0 else float("nan")
        lines.append(
            f"| {r['level']} | {r['ratio']:g} | {r['skinlod_triangles']} | {r['skinlod_rms_percent']:.4f} | "
            f"{r['static_rms_percent']:.4f} | {ratio:.2f} | {r['skinlod_max_percent']:.3f} | {r['static_max_percent']:.3f} |"
        )
    verdicts = report["validator"]
    lines += ["", "Files:" if verdicts else "Files (not validated):"]
    lines += [f"- {f}: {verdicts[Path(f).name]}" if Path(f).name in verdicts else f"- {f}" for f in report["files"]]
    lines += ["", f"Total {report['seconds']} s (decimation {report['seconds_decimate_skinlod']} s)."]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":  # pragma: no cover
    import sys

    sys.exit(run_demo(Path(sys.argv[1] if len(sys.argv) > 1 else "demo_out")))

"""Which example poses to simplify with: the file's clips alone, or the clips plus random poses.

    python bench/pose_sets.py                    # Fox, CesiumMan, Male_Adult_08 at 25 % and 10 %
    python bench/pose_sets.py --ratios 0.1

The example sets are pose specs as the CLI takes them (``--poses``): 16 clip frames (the default),
16 frames + 4 or 8 random poses (45 degrees, seed 0), 12 frames + 4 random. Every level is measured
on two test sets: 32 held-out clip frames (between the example times) and 32 random poses (45 degrees,
seed 1000, never an example), mean RMS in % of the rest diagonal (skinlod.evaluate.pose_errors).
The clips say what the character plays in this file; random poses stand for what a game adds
(other clips, IK, ragdoll). Writes bench/results/pose_sets.json and .md.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from skinlod.io import posing
from common import DATA, REPO, write_results

FILES = {"Fox": "khronos/Fox.glb", "CesiumMan": "khronos/CesiumMan.glb", "Male_Adult_08": "rocketbox/Male_Adult_08.glb"}
SPECS = ["anim:16", "anim:16+random:4:45:0", "anim:16+random:8:45:0", "anim:12+random:4:45:0"]


def measure(name: str, ratios: list[float]) -> dict:
    import skinlod
    from skinlod.evaluate import pose_errors
    from skinlod.io import read_gltf
    from skinlod.poses import held_out_split, parse_pose_spec, random_poses

    asset = read_gltf(DATA / FILES[name])
    mesh = asset.meshes[0]
    skin = mesh.skin_index
    tests = {"frames": held_out_split(asset, skin, 16, 32, seed=0)[1], "random": random_poses(asset, skin, 32, 45.0, 1000)}
    original = (mesh.vertices, mesh.faces, mesh.joints, mesh.weights)
    out: dict = {}
    for spec in SPECS:
        examples = parse_pose_spec(spec, asset, skin)
        result = skinlod.simplify(*original, examples.matrices, levels=ratios)
        out[spec] = {}
        for ratio, level in zip(ratios, result.levels):
            simplified = (level.vertices, level.faces, level.joints, level.weights)
            out[spec][str(ratio)] = {
                test: round(pose_errors(original, simplified, poses.matrices, samples_per_pose=3000, seed=1,
                                        rest_pose=posing.bone_matrices(asset, skin)).mean_rms, 5)
                for test, poses in tests.items()}
            row = out[spec][str(ratio)]
            print(f"{name:14s} {spec:24s} {ratio:5g}  frames {row['frames']:.4f}  random {row['random']:.4f}", flush=True)
    return out


def markdown(results: dict) -> str:
    lines = ["# Example pose sets (bench/pose_sets.py): held-out clip frames / random poses, mean RMS % diag", "",
             "| file | ratio | " + " | ".join(SPECS) + " |", "|---|---|" + "---|" * len(SPECS)]
    for name, table in results.items():
        for ratio in next(iter(table.values())):
            base = table[SPECS[0]][ratio]
            cells = []
            for spec in SPECS:
                row = table[spec][ratio]
                change = "" if spec == SPECS[0] else (f" ({100 * (row['frames'] / base['frames'] - 1):+.0f} % / "
                                                     f"{100 * (row['random'] / base['random'] - 1):+.0f} %)")
                cells.append(f"{row['frames']:.4f} / {row['random']:.4f}{change}")
            lines.append(f"| {name} | {ratio} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--files", default=",".join(FILES))
    ap.add_argument("--ratios", default="0.25,0.1")
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "pose_sets.json")
    args = ap.parse_args()
    if not DATA.exists():
        print(f"no data at {DATA} (set SKINLOD_DATA)", file=sys.stderr)
        return 2
    ratios = [float(r) for r in args.ratios.split(",")]
    results = {name: measure(name, ratios) for name in args.files.split(",") if name}
    write_results(args.out, results, markdown)
    return 0


if __name__ == "__main__":
    sys.exit(main())

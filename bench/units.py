"""Units check (issue 28): the same character in other units must give the same levels.

    python bench/units.py                                   # CesiumMan, Fox, the Kenney character; x1e-3, x1e3
    python bench/units.py --files CesiumMan --scales 0.01,100,0.001,1000

Each textured file is rewritten with every skinned vertex position (and morph-target position delta)
multiplied by s and the inverse bind matrices multiplied by diag(1/s, 1/s, 1/s, 1) on the right, so that
global(joint) @ inverse_bind' @ (s v) = global(joint) @ inverse_bind @ v: every pose looks the same, only
the file's units differ (positions and their accessor bounds are float32 as stored; images next to the
file are copied beside the rewritten one). skinlod simplifies each copy with no option
(skinlod.pipeline.simplify_asset, what ``skinlod simplify`` runs), one run at 10 % and one at 5 %. Reported per level:

- the held-out RMS and worst-pose Hausdorff (bench/scoring.py's poses and measure) of each copy's level,
  taken back to the unscaled file's units (positions / s), against the UNSCALED original, and the
  relative difference from the unscaled file's own level (target: within 1 %);
- whether the connectivity is identical: per mesh the level's faces as sets of source vertices (each face
  the input vertices its corners grew from) and the set of source faces (the input face each output face
  is), equal to the unscaled run's; the share of faces in common where not.

Writes bench/results/units.json and .md.
"""
from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import scoring
from common import DATA, REPO, write_results

FILES = {"CesiumMan": "khronos/CesiumMan.glb", "Fox": "khronos/Fox.glb",
         "Kenney_female_a": "kenney/mini_characters/character-female-a.glb"}
RATIOS = [0.1, 0.05]
TOLERANCE = 0.01


def _view(gltf, blob: bytearray, accessor_index: int, width: int) -> np.ndarray:
    """A writable float32 (count, width) view of an accessor in the GLB's binary chunk."""
    accessor = gltf.accessors[accessor_index]
    if accessor.sparse is not None or accessor.componentType != 5126 or accessor.bufferView is None:
        raise ValueError(f"accessor {accessor_index}: only dense float accessors can be rescaled")
    view = gltf.bufferViews[accessor.bufferView]
    if gltf.buffers[view.buffer].uri is not None:
        raise ValueError("only GLB files whose data is in the binary chunk can be rescaled")
    offset = (view.byteOffset or 0) + (accessor.byteOffset or 0)
    stride = view.byteStride or 4 * width
    return np.ndarray((accessor.count, width), dtype=np.float32, buffer=blob, offset=offset, strides=(stride, 4))


def rescaled_copy(source: Path, scale: float, folder: Path) -> Path:
    """``source`` in units x ``scale`` (see the module's docstring), written into ``folder``."""
    import pygltflib

    gltf = pygltflib.GLTF2().load(str(source))
    blob = bytearray(gltf.binary_blob())
    skinned_meshes = {n.mesh for n in gltf.nodes if n.mesh is not None and n.skin is not None}
    rigid = {n.mesh for n in gltf.nodes if n.mesh is not None and n.skin is None}
    if skinned_meshes & rigid:
        raise ValueError(f"{source.name}: a mesh is instanced both skinned and rigid")
    positions = set()
    for m in sorted(skinned_meshes):
        for primitive in gltf.meshes[m].primitives:
            positions.add(primitive.attributes.POSITION)
            positions.update(t["POSITION"] for t in (primitive.targets or []) if "POSITION" in t)
    for index in sorted(positions):
        values = _view(gltf, blob, index, 3)
        values *= np.float32(scale)
        accessor = gltf.accessors[index]
        if accessor.min is not None and accessor.max is not None:
            accessor.min = [float(x) for x in values.min(axis=0)]
            accessor.max = [float(x) for x in values.max(axis=0)]
    for index in sorted({s.inverseBindMatrices for s in gltf.skins}):
        if index is None:
            raise ValueError(f"{source.name}: a skin has no inverse bind matrices to compensate with")
        stored = _view(gltf, blob, index, 16)  # column-major: rows of the stored 4x4 are the matrix's columns
        stored[:, :12] /= np.float32(scale)  # M @ diag(1/s, 1/s, 1/s, 1): the first three columns over s
    gltf.set_binary_blob(bytes(blob))
    for image in gltf.images:
        if image.uri and not image.uri.startswith("data:"):
            target = folder / image.uri
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(source.parent / image.uri, target)
    out = folder / f"{source.stem}_x{scale:g}.glb"
    gltf.save_binary(str(out))
    return out


def connectivity(run) -> dict[int, list[tuple[frozenset, frozenset]]]:
    """mesh index -> per level (faces as frozensets of source vertices, source faces)."""
    out = {}
    for m in run.meshes:
        out[m.mesh.mesh_index] = [(frozenset(frozenset(row) for row in lv.source_vertex[lv.faces].tolist()),
                                   frozenset(lv.source_face.tolist())) for lv in m.result.levels]
    return out


def check(name: str, scales: list[float], samples: int, folder: Path) -> dict:
    from skinlod.io import read_gltf
    from skinlod.pipeline import simplify_asset

    source = DATA / FILES[name]
    asset = read_gltf(source)
    scene = scoring.file_scene(asset)
    original = scoring.soup(scoring.asset_parts(scene, asset))
    surfaces, shapes, seconds = {}, {}, {}
    for scale in [1.0, *scales]:
        copy = asset if scale == 1.0 else read_gltf(rescaled_copy(source, scale, folder))
        t = time.perf_counter()
        shapes[scale] = {}
        for r in RATIOS:  # one run per ratio, as `skinlod simplify --ratio R`
            run = simplify_asset(copy, [r])
            for mesh, levels in connectivity(run).items():
                shapes[scale].setdefault(mesh, []).extend(levels)
            level = {("skinned", m.mesh.mesh_index): (np.asarray(m.geometries[0].vertices) / scale,
                                                      m.geometries[0].faces, m.geometries[0].joints,
                                                      m.geometries[0].weights) for m in run.meshes}
            surfaces[f"{scale:g}@{r}"] = scoring.soup(scoring.asset_parts(scene, asset, level))
        seconds[f"{scale:g}"] = round(time.perf_counter() - t, 2)
    scores = scoring.Scorer(scene, original, samples=samples).score(surfaces)
    rows = []
    for i, r in enumerate(RATIOS):
        base = scores[f"1@{r}"]
        for scale in [1.0, *scales]:
            s = scores[f"{scale:g}@{r}"]
            same_faces = same_sources = True
            shared, total = 0, 0
            for mesh, levels in shapes[scale].items():
                faces, sources = levels[i]
                ref_faces, ref_sources = shapes[1.0][mesh][i]
                same_faces &= faces == ref_faces
                same_sources &= sources == ref_sources
                shared += len(faces & ref_faces)
                total += max(len(faces), len(ref_faces))
            rms, ref = float(s["rms"].mean()), float(base["rms"].mean())
            rows.append({"scale": scale, "ratio": r, "triangles": int(len(surfaces[f"{scale:g}@{r}"][1])),
                         "rms": rms, "worst_hausdorff": float(s["hausdorff"].max()),
                         "rms_change": rms / ref - 1.0, "within_tolerance": abs(rms / ref - 1.0) <= TOLERANCE,
                         "same_faces": bool(same_faces), "same_source_faces": bool(same_sources),
                         "shared_faces": shared / max(total, 1)})
    return {"file": FILES[name], "held_out_poses": scene.n_poses, "seconds": seconds, "rows": rows}


def markdown(results: dict) -> str:
    lines = ["## Units: the same file in other units (positions x s, inverse binds / s), no flags", "",
             "| file | ratio | scale | triangles | held-out RMS | change | worst Hausdorff | same faces | "
             "same source faces | faces shared |", "|---|---:|---:|---:|---:|---:|---:|---|---|---:|"]
    for name, entry in results.items():
        for x in entry["rows"]:
            lines.append(f"| {name} | {x['ratio']:g} | {x['scale']:g} | {x['triangles']} | {x['rms']:.4f} | "
                         f"{100 * x['rms_change']:+.1f} % | {x['worst_hausdorff']:.3f} | "
                         f"{'yes' if x['same_faces'] else 'no'} | {'yes' if x['same_source_faces'] else 'no'} | "
                         f"{100 * x['shared_faces']:.0f} % |")
    passed = all(x["within_tolerance"] and x["same_faces"] for e in results.values() for x in e["rows"])
    lines += ["", f"Target (RMS within {100 * TOLERANCE:g} % of the unscaled file's level, the same faces): "
                  f"{'met' if passed else 'missed'}", ""]
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--files", default=",".join(FILES), help=f"comma-separated of {', '.join(FILES)}")
    ap.add_argument("--scales", default="0.001,1000")
    ap.add_argument("--samples", type=int, default=10000, help="surface samples per pose")
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "units.json")
    args = ap.parse_args()
    scales = [float(x) for x in args.scales.split(",")]
    t0 = time.perf_counter()
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.files.split(","):
            results[name] = check(name, scales, args.samples, Path(tmp))
            for x in results[name]["rows"]:
                print(f"{name:16s} {x['ratio']:5g} x{x['scale']:<6g} {x['triangles']:5d} tris  RMS {x['rms']:.4f} "
                      f"({100 * x['rms_change']:+.1f} %)  Hausdorff {x['worst_hausdorff']:.3f}  same faces "
                      f"{x['same_faces']}  source faces {x['same_source_faces']}  shared {100 * x['shared_faces']:.0f} %",
                      flush=True)
    write_results(args.out, results, markdown, keep_others=True)
    print(f"{time.perf_counter() - t0:.1f} s")
    return 0 if all(x["within_tolerance"] and x["same_faces"] for e in results.values() for x in e["rows"]) else 1


if __name__ == "__main__":
    sys.exit(main())

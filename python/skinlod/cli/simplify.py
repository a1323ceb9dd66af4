"""``skinlod simplify`` and ``skinlod lod``: one level, or an LOD chain from one decimation run."""
from __future__ import annotations

import argparse
import functools
import json
import re
import time
from pathlib import Path
from typing import Sequence

from skinlod.chain import chain_levels, level_list, write_chain
from skinlod.error_budget import simplify_within_error
from skinlod.errors import ArgumentError
from skinlod.io import read_gltf
from skinlod.io.conformance import REPAIRED, check_input
from skinlod.io.validator import check_available, validate
from skinlod.notes import note_lines
from skinlod.options import from_settings, joint_keywords, pipeline_keywords
from skinlod.pipeline import simplify_asset

from . import fbx
from .options import add_level_options, add_simplify_options, one_ratio, one_target
from .output import PROG, say
from .paths import check_io_paths, guard_for, lod_paths
from .progress import ProgressBar
from .view import add_report_option, check_report_path, lod_report

EPILOG_SIMPLIFY = """\
examples:
  skinlod simplify CesiumMan.glb -o CesiumMan_10.glb --ratio 0.1
  skinlod simplify Fox.glb -o fox_lo.glb --target 200 --poses distinct:24
  skinlod simplify body.glb -o body_lo.glb --ratio 0.05 --poses random:32:40 --weights-type u8
  skinlod simplify robot.glb -o robot_lo.glb --ratio 0.25 --skinned-only --timings-json t.json

FBX files (in.fbx -o out.fbx) go through Blender's Python module (pip install 'skinlod[blender]'):
every armature-deformed mesh is simplified, the armature and its actions are kept, the levels of
'lod --layout single' are named <mesh>_LOD0.._LODn (Unity's LOD groups).

Every triangle mesh is simplified: skinned meshes over the example poses, rigid (unskinned) parts in
their rest pose; the file's triangle budget is shared by its meshes (a mesh that cannot go lower passes
the rest to the others). --skinned-only leaves the rigid parts as they are.

pose specs (--poses): 'anim:N[:CLIP]' N frames uniform in time over all clips (or the clip named or
numbered CLIP); 'distinct:N[:CLIP]' the N most distinct frames; 'random:N[:DEG[:SEED]]' seeded random
joint rotations up to DEG degrees; 'rest'; join with '+', e.g. 'anim:16+random:8' or 'anim:8:Walk'.
Default 'auto': anim:16, or random:16:45 for files without animation.

seams: a TEXCOORD_n set that no texture of the primitive's material reads is not a seam and not in the
cost (gltfpack's rule for unused UVs; --keep-seams TEXCOORD_0 counts it anyway, e.g. for a texture the
engine assigns later). UV and colour seams are PRICED: a collapse may cross or move one when the
texture error it makes is worth less than the geometric error it saves (--hard-seams: never). So are
the input's hard normal edges (creases), priced by the normals' error (--hard-creases: never crossed);
the written normals stay hard where the input's are. Material borders, morph-target seams and open
borders are kept as walls. The report lists the attribute sets treated as seams and those ignored as
unused.

normals (--normals auto): a flat-shaded mesh (every corner normal its face's) stays faceted on every
level, written with face normals; where a vertex has several normals (hard edges, split normals) those
creases stay hard in the written normals (priced, see seams); elsewhere normals are recomputed smooth. --normals smooth recomputes smooth normals
everywhere (keeping only --crease-angle edges), --normals copy copies each corner's source normal.
LOD0, the input mesh itself, keeps its authored normals and tangents in every mode.

error floor: in a file of several meshes, none is simplified past a rest-pose Hausdorff distance of
--error-floor % (default 10) of its own bounding-box diagonal, nor past 5 % of its area turned over
against the original; a mesh at its floor keeps its triangles and the other meshes pay. When the file
cannot reach the ratio within the floors it stops short, exits 0, and one note says so with the
triangles of every mesh. (A file of one mesh gets the ratio asked for.)
"""

EPILOG_LOD = """\
examples:
  skinlod lod CesiumMan.glb -o out/CesiumMan.glb --ratios 0.5,0.25,0.1  # out/CesiumMan_LOD0.glb ... _LOD3.glb
  skinlod lod Fox.glb -o Fox_lods.glb --ratios 0.5,0.2 --layout single  # one file: MSFT_lod levels <name>_LOD1..2
  skinlod lod RobotExpressive.glb -o out/robot.glb --ratios 0.5,0.25,0.1 --timings-json out/t.json
  skinlod lod Male.glb -o out/male.glb --ratios 0.25,0.1 --max-joints 40,20 --remove-joints '2:*Finger*'
  skinlod lod hero.fbx -o hero_lods.fbx --ratios 0.5,0.25 --layout single  # Body_LOD0.._LOD2, through Blender

LOD0 is the input at full detail (with the influence cap applied); LOD1.. are the ratios, all from
one decimation run per mesh. With --layout files every level is a complete file: it repeats the
skeleton, the textures and the animations (--no-lod-animations leaves the clips out of LOD1..n).

common recipes:
  skinlod lod Male_Adult_08.glb -o unity/Male_Adult_08.glb --ratios 0.5,0.25,0.1 --naming unity --layout single
      Unity: one file whose _LOD0.._LOD3 siblings make an LOD Group (transition heights in the extras)
  skinlod lod Male_Adult_08.glb -o unreal/Male_Adult_08.glb --targets 3000,1200,500 --naming unreal
      Unreal: import _LOD0 as the skeletal mesh, then _LOD1.._LOD3 into its LOD slots (same skeleton)
  skinlod lod RobotExpressive.glb -o robot/robot.glb --ratios 0.5,0.25,0.1
      a flat-shaded, mostly rigid asset: facets, hard edges and every part are kept by default
  skinlod lod Fox.glb -o fox/fox.glb --ratios 0.5,0.25 --layout single --report fox/fox.html
      a textured low-poly asset: seams that a texture reads are priced, not walls; see it animate
  skinlod batch characters -o lods --ratios 0.5,0.25,0.1 --jobs 2
      a whole library: mirrors characters/ into lods/, skips what has not changed, lods/manifest.json
"""

# The same block on the top-level --help page (tests/test_recipes.py runs every recipe shown).
RECIPES = EPILOG_LOD[EPILOG_LOD.index("common recipes:"):]


def add_parsers(sub) -> None:
    p = sub.add_parser("simplify", help="simplify every mesh of a file to one level",
                       formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EPILOG_SIMPLIFY)
    p.add_argument("input", type=Path, help="input .glb, .gltf or .fbx")
    p.add_argument("-o", "--output", type=Path, required=True,
                   help="output .glb or .gltf (.fbx for an FBX input; never the input)")
    target = p.add_mutually_exclusive_group(required=True)
    target.add_argument("--ratio", "--ratios", dest="ratio", type=one_ratio, metavar="R",
                        help="keep this fraction of the triangles, in (0, 1]")
    target.add_argument("--target", "--targets", "--target-faces", dest="target_faces", type=one_target, metavar="N",
                        help="keep about this many triangles over the meshes simplified (the whole file, or its "
                             "skinned meshes with --skinned-only)")
    add_validate_option(p)
    add_simplify_options(p)
    p.set_defaults(run=run_simplify)

    p = sub.add_parser("lod", help="write an LOD chain from one decimation run",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog=EPILOG_LOD + "\n" + EPILOG_SIMPLIFY.split("\n\n", 1)[1])
    p.add_argument("input", type=Path, help="input .glb, .gltf or .fbx")
    p.add_argument("-o", "--output", type=Path, required=True,
                   help="output path; with --layout files, LOD i is written to <stem>_LOD<i><suffix>")
    add_level_options(p)
    p.add_argument("--no-lod-animations", action="store_true",
                   help="with --layout files: leave the animations out of LOD1..n (LOD0 keeps them), for engines "
                        "that drive every level with one skeleton's clips")
    add_report_option(p)
    add_validate_option(p)
    add_simplify_options(p)
    p.set_defaults(run=run_lod)


def add_validate_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--validate", action="store_true",
                   help="run the Khronos glTF Validator on every file written (skinlod carries it; it needs Node.js); "
                        "exit 1 when it reports an error")


def validate_outputs(paths: Sequence[Path], quiet: bool) -> int:
    """--validate: the validator's counts per file (its errors listed); 1 when any file has an error."""
    errors = 0
    for path in paths:
        result = validate(path)
        errors += result["errors"]
        if not quiet or result["errors"]:
            say(f"{path}: validator: {result['errors']} errors, {result['warnings']} warnings")
        for message in [m for m in result["messages"] if m.startswith("error ")][:10]:
            say(f"  {message}")
    return 1 if errors else 0


def _check_attribute_options(args) -> None:
    if args.ignore_seams and (args.attributes == "solved" or any((args.attribute_weight or {}).values())):
        args.parser.exit(2, f"{PROG} {args.command}: error: --attributes solved and --attribute-weight need the "
                            f"seams (drop --ignore-seams)\n(see '{PROG} {args.command} --help')\n")
    if args.ignore_seams and (args.hard_seams or args.hard_creases or args.keep_seams):
        args.parser.exit(2, f"{PROG} {args.command}: error: --hard-seams, --hard-creases and --keep-seams say how to "
                            f"keep seams, --ignore-seams drops them (choose one)\n(see '{PROG} {args.command} --help')\n")


def _joint_arguments(args, levels: list, first_lod: int) -> dict:
    """simplify_asset's joint options; ``first_lod``: the LOD number of ``levels[0]``."""
    try:
        return joint_keywords(from_settings(vars(args))[2], len(levels), first_lod)
    except ArgumentError as exc:  # "Skinning.keep_joints protects ..." -> "--keep-joints protects ..."
        name, rest = re.match(r"(?:[A-Z][a-z]+\.)?([a-z_]+)(.*)", str(exc), re.S).groups()
        args.parser.error(f"--{name.replace('_', '-')}{rest}")


def run_simplify(args) -> int:
    _check_attribute_options(args)
    level = args.ratio if args.ratio is not None else args.target_faces
    if fbx.wants_fbx(args):
        return fbx.run_command(args, [level])
    _joint_arguments(args, [level], 1)  # a usage error (exit 2) before any work
    return write_levels(args, [level], [args.output], "files", first_lod=1)


def run_lod(args) -> int:
    _check_attribute_options(args)
    if args.screen_coverage is not None and args.layout != "single":
        args.parser.error("--screen-coverage is for --layout single (MSFT_screencoverage)")
    levels = chain_levels(args.ratios, args.targets)  # targets: counted against the whole file on reading it
    if fbx.wants_fbx(args):
        return fbx.run_command(args, levels)
    paths = [args.output] if args.layout == "single" else lod_paths(args.output, len(levels))
    _joint_arguments(args, levels, 0)
    check_report_path(args.report, args.input)  # and three.js found: before the work
    return write_levels(args, levels, paths, args.layout, first_lod=0)


def _levels_text(values: Sequence[int]) -> str:
    return "/".join(str(v) for v in values)


def _print_report(run, paths: Sequence[Path | str], quiet: bool, verbose: bool = False) -> None:
    """Notes (one line per mesh at most unless ``verbose``), one line per level, and a summary line."""
    if quiet:
        return
    names = [m.mesh.name for m in run.meshes]
    for line in note_lines(run.report, names, verbose):
        say(line)
    if verbose:
        for m in run.meshes:
            kind = "skinned" if m.mesh.is_skinned else "rigid"
            stalled = "  (stalled)" if any(m.stalled) else ""
            say(f"mesh {m.mesh.name} ({kind}, {len(m.mesh.faces)} triangles): reached "
                f"{_levels_text(m.reached)} for targets {_levels_text(m.targets)}{stalled}")
    untouched = f", {run.untouched_triangles} of them untouched" if run.untouched_triangles else ""
    held = set(run.stopped_short)  # why a level misses its budget is said on its line
    counts = run.file_triangle_counts()
    fits = run.refit_errors()
    for i, (path, ratio, count, budget) in enumerate(zip(paths, run.ratios, counts, run.budgets)):
        why = "; held above it by the error floors, see --error-floor" if i in held else ""
        if i in run.error_stops:
            same = ", the same as the level above" if i > 0 and counts[i - 1] == count else ""
            why += f"; --max-error stopped it above the {run.error_stops[i]} asked for{same}"
        if fits[i] is not None:  # the refit's example-pose RMS, % of the diagonal
            why += f"; example-pose error {fits[i][0]:.3g} -> {fits[i][1]:.3g} % by the refit"
        say(f"{path}: {count} triangles (ratio {ratio:g}, budget {budget + run.untouched_triangles}{untouched}{why})")
    stalled = sum(any(m.stalled) for m in run.meshes)
    shared = f"; {stalled} stopped above their share, the others took it over" if stalled else ""
    detail = "" if verbose else " (--verbose: every note)"
    say(f"{len(run.meshes)} mesh{'es' if len(run.meshes) != 1 else ''}, {len(run.ratios)} level"
        f"{'s' if len(run.ratios) != 1 else ''} in {sum(run.seconds.values()):.2f} s ("
        + ", ".join(f"{k} {v:.2f}" for k, v in run.seconds.items()) + f"){shared}{detail}")


def _timings(args, run, paths: Sequence[Path], layout: str) -> dict:
    return {
        "file": str(args.input),
        "command": args.command,
        "layout": layout,
        "outputs": [str(p) for p in paths],
        "seconds": {**{k: round(v, 4) for k, v in run.seconds.items()},
                    "total": round(sum(run.seconds.values()), 4)},
        "ratios": run.ratios,
        "budgets": [b + run.untouched_triangles for b in run.budgets],
        "triangles": run.file_triangle_counts(),
        "untouched_triangles": run.untouched_triangles,
        "passes": run.passes,
        "stopped_short": run.stopped_short,  # levels (with lod, 1 = the first after LOD0) held by error floors
        "floors": {str(k): v for k, v in run.floors.items()},
        "meshes": run.mesh_table(),
        # per level: the example-pose RMS (% of the diagonal) before and after the refit; null: not refitted
        "refit": [None if e is None else {"before": round(e[0], 5), "after": round(e[1], 5)} for e in run.refit_errors()],
        "refit_seconds": round(run.refit_seconds(), 4),  # inside "decimate"
        "notes": list(run.report),
    }


def write_levels(args, ratios: list[float | int], paths: list[Path], layout: str, first_lod: int = 0) -> int:
    check_io_paths(args.input, paths)
    if getattr(args, "validate", False):
        check_available()  # Node.js and the validator: before the work, not after it
    t0 = time.perf_counter()
    asset = read_gltf(args.input, rigid=not args.skinned_only, allowed_roots=args.allow_path)
    t_read = time.perf_counter() - t0
    # Every file written (levels, .bin, timings) against every file read, before the work.
    guard = guard_for([asset.path, *asset.source.resources],
                      [*paths, *([args.timings_json] if args.timings_json is not None else [])])
    check_input(asset.source, strict=args.strict)  # a spec error not repaired: refused before the work
    bar = ProgressBar(not args.quiet)
    if getattr(args, "targets", None):
        ratios = level_list(asset, {"targets": args.targets, "skinned_only": args.skinned_only})
    simplify = simplify_asset
    if getattr(args, "max_error", None) is not None:
        simplify = functools.partial(simplify_within_error, max_error=args.max_error)
    sampling, seams, skinning, limits = from_settings(vars(args))
    keywords = pipeline_keywords(sampling, seams, skinning, limits, method=args.method,
                                 skinned_only=args.skinned_only, n_levels=len(ratios), first_lod=first_lod)
    try:
        run = simplify(asset, ratios, progress=bar, **keywords)
    finally:
        bar.done()
    run.seconds = {"read": t_read, **run.seconds}
    t0 = time.perf_counter()
    written = write_chain(asset, run, paths, layout, weights_type=args.weights_type,
                          naming=getattr(args, "naming", "plain"), screen_coverage=getattr(args, "screen_coverage", None),
                          no_lod_animations=getattr(args, "no_lod_animations", False), guard=guard)
    run.seconds["write"] = time.perf_counter() - t0
    # Repairs of the input are the same in every file written: reported once each.
    run.report += list(dict.fromkeys(line for line in written if line.startswith(REPAIRED)))
    labels = paths if layout != "single" else [f"{paths[0]} LOD{i}" for i in range(len(run.ratios))]
    _print_report(run, labels, args.quiet, args.verbose)
    if getattr(args, "report", None) is not None:
        lod_report(args, asset, run, paths, layout)
    if args.timings_json is not None:
        guard.write_text(args.timings_json, json.dumps(_timings(args, run, paths, layout), indent=2) + "\n")
    return validate_outputs(paths, args.quiet) if getattr(args, "validate", False) else 0

"""``skinlod simplify`` / ``lod`` on FBX files, through Blender's Python module (:mod:`skinlod.blender.available`)."""
from __future__ import annotations

import json
from pathlib import Path

from skinlod.blender.available import fbx_lods, is_fbx
from skinlod.errors import InputError
from skinlod.limits import DEFAULT_MAX_MEMORY
from skinlod.notes import note_lines

from .output import PROG
from .paths import check_folder, lod_paths, same_file
from .progress import ProgressBar

# Options of the glTF path that the FBX path does not take, with their defaults: any of them set on an FBX
# file is a usage error (exit 2), never silently dropped.
GLTF_ONLY_OPTIONS = {"weights_type": "float", "attributes": "auto", "attribute_weight": None, "importance_color": None,
                     "lock_joints": None, "skinned_only": False, "free_borders": False, "no_relax_seams": False,
                     "no_lod_animations": False, "hard_seams": False, "hard_creases": False, "keep_seams": None, "error_floor": 10.0,
                     "report": None, "validate": False, "naming": "plain", "screen_coverage": None, "max_error": None,
                     "max_joints": None, "remove_joints": None, "keep_joints": None, "joint_removal": "solve",
                     "strict": False, "allow_path": [], "max_memory": DEFAULT_MAX_MEMORY,
                     "refit": True}


def wants_fbx(args) -> bool:
    return is_fbx(args.input) or is_fbx(args.output)


def unsupported_options(args) -> list[str]:
    """The glTF-only options ``args`` set (``--weights-type``...), for a usage error."""
    return ["--" + name.replace("_", "-") for name, default in GLTF_ONLY_OPTIONS.items()
            if getattr(args, name, default) != default]


def refuse_fbx(args, *paths: Path) -> None:
    """inspect / evaluate / view read glTF only: an FBX file is a usage error in one line (exit 2)."""
    for path in paths:
        if is_fbx(path):
            args.parser.exit(2, f"{PROG} {args.command}: error: {path}: {args.command} reads glTF files (.glb, .gltf), "
                                f"not FBX; 'skinlod lod {path.name} -o out/{path.name}' makes LODs of an FBX file "
                                f"(through Blender)\n")


def _check_paths(input_path: Path, outputs: list[Path]) -> None:
    """FBX goes to FBX (the glTF path keeps everything else); never over the input."""
    if not is_fbx(input_path):
        raise InputError(f"{outputs[0]}: FBX output needs an FBX input (glTF files are written as glTF)")
    if not input_path.is_file():
        raise InputError(f"{input_path}: no such file")
    for output in outputs:
        if not is_fbx(output):
            raise InputError(f"{output}: an FBX input is written as FBX; give an output ending in .fbx")
        if same_file(output, input_path) or output.resolve() == input_path.resolve():
            raise InputError(f"{output}: refusing to overwrite the input file")
        check_folder(output)


def run_command(args, levels: list[float | int]) -> int:
    """The levels (a leading 1.0 is LOD0) written like the glTF path's: one file per level or all in one."""
    unsupported = unsupported_options(args)
    if unsupported:
        args.parser.exit(2, f"{PROG} {args.command}: error: {', '.join(unsupported)} not available for FBX files\n"
                            f"(see '{PROG} {args.command} --help')\n")
    layout = getattr(args, "layout", "files") if args.command == "lod" else "files"
    outputs = [args.output] if layout == "single" or args.command == "simplify" else lod_paths(args.output, len(levels))
    _check_paths(args.input, outputs)
    bar = ProgressBar(not args.quiet)
    try:
        run = fbx_lods(args.input, outputs, levels, layout=layout, max_influences=args.max_influences,
                       poses=args.poses, method=args.method, seams=not args.ignore_seams,
                       crease_angle=args.crease_angle, importance=args.importance, normals=args.normals, progress=bar)
    finally:
        bar.done()
    if args.timings_json is not None:
        args.timings_json.parent.mkdir(parents=True, exist_ok=True)
        args.timings_json.write_text(json.dumps({"file": str(args.input), "outputs": [str(p) for p in outputs],
                                                 "triangles": run.triangles, "targets": run.targets,
                                                 "seconds": {j.object_name: j.seconds for j in run.jobs}}, indent=2))
    if args.quiet:
        return 0
    for line in note_lines(run.report, [j.object_name for j in run.jobs], getattr(args, "verbose", False)):
        print(line)
    labels = outputs if layout != "single" else [f"{outputs[0]} LOD{i}" for i in range(len(levels))]
    for label, count, target in zip(labels, run.triangles, run.targets):
        print(f"{label}: {count} triangles (target {target})")
    return 0

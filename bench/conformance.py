"""The output-conformance audit (issue 25): every file skinlod writes, from the shared files and from
deliberately broken copies of them (tests/spec_breaks.py), through the Khronos glTF Validator.

    python bench/conformance.py                         # every shared file x every break, simplify and lod
    python bench/conformance.py --files khronos/Fox.glb --breaks stride-padded,non-affine-ibm
    python bench/conformance.py --out bench/results/conformance.json

For each (file, break, command): the exit code, the input's validator errors, the outputs' validator
errors, and the line(s) that report the repair (stdout, ``repaired ...``) or the refusal (stderr). Exit 1
when an exit-0 output has a validator error, a refusal is not one line, or a break is not reported.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import sys
import tempfile
import time
from pathlib import Path

from common import DATA, REPO, write_results

sys.path.insert(0, str(REPO / "tests"))
from fuzz_engine import split_glb  # noqa: E402
from spec_breaks import BREAKS, broken_copy  # noqa: E402

from skinlod.cli import main as cli_main  # noqa: E402
from skinlod.io.validator import validate_files  # noqa: E402

FILES = ("khronos/RiggedSimple.glb", "khronos/RiggedFigure.glb", "khronos/Fox.glb", "khronos/CesiumMan.glb",
         "threejs/RobotExpressive.glb", "orange_juice_games/male_base_mesh.glb", "rocketbox/Male_Adult_08.glb",
         "godot_tps_demo/red_robot.glb", "kaykit/Knight.glb", "quaternius/Mech_George.glb",
         "kenney/mini_characters/character-female-a.glb", "makehuman/MakeHuman_default_body.glb")
COMMANDS = {"simplify": ["simplify", "{input}", "-o", "{out}/out.glb", "--ratio", "0.5"],
            "lod": ["lod", "{input}", "-o", "{out}/lod.glb", "--ratios", "0.5,0.25"],
            "lod-single": ["lod", "{input}", "-o", "{out}/single.gltf", "--ratios", "0.5", "--layout", "single"]}


def _run(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = cli_main(argv)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 2
    return code, out.getvalue(), err.getvalue()


def _image_files(path: Path) -> list[str]:
    document, _ = split_glb(path.read_bytes())
    return [image["uri"] for image in document.get("images", [])
            if "uri" in image and not image["uri"].startswith("data:")]


def audit(files: list[str], breaks: list[str], commands: list[str], strict: bool = False) -> dict:
    rows = []
    with tempfile.TemporaryDirectory(prefix="skinlod-conformance-") as scratch:
        scratch = Path(scratch)
        for relative in files:
            data = (DATA / relative).read_bytes()
            for name in ["none", *breaks]:
                content = data if name == "none" else broken_copy(data, name)
                if content is None:
                    continue
                case = scratch / f"{Path(relative).stem}.{name}"
                case.mkdir()
                source = case / "in.glb"
                source.write_bytes(content)
                for resource in _image_files(DATA / relative):  # external textures, where the file has them
                    (case / resource).parent.mkdir(parents=True, exist_ok=True)
                    (case / resource).write_bytes((DATA / relative).parent.joinpath(resource).read_bytes())
                for command in commands:
                    out = case / command
                    out.mkdir()
                    argv = [a.format(input=source, out=out) for a in COMMANDS[command]] + (["--strict"] if strict
                                                                                           else [])
                    started = time.monotonic()
                    code, stdout, stderr = _run(argv)
                    outputs = sorted(p for p in out.iterdir() if p.suffix in (".glb", ".gltf"))
                    reports = validate_files([source, *outputs]) if code == 0 else validate_files([source])
                    repaired = [line for line in stdout.splitlines() if "repaired " in line]
                    rows.append({"file": relative, "break": name, "command": command, "code": code,
                                 "seconds": round(time.monotonic() - started, 2),
                                 "input_errors": reports[0]["error_codes"],
                                 "output_errors": [r["error_codes"] for r in reports[1:]],
                                 "outputs": len(outputs), "repaired": repaired,
                                 "stderr": stderr.strip().splitlines()})
                    row = rows[-1]
                    print(f"{relative} {name} {command}: exit {code}, input errors {sum(row['input_errors'].values())}"
                          f", outputs {row['outputs']} with {sum(sum(e.values()) for e in row['output_errors'])} "
                          f"errors; {' | '.join(repaired + row['stderr'])[:300]}", flush=True)
    return {"rows": rows, "summary": _summary(rows, strict)}


def _problems(row: dict, strict: bool) -> list[str]:
    problems = []
    if row["code"] == 0 and any(row["output_errors"]):
        problems.append("output not valid")
    if row["code"] == 0 and not row["outputs"]:
        problems.append("no output")
    if row["code"] != 0 and len([line for line in row["stderr"] if line.startswith("skinlod")]) != 1:
        problems.append("refusal not one line")
    if row["code"] not in (0, 1):
        problems.append(f"exit {row['code']}")
    if row["break"] != "none":
        words = BREAKS[row["break"]].words
        said = " ".join(row["repaired"] if row["code"] == 0 else row["stderr"])
        if words not in said:
            problems.append(f"break not reported ({words!r})")
        if strict and row["code"] == 0:
            problems.append("--strict wrote a file from a broken input")
    return problems


def _summary(rows: list[dict], strict: bool) -> dict:
    outputs = sum(r["outputs"] for r in rows if r["code"] == 0)
    invalid = sum(1 for r in rows if r["code"] == 0 for e in r["output_errors"] if e)
    failed = [(r["file"], r["break"], r["command"], _problems(r, strict)) for r in rows if _problems(r, strict)]
    return {"runs": len(rows), "exit_0": sum(r["code"] == 0 for r in rows), "refused": sum(r["code"] == 1 for r in rows),
            "outputs": outputs, "outputs_with_errors": invalid,
            "inputs_with_errors": sum(1 for r in rows if r["input_errors"]), "failed": failed}


def _markdown(results: dict) -> str:
    lines = ["# Output conformance audit (bench/conformance.py)", ""]
    for mode, result in results.items():
        s = result["summary"]
        lines += [f"## {mode}", "", f"{s['runs']} runs: {s['exit_0']} exit 0 with {s['outputs']} files written, "
                  f"{s['outputs_with_errors']} of them with validator errors; {s['refused']} refused; "
                  f"{len(s['failed'])} failed checks", "",
                  "| file | break | command | exit | input errors | output errors | report |", "|---|---|---|---:|---|---:|---|"]
        for r in result["rows"]:
            said = " / ".join(r["repaired"] if r["code"] == 0 else r["stderr"]).replace("|", "\\|")
            lines.append(f"| {r['file']} | {r['break']} | {r['command']} | {r['code']} | "
                         + ", ".join(f"{k} {v}" for k, v in r["input_errors"].items())
                         + f" | {sum(sum(e.values()) for e in r['output_errors'])} | {said[:160]} |")
        lines.append("")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--files", default=",".join(FILES), help="shared files, relative to the data folder")
    parser.add_argument("--breaks", default=",".join(BREAKS), help="breaks of tests/spec_breaks.py")
    parser.add_argument("--commands", default=",".join(COMMANDS), help=f"of {', '.join(COMMANDS)}")
    parser.add_argument("--strict", action="store_true", help="also run every command with --strict")
    parser.add_argument("--out", type=str, help="write the rows as JSON (and .md) here")
    args = parser.parse_args()
    split = lambda text: [x for x in text.split(",") if x]  # noqa: E731
    results = {"default": audit(split(args.files), split(args.breaks), split(args.commands))}
    if args.strict:
        results["strict"] = audit(split(args.files), split(args.breaks), split(args.commands), strict=True)
    failed = []
    for mode, result in results.items():
        s = result["summary"]
        print(f"{mode}: {s['runs']} runs, {s['exit_0']} exit 0, {s['outputs']} outputs, "
              f"{s['outputs_with_errors']} with validator errors, {s['refused']} refused, {len(s['failed'])} failed")
        failed += [(mode, *f) for f in s["failed"]]
    for item in failed:
        print("FAILED", *item)
    if args.out:
        write_results(Path(args.out), results, _markdown)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

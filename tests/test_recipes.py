"""Every recipe the help pages and the README show runs as written (issue 18).

A recipe is a line ``skinlod ...`` in a "common recipes:" block of a ``--help`` page, or in the
README's "Common recipes" code block. Input files are named as in ../shared/data (CesiumMan.glb,
Fox.glb, ...) and are found there; everything else (outputs, folders) is made in a temporary folder
that the recipe runs in. Each must exit 0 and write what its -o names.
"""
from __future__ import annotations

import os
import re
import shlex
import shutil
from pathlib import Path

import pytest
from conftest import REPO, data_file

from skinlod.cli import build_parser, main

KNOWN_INPUTS = {
    "CesiumMan.glb": "khronos/CesiumMan.glb",
    "Fox.glb": "khronos/Fox.glb",
    "RobotExpressive.glb": "threejs/RobotExpressive.glb",
    "Male_Adult_08.glb": "rocketbox/Male_Adult_08.glb",
    "male_base_mesh.glb": "orange_juice_games/male_base_mesh.glb",
}


# Folders a recipe names as a library to batch: made from these shared files.
KNOWN_FOLDERS = {"characters": ["Fox.glb", "CesiumMan.glb"]}


def _help_pages() -> dict[str, str]:
    parser = build_parser()
    pages = {"skinlod": parser.format_help()}
    for action in parser._subparsers._group_actions:  # the subcommands' own parsers
        for name, sub in action.choices.items():
            pages[f"skinlod {name}"] = sub.format_help()
    return pages


def _recipe_block(text: str) -> list[str]:
    """The ``skinlod ...`` lines after a "common recipes:" heading, up to the next blank-line gap of prose."""
    lines, inside = [], False
    for line in text.splitlines():
        if line.strip().lower().startswith("common recipes"):
            inside = True
            continue
        if inside and line and not line.startswith(" "):
            inside = False
        if inside and line.strip().startswith("skinlod "):
            lines.append(line.strip().split("  #")[0].strip())
    return lines


def _readme_recipes() -> list[str]:
    text = (REPO / "README.md").read_text()
    match = re.search(r"#+ Common recipes\n(.*?)\n#+ ", text, re.S)
    if not match:
        return []
    out = []
    for block in re.findall(r"```sh\n(.*?)```", match.group(1), re.S):
        out += [line.split("  #")[0].strip() for line in block.splitlines() if line.strip().startswith("skinlod ")]
    return out


def all_recipes() -> list[tuple[str, str]]:
    found = [(page, line) for page, text in _help_pages().items() for line in _recipe_block(text)]
    return found + [("README", line) for line in _readme_recipes()]


def test_the_help_and_the_readme_show_recipes():
    pages = {page for page, _ in all_recipes()}
    assert {"skinlod", "skinlod lod", "README"} <= pages, pages


@pytest.mark.parametrize("where,recipe", all_recipes(), ids=lambda x: x if len(x) < 60 else x[:60])
def test_recipe_runs_as_written(where, recipe, tmp_path, monkeypatch, capsys):
    args = shlex.split(recipe)[1:]
    for i, arg in enumerate(args):
        name = Path(arg).name
        if name in KNOWN_INPUTS and not arg.startswith("out"):
            source = data_file(KNOWN_INPUTS[name])
            local = tmp_path / arg
            local.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(source, local)  # the recipe names it relative to where it runs
        if arg in KNOWN_FOLDERS:
            (tmp_path / arg).mkdir(exist_ok=True)
            for name in KNOWN_FOLDERS[arg]:
                shutil.copyfile(data_file(KNOWN_INPUTS[name]), tmp_path / arg / name)
    monkeypatch.chdir(tmp_path)
    if args[0] == "evaluate":  # evaluate measures levels: made first, as the Fox recipe makes them
        assert main(["lod", "Fox.glb", "-o", "fox/fox.glb", "--ratios", "0.5,0.25", "--layout", "single", "-q"]) == 0
        capsys.readouterr()
    code = main(args)
    out, err = capsys.readouterr()
    assert code == 0, f"{where}: {recipe}\n{err}"
    if "-o" in args:
        target = Path(args[args.index("-o") + 1])
        stem_levels = list(target.parent.glob(f"{target.stem}*{target.suffix}")) if target.suffix else []
        assert target.exists() or stem_levels, f"{where}: {recipe} wrote nothing at {target}"
    assert os.listdir(tmp_path)

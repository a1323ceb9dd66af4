"""The reference docs (docs/, Sphinx) build with warnings as errors, their CLI page is generated from the
parsers (every command, every option), and the first page shows a five-line Python example that runs."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO, data_file
from skinlod.cli import build_parser

DOCS = REPO / "docs"


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("docs")
    done = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", str(DOCS),
                           str(out)], capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-5000:]
    return out


def test_the_docs_build_without_a_warning(site):
    for page in ("index", "api", "cli", "python-guide", "commands", "batch"):
        assert (site / f"{page}.html").is_file(), page


def test_the_cli_reference_is_generated_from_the_parsers(site):
    page = (site / "cli.html").read_text()
    parser = build_parser()
    commands = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction").choices
    for name, command in commands.items():
        assert f'id="command-{name}"' in page, name
        for action in command._actions:
            for option in action.option_strings:
                assert option in page, (name, option)


def test_the_api_reference_holds_the_entry_points(site):
    page = (site / "api.html").read_text()
    for name in ("skinlod.chain.lod", "skinlod.chain.LodChain.save", "skinlod.options.Skinning",
                 "skinlod.arrays.simplify", "skinlod.errors.ArgumentError"):
        assert f'id="{name}"' in page, name


def _first_python_block(text: str) -> str:
    return re.search(r"\.\. code-block:: python\n\n((?:   .*\n|\n)+)", text).group(1)


def test_the_first_page_shows_five_lines_of_python_that_run(tmp_path, monkeypatch):
    code = "\n".join(line[3:] for line in _first_python_block((DOCS / "index.rst").read_text()).splitlines())
    statements = [line for line in code.splitlines() if line.strip()]
    assert len(statements) <= 5 and "skinlod.lod(" in code and ".save(" in code, code
    monkeypatch.chdir(tmp_path)
    code = code.replace('"Fox.glb"', repr(str(data_file("khronos/Fox.glb"))))
    exec(compile(code, "docs/index.rst", "exec"), {"__name__": "docs"})
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [f"Fox_LOD{i}.glb" for i in range(4)]

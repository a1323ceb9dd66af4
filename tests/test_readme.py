"""The README's Python snippets run as written (and print what their comments say they print) (on the data files they name; the outputs go to a
temporary folder), so the documentation cannot drift from the API."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from conftest import data_folder

README = Path(__file__).resolve().parents[1] / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_the_readme_has_python_snippets():
    assert len(BLOCKS) >= 2


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_readme_snippet_runs(index, tmp_path, monkeypatch):
    data = data_folder()
    code = BLOCKS[index]
    for name in set(re.findall(r'"([^"/]+\.glb)"', code)):  # inputs (outputs are in a folder: out/...)
        matches = sorted(data.rglob(name))
        assert matches, f"the README reads {name}, which is not in {data}"
        code = code.replace(f'"{name}"', repr(str(matches[0])))
    monkeypatch.chdir(tmp_path)
    exec(compile(code, f"README.md python block {index}", "exec"), {"__name__": "readme"})


def test_the_printed_triangles_are_the_ones_shown(tmp_path, monkeypatch, capsys):
    block = next(b for b in BLOCKS if "print(chain.triangles)" in b)
    shown = re.search(r"print\(chain\.triangles\)\s+# (\[.*?\])", block).group(1)
    test_readme_snippet_runs(BLOCKS.index(block), tmp_path, monkeypatch)
    assert capsys.readouterr().out.strip().splitlines()[-1] == shown

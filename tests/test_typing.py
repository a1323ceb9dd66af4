"""The public modules pass `mypy --strict` (pyproject.toml's [tool.mypy]), the package says it is typed
(py.typed), and a user's code is checked against the API: a misspelt keyword is caught before it runs."""
from __future__ import annotations

import subprocess
import sys

from conftest import REPO

USER_CODE = '''
import skinlod
chain: skinlod.LodChain = skinlod.lod("hero.glb", ratios=[0.5, 0.25], skinning=skinlod.Skinning(max_influences=8))
paths = chain.save("out/hero.glb", layout="single", naming="unity")
triangles: list[int] = chain.triangles
'''
MISTAKES = '''
import skinlod
skinlod.lod("hero.glb", ratio=0.5)
skinlod.Skinning(max_influence=4)
'''


def mypy(*args: str, cwd=REPO) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mypy", "--no-error-summary", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=600)


def test_the_public_modules_pass_mypy_strict():
    done = mypy()
    assert done.returncode == 0, done.stdout + done.stderr
    assert (REPO / "python" / "skinlod" / "py.typed").is_file()


def test_user_code_is_checked_against_the_api(tmp_path):
    good, bad = tmp_path / "good.py", tmp_path / "bad.py"
    good.write_text(USER_CODE)
    bad.write_text(MISTAKES)
    options = ["--strict", "--python-version", "3.11", "--config-file", str(REPO / "pyproject.toml")]
    done = mypy(*options, str(good), cwd=tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    done = mypy(*options, str(bad), cwd=tmp_path)
    assert done.returncode == 1
    assert 'bad.py:3: error' in done.stdout and 'bad.py:4: error: Unexpected keyword argument "max_influence"' \
        in done.stdout, done.stdout

"""scripts/dev's incremental set-up: the build stamp changes exactly when the installed build must be
redone, and the extension under test is the one built from the tree as it is now."""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO, unavailable

STAMP = REPO / ".venv" / ".skinlod-build-stamp"


def stamp(tree: Path) -> str:
    proc = subprocess.run(["bash", str(tree / "scripts" / "dev"), "stamp"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    value = proc.stdout.strip()
    assert len(value) == 64
    return value


@pytest.fixture
def tree(tmp_path) -> Path:
    """A copy of what the stamp reads (no .venv: the copy's stamp uses python3)."""
    copy = tmp_path / "skinlod"
    for part in ("cpp", "python", "scripts", "requirements"):
        shutil.copytree(REPO / part, copy / part, ignore=shutil.ignore_patterns("__pycache__"))
    (copy / "tools").mkdir()
    for part in ("CMakeLists.txt", "pyproject.toml", "tools/vendored.txt", "tools/package-lock.json"):
        shutil.copy2(REPO / part, copy / part)
    return copy


def test_the_stamp_follows_what_the_build_is_made_of(tree):
    base = stamp(tree)
    assert stamp(tree) == base

    api = tree / "python" / "skinlod" / "api.py"
    api.write_text(api.read_text() + "\n# an edit of a Python file: no reinstall\n")
    assert stamp(tree) == base

    for changed in ("cpp/skinlod/simplify.cc", "CMakeLists.txt", "pyproject.toml", "requirements/ci.txt",
                    "python/skinlod/_version.py", "tools/vendored.txt", "tools/package-lock.json"):
        path = tree / changed
        original = path.read_bytes()
        path.write_bytes(original + b"\n")
        assert stamp(tree) != base, changed
        path.write_bytes(original)
        assert stamp(tree) == base, changed

    (tree / "python" / "skinlod" / "new_module.py").write_text("")  # the editable install maps files by name
    assert stamp(tree) != base


def test_the_extension_under_test_is_not_stale():
    """The set-up's stamp in .venv matches the tree: the tests run the C++ as it is now."""
    if Path(sys.prefix).resolve() != (REPO / ".venv").resolve():
        unavailable(f"not running from {REPO / '.venv'} (scripts/dev test does)")
    assert STAMP.is_file(), "no build stamp: run scripts/dev setup"
    assert STAMP.read_text().strip() == stamp(REPO), "C++ or build files changed since the last build: run scripts/dev setup"


def test_an_unchanged_tree_sets_up_without_building():
    if not STAMP.is_file() or STAMP.read_text().strip() != stamp(REPO):
        pytest.fail("the tree changed since the last set-up (see test_the_extension_under_test_is_not_stale): "
                    "not running scripts/dev setup under a running test session", pytrace=False)
    proc = subprocess.run(["bash", str(REPO / "scripts" / "dev"), "setup"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "build up to date" in proc.stderr and "pip install" not in proc.stderr, proc.stderr

"""The suite's own rules (issue 27): one rule for "are we in CI" and for a missing component, in
conftest.py, used by every test; xfails strict. A CI run never passes by skipping what it lacks."""
from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

import conftest

TESTS = Path(__file__).resolve().parent
# Spelled in two parts so that this file does not match itself.
FORBIDDEN = ["pytest" + ".skip(", "import" + "orskip(", ".skip" + "if(", "mark" + ".skip(",
             'environ.get("' + 'CI"', "environ.get('" + "CI'", 'environ["' + 'CI"]', 'getenv("' + 'CI"']


def _suite_files() -> list[Path]:
    return sorted(p for p in TESTS.glob("*.py") if p.name != "conftest.py")


def test_no_skip_and_no_reading_of_ci_outside_conftest():
    offenders = [f"{path.name}:{n}: {line.strip()}" for path in _suite_files()
                 for n, line in enumerate(path.read_text().splitlines(), start=1)
                 if any(needle in line for needle in FORBIDDEN)]
    assert not offenders, "use conftest's unavailable() / require_*() / IN_CI instead:\n" + "\n".join(offenders)


def _xfail_calls(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "xfail":
            yield node


def test_every_xfail_is_strict_and_names_its_exception():
    """A strict xfail fails once the miss is fixed (XPASS); ``raises`` keeps a crash from passing as the miss."""
    loose = []
    for path in _suite_files():
        for call in _xfail_calls(ast.parse(path.read_text())):
            keywords = {k.arg: k.value for k in call.keywords}
            strict = keywords.get("strict")
            if not (isinstance(strict, ast.Constant) and strict.value is True) or "raises" not in keywords:
                loose.append(f"{path.name}:{call.lineno}")
    assert not loose, "xfail without strict=True and raises=: " + ", ".join(loose)


@pytest.mark.parametrize("value, expected", [
    (None, False), ("", False), ("0", False), ("false", False), ("False", False), ("no", False), ("off", False),
    ("1", True), ("true", True), ("TRUE", True), ("yes", True), ("on", True), (" true ", True)])
def test_ci_is_read_one_way(value, expected):
    assert conftest.is_set(value) is expected


def test_a_missing_component_skips_outside_ci_and_fails_in_it(monkeypatch):
    monkeypatch.setattr(conftest, "IN_CI", False)
    with pytest.raises(pytest.skip.Exception, match="MISSING Ray"):
        conftest.require_module("skinlod_no_such_module", "Ray")
    monkeypatch.setattr(conftest, "IN_CI", True)
    with pytest.raises(pytest.fail.Exception, match="MISSING Ray .*no_such_module"):
        conftest.require_module("skinlod_no_such_module", "Ray")
    monkeypatch.setenv("SKINLOD_CHROMIUM", "/nonexistent/chromium")
    with pytest.raises(pytest.fail.Exception, match="Chromium not at /nonexistent/chromium"):
        conftest.require_chromium()
    monkeypatch.setenv("SKINLOD_DATA", "/nonexistent")
    with pytest.raises(pytest.fail.Exception, match="third-party data file not available: /nonexistent/khronos"):
        conftest.data_file("khronos/Fox.glb")
    with pytest.raises(pytest.fail.Exception, match="third-party data not available"):
        conftest.data_folder()


@pytest.mark.parametrize("ci", ["1", "true"])
def test_with_ci_set_and_no_data_a_data_test_fails_in_one_line(ci, tmp_path):
    """The real thing, in a fresh pytest: CI=1 or CI=true with SKINLOD_DATA at nothing fails, never skips."""
    env = {**os.environ, "CI": ci, "SKINLOD_DATA": str(tmp_path / "none")}
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-rfs", "-p", "no:cacheprovider",
                           str(TESTS / "test_io_validator.py") + "::test_validates_a_real_file"],
                          capture_output=True, text=True, timeout=120, env=env, cwd=TESTS.parent)
    assert done.returncode == 1, done.stdout[-2000:]
    assert "1 failed" in done.stdout and "skipped" not in done.stdout.split("short test summary")[-1], done.stdout
    line = next(x for x in done.stdout.splitlines() if x.startswith("FAILED"))
    assert f"MISSING third-party data file not available: {tmp_path / 'none'}" in line and f"CI={ci}" in line, line

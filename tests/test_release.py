"""The release checklist as code: one version, a changelog entry for it, metadata ranges that the
development lock satisfies, CI running exactly the README's test command."""
from __future__ import annotations

import importlib.metadata
import re
import subprocess
import sys
import tomllib
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

from conftest import REPO
from skinlod import __version__

PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())
LOCK = REPO / "requirements" / "ci.txt"


def lock_pins() -> dict[str, str]:
    pins = {}
    for line in LOCK.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, sep, version = line.partition("==")
            assert sep and version and not any(c in version for c in "<>=,;"), f"not an exact pin: {line!r}"
            pins[canonicalize_name(name)] = version
    return pins


def test_the_version_is_written_once():
    assert re.fullmatch(r"\d+\.\d+\.\d+", __version__)
    assert "version" in PYPROJECT["project"]["dynamic"] and "version" not in PYPROJECT["project"]
    assert PYPROJECT["tool"]["scikit-build"]["metadata"]["version"]["input"] == "python/skinlod/_version.py"
    hits = [p for p in (REPO / "python").rglob("*.py") if re.search(r"^__version__\s*=", p.read_text(), re.M)]
    assert [p.name for p in hits] == ["_version.py"]
    assert importlib.metadata.version("skinlod") == __version__  # the installed metadata is not stale


def test_skinlod_version_prints_it():
    console_script = Path(sys.executable).parent / "skinlod"  # the entry point pip installed
    proc = subprocess.run([str(console_script), "--version"], capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stdout.strip() == f"skinlod {__version__}", proc


def test_the_changelog_has_the_current_version():
    headings = re.findall(r"^## (\S+)", (REPO / "CHANGELOG.md").read_text(), re.M)
    assert __version__ in headings, headings


def test_metadata_has_ranges_and_the_lock_satisfies_them():
    pins = lock_pins()
    project = PYPROJECT["project"]
    requirements = list(project["dependencies"]) + PYPROJECT["build-system"]["requires"]
    for extra in ("test", "plot"):
        requirements += project["optional-dependencies"][extra]
    for text in requirements:
        req = Requirement(text)
        assert not any(spec.operator in ("==", "===") for spec in req.specifier), f"pinned in metadata: {text}"
        name = canonicalize_name(req.name)
        assert name in pins, f"{req.name} is not in {LOCK.name}"
        assert req.specifier.contains(pins[name], prereleases=True), f"{LOCK.name} has {req.name}=={pins[name]}, outside {text}"
    assert pins["numpy"] == "1.26.4"  # the oldest numpy the metadata allows (bpy 5.0 needs <2)


def test_the_venv_runs_the_locked_versions():
    pins = lock_pins()
    for name in ("numpy", "pygltflib", "pytest", "scikit-build-core", "pybind11"):
        assert importlib.metadata.version(name) == pins[name], name


def test_ci_runs_exactly_the_readme_test_command():
    readme = (REPO / "README.md").read_text()
    assert "scripts/dev test " in readme
    commands = [l for l in (REPO / ".ci" / "run").read_text().splitlines() if l.strip() and not l.startswith("#")]
    assert commands[-1] == "exec scripts/dev test"

"""Shared fixtures, and the ONE rule for "are we in CI" and for a missing component.

A component is anything a test needs that the set-up (``scripts/dev setup``) installs or the checkout's
neighbourhood provides: the shared third-party data (``../shared/data`` or ``$SKINLOD_DATA``), node and
the npm packages in ``tools/node_modules`` (the glTF validator, gltfpack, three, playwright-core),
Debian's Chromium (``$SKINLOD_CHROMIUM``), Blender's ``bpy``, Ray, cmake, the console script. Tests
ask for one through the ``require_*`` functions below, which all end in :func:`unavailable`: outside
CI the test skips saying what is missing; in CI (``CI`` set to anything but empty, 0, false, no, off:
``CI=1`` and ``CI=true`` alike) it FAILS with one line naming what is missing. No other file decides
either (tests/test_suite_rules.py greps the suite for a skip or a read of ``CI`` outside this file).
Cases that only run when asked (``SKINLOD_SLOW=1``) are left out of the collection, not skipped.
"""
from __future__ import annotations

import importlib.util
import os
import shutil
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
DATA_MISSING = "third-party data"  # every skip for a missing data file says this, to be counted below
NODE_MODULES = REPO / "tools" / "node_modules"
SETUP = "scripts/dev setup installs it"


def is_set(value: str | None) -> bool:
    """How CI and SKINLOD_SLOW are read: set unless empty, 0, false, no or off (any case)."""
    return (value or "").strip().lower() not in ("", "0", "false", "no", "off")


IN_CI = is_set(os.environ.get("CI"))
SLOW = is_set(os.environ.get("SKINLOD_SLOW"))


def shared_data_dir() -> Path:
    """``$SKINLOD_DATA`` if set, else ``../shared/data`` next to the checkout."""
    env = os.environ.get("SKINLOD_DATA")
    return Path(env) if env else REPO.parent / "shared" / "data"


def unavailable(reason: str):
    """A component the test needs is missing: skip saying so, or in CI fail with that one line."""
    if IN_CI:
        pytest.fail(f"MISSING {reason} (CI={os.environ.get('CI')}: a missing component fails the run)", pytrace=False)
    pytest.skip(f"MISSING {reason}")


def slow_cases(*cases) -> list:
    """``cases`` when SKINLOD_SLOW is set, else none: an opt-in case is not collected rather than skipped."""
    return list(cases) if SLOW else []


def data_file(relative: str) -> Path:
    """Path of a file under the shared data folder, or skip (CI: fail) saying what is missing."""
    path = shared_data_dir() / relative
    if not path.is_file():
        unavailable(f"{DATA_MISSING} file not available: {path} (set SKINLOD_DATA to its folder)")
    return path


def data_folder(*relatives: str) -> Path:
    """The shared data folder, once every one of ``relatives`` is in it (skip / CI: fail otherwise)."""
    folder = shared_data_dir()
    missing = [r for r in relatives if not (folder / r).is_file()]
    if not folder.is_dir() or missing:
        what = f"{len(missing)} files, first {folder / missing[0]}" if missing else f"folder {folder}"
        unavailable(f"{DATA_MISSING} not available: {what} (set SKINLOD_DATA)")
    return folder


@pytest.fixture
def shared_data() -> Path:
    return data_folder()


def require_node_package(name: str) -> Path:
    """``tools/node_modules/<name>`` and node to run it (``npm ci`` in tools/ installs them)."""
    if shutil.which("node") is None:
        unavailable(f"node is not on PATH (apt-get install nodejs; {SETUP})")
    folder = NODE_MODULES / name
    if not (folder / "package.json").is_file():
        unavailable(f"npm package {name}: no {folder} (npm ci in tools/; {SETUP})")
    return folder


def require_validator() -> Path:
    """The Khronos glTF Validator where skinlod.io.validator finds it."""
    from skinlod.io.validator import ValidatorUnavailable, _node, find_validator

    try:
        _node()
        return find_validator()
    except ValidatorUnavailable as exc:
        unavailable(f"{exc} ({SETUP})")


def validator_report(path) -> dict:
    """skinlod.io.validator.validate(path), the validator required first."""
    require_validator()
    from skinlod.io.validator import validate

    return validate(path)


def require_chromium() -> Path:
    """Debian's Chromium, where tools/report_browser.mjs looks: ``$SKINLOD_CHROMIUM`` or /usr/bin/chromium."""
    path = Path(os.environ.get("SKINLOD_CHROMIUM") or "/usr/bin/chromium")
    if not path.exists():
        unavailable(f"Chromium not at {path} (apt-get install chromium, or set SKINLOD_CHROMIUM; {SETUP})")
    return path


def require_module(name: str, what: str) -> None:
    """A Python package of the development lock (requirements/ci.txt), such as bpy or ray."""
    try:
        found = importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        found = False
    if not found:
        unavailable(f"{what} (the Python package {name}) is not installed ({SETUP} from requirements/ci.txt)")


def require_bpy() -> None:
    require_module("bpy", "Blender's Python module")


def require_ray():
    """Ray, imported (with usage stats off: no network beyond loopback)."""
    require_module("ray", "Ray")
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    import ray

    return ray


def require_program(name: str, how: str) -> str:
    found = shutil.which(name)
    if found is None:
        unavailable(f"{name} is not on PATH ({how})")
    return found


# Screenshots the browser tests keep for a person to look at (one per test file), listed at the end of the run.
KEPT_SCREENSHOTS: list[Path] = []


@pytest.fixture(scope="session")
def screenshot_dir(tmp_path_factory) -> Path:
    folder = tmp_path_factory.getbasetemp() / "screenshots"
    folder.mkdir(exist_ok=True)
    return folder


def _data_line() -> str | None:
    folder = shared_data_dir()
    if folder.is_dir():
        return None
    then = f"they FAIL (CI={os.environ.get('CI')})" if IN_CI else "they skip"
    return f"{DATA_MISSING} MISSING: {folder} does not exist (set SKINLOD_DATA); the tests that read it: {then}"


def pytest_report_header(config):
    return [] if _data_line() else [f"{DATA_MISSING}: {shared_data_dir()}"]


@pytest.hookimpl(trylast=True)
def pytest_sessionstart(session):
    """The missing data folder in one line at the start, even with -q (which hides the header)."""
    line = _data_line()
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if line and reporter is not None:
        reporter.write_line(line, yellow=True, bold=True)


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    line = _data_line()
    reports = [r for key in ("skipped", "failed") for r in terminalreporter.stats.get(key, [])
               if "MISSING " in str(getattr(r, "longrepr", ""))]
    if line or reports:
        terminalreporter.write_sep("=", "missing components", yellow=True, bold=True)
        if line:
            terminalreporter.write_line(line)
        verb = "failed" if IN_CI else "skipped"
        reasons = sorted({str(r.longrepr).split("MISSING ", 1)[1].split(" (CI=")[0].split("\n")[0][:160]
                          for r in reports})
        terminalreporter.write_line(f"{len(reports)} tests {verb} for a missing component; {len(reasons)} distinct:")
        for reason in reasons[:8]:
            terminalreporter.write_line(f"  {reason}")
    if not SLOW:
        terminalreporter.write_line("opt-in cases not collected: SKINLOD_SLOW=1 adds them (the 428k-triangle file)")
    for path in KEPT_SCREENSHOTS:  # the browser tests' screenshots, for a person to look at
        terminalreporter.write_line(f"screenshot kept: {path}")

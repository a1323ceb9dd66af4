"""Shared fixtures: where the third-party data lives, and what happens when it or a tool is missing.

Outside CI a test whose data file or external tool (node, the glTF validator, three.js) is missing
skips, and the run says so in one line at its start and in its summary. With ``CI=true`` the same
test fails: a CI run never passes by skipping what it could not find.
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
IN_CI = os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")
DATA_MISSING = "third-party data"  # every skip for a missing data file says this, to be counted below


def shared_data_dir() -> Path:
    """``$SKINLOD_DATA`` if set, else ``../shared/data`` next to the checkout."""
    env = os.environ.get("SKINLOD_DATA")
    return Path(env) if env else REPO.parent / "shared" / "data"


def unavailable(reason: str):
    """Skip the test for a missing file or tool; with CI=true fail it instead."""
    if IN_CI:
        pytest.fail(f"{reason} (CI=true: a missing component fails the run instead of skipping)", pytrace=False)
    pytest.skip(reason)


def data_file(relative: str) -> Path:
    """Path of a file under the shared data folder, or skip (CI: fail) saying what is missing."""
    path = shared_data_dir() / relative
    if not path.is_file():
        unavailable(f"{DATA_MISSING} file not available: {path} (set SKINLOD_DATA to its folder)")
    return path


@pytest.fixture
def shared_data() -> Path:
    folder = shared_data_dir()
    if not folder.is_dir():
        unavailable(f"{DATA_MISSING} folder not available: {folder} (set SKINLOD_DATA)")
    return folder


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
    then = "they FAIL (CI=true)" if IN_CI else "they skip"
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
    skipped = [r for r in terminalreporter.stats.get("skipped", [])
               if DATA_MISSING in str(getattr(r, "longrepr", ""))]
    if line or skipped:
        terminalreporter.write_sep("=", "missing data", yellow=True, bold=True)
        terminalreporter.write_line(f"{line or DATA_MISSING + ' partly missing'}; {len(skipped)} tests skipped for it")
    for path in KEPT_SCREENSHOTS:  # the browser tests' screenshots, for a person to look at
        terminalreporter.write_line(f"screenshot kept: {path}")

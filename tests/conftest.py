"""Shared fixtures: where the third-party data lives, and skipping cleanly when it does not."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def shared_data_dir() -> Path:
    """``$SKINLOD_DATA`` if set, else ``../shared/data`` next to the checkout."""
    env = os.environ.get("SKINLOD_DATA")
    return Path(env) if env else REPO.parent / "shared" / "data"


def data_file(relative: str) -> Path:
    """Path of a file under the shared data folder, or skip the test saying what is missing."""
    path = shared_data_dir() / relative
    if not path.is_file():
        pytest.skip(f"third-party data file not available: {path} (set SKINLOD_DATA to its folder)")
    return path


@pytest.fixture
def shared_data() -> Path:
    folder = shared_data_dir()
    if not folder.is_dir():
        pytest.skip(f"third-party data folder not available: {folder} (set SKINLOD_DATA)")
    return folder


# Screenshots the browser tests keep for a person to look at (one per test file), listed at the end of the run.
KEPT_SCREENSHOTS: list[Path] = []


@pytest.fixture(scope="session")
def screenshot_dir(tmp_path_factory) -> Path:
    folder = tmp_path_factory.getbasetemp() / "screenshots"
    folder.mkdir(exist_ok=True)
    return folder


def pytest_terminal_summary(terminalreporter):
    for path in KEPT_SCREENSHOTS:
        terminalreporter.write_line(f"screenshot kept: {path}")

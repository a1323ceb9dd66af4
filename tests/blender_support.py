"""What the Blender tests share: the data files and bpy, both required in CI (``CI=true``), and the driver."""
from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO, shared_data_dir

DRIVER = Path(__file__).with_name("blender_driver.py")
IN_CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")


def _missing(reason: str):
    if IN_CI:
        pytest.fail(f"{reason} (CI=true: required)")
    pytest.skip(reason)


def require_bpy() -> None:
    if importlib.util.find_spec("bpy") is None:
        _missing("Blender's Python module (bpy) is not installed: scripts/dev setup installs it")


def data_path(relative: str) -> Path:
    path = shared_data_dir() / relative
    if not path.is_file():
        _missing(f"third-party data file not available: {path} (set SKINLOD_DATA to its folder)")
    return path


def build_extension_module():
    spec = importlib.util.spec_from_file_location("build_extension", REPO / "blender" / "build_extension.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_driver(args: list[str], tmp: Path, timeout: float = 900) -> subprocess.CompletedProcess:
    """The driver in a fresh Python with Blender's user folders inside ``tmp`` (never ~/.config)."""
    env = {**os.environ, "BLENDER_USER_RESOURCES": str(tmp / "blender_user")}
    done = subprocess.run([sys.executable, str(DRIVER), *args], env=env, capture_output=True, text=True,
                          timeout=timeout)
    if done.returncode != 0:
        raise AssertionError(f"blender_driver {args[0]} failed ({done.returncode}):\n{done.stderr[-4000:]}")
    return done


def run_cli(args: list[str], tmp: Path, timeout: float = 900) -> subprocess.CompletedProcess:
    env = {**os.environ, "BLENDER_USER_RESOURCES": str(tmp / "blender_user")}
    return subprocess.run([sys.executable, "-m", "skinlod.cli", *args], env=env, capture_output=True, text=True,
                          timeout=timeout)


def read_json(path: Path) -> dict:
    return json.loads(path.read_text())

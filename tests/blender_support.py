"""What the Blender tests share: the data files and bpy (conftest's rule: required in CI), and the driver."""
from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

from conftest import REPO, data_file, require_bpy  # noqa: F401 (require_bpy: the Blender tests' import)

DRIVER = Path(__file__).with_name("blender_driver.py")
data_path = data_file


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

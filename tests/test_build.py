"""A missing system library stops the build with one sentence naming the Debian package to install."""
from __future__ import annotations

import subprocess

import pytest

from conftest import REPO, require_program


@pytest.mark.parametrize("package, debian", [("Eigen3", "libeigen3-dev"), ("OpenMesh", "libopenmesh-dev")])
def test_missing_library_names_the_package(tmp_path, package, debian):
    cmake = require_program("cmake", "apt-get install cmake; scripts/dev setup installs it")
    proc = subprocess.run(
        [cmake, "-S", str(REPO), "-B", str(tmp_path), f"-DCMAKE_DISABLE_FIND_PACKAGE_{package}=ON"],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode != 0
    assert proc.stderr.count("CMake Error") == 1, proc.stderr
    assert f"apt-get install {debian}" in " ".join(proc.stderr.split())

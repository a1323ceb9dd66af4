"""The npm packages that commands run (three.js for the report page, the Khronos glTF Validator), found.

The wheel carries its own copies: the build copies the files listed in ``tools/vendored.txt`` from
``tools/node_modules`` (``npm ci`` in a checkout) into ``skinlod/_vendor/<package>/``, licences
included, so ``pip install skinlod`` is all that ``view``, ``lod --report`` and ``--validate`` need
(``--validate`` also needs Node.js to run the validator). :func:`find_package` looks, first match wins:

1. the package's own variable (``$SKINLOD_THREE``, ``$SKINLOD_VALIDATOR``), then ``$SKINLOD_TOOLS``
   (one folder for all of them). Every variable takes the same three forms: the package's folder
   itself, a ``node_modules`` folder holding it, or a folder whose ``node_modules`` holds it (such as
   a checkout's ``tools/``). A variable that is set but holds no such package is an error, never
   passed over;
2. the copy bundled in the installed package (``skinlod/_vendor``);
3. ``tools/node_modules`` of a skinlod checkout above this file or the working folder (development);
4. ``node_modules`` above the working folder, then ``$NODE_PATH``, then npm's global folder
   (``npm install -g NAME``).
"""
from __future__ import annotations

import functools
import os
import shutil
import subprocess
from collections.abc import Callable
from pathlib import Path

from skinlod.errors import SkinlodError

__all__ = ["PackageUnavailable", "find_package", "vendored_folder", "TOOLS_VARIABLE"]

TOOLS_VARIABLE = "SKINLOD_TOOLS"
VENDORED = Path(__file__).resolve().parent / "_vendor"


class PackageUnavailable(SkinlodError):
    """An npm package a command needs cannot be found; the message says how to get it."""


def vendored_folder(name: str) -> Path:
    """Where the installed package keeps its copy of npm package ``name`` (absent in a checkout)."""
    return VENDORED / name


def variable_candidates(value: str, name: str) -> list[Path]:
    """The folders a variable's value can mean: the package itself, a node_modules, or its parent."""
    folder = Path(value).expanduser()
    return [folder, folder / name, folder / "node_modules" / name]


def _checkout_candidates(name: str) -> list[Path]:
    out = []
    for start in (Path(__file__).resolve().parent, Path.cwd().resolve()):
        out += [folder / "tools" / "node_modules" / name for folder in (start, *start.parents)]
    return out


def _project_candidates(name: str) -> list[Path]:
    cwd = Path.cwd().resolve()
    out = [folder / "node_modules" / name for folder in (cwd, *cwd.parents)]
    out += [Path(p) / name for p in os.environ.get("NODE_PATH", "").split(os.pathsep) if p]
    return out


@functools.lru_cache(maxsize=None)
def _npm_global_root() -> Path | None:
    """npm's global ``node_modules`` (asked once per process; None without npm)."""
    npm = shutil.which("npm")
    if npm is None:
        return None
    try:
        done = subprocess.run([npm, "root", "-g"], capture_output=True, text=True, timeout=30, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return Path(done.stdout.strip()) if done.returncode == 0 and done.stdout.strip() else None


def _global_candidates(name: str) -> list[Path]:
    root = _npm_global_root()
    out = [] if root is None else [root / name]
    return out + [Path("/usr/local/lib/node_modules") / name, Path("/usr/lib/node_modules") / name]


def find_package(name: str, is_package: Callable[[Path], bool], variable: str, how_to_get: str,
                 error: type[PackageUnavailable] = PackageUnavailable) -> Path:
    """The folder of npm package ``name`` (see the module docstring for the order).

    ``is_package(folder)`` says whether a folder holds a usable copy; ``variable`` is the package's
    own environment variable. Raises ``error`` (a :class:`PackageUnavailable`; one line: ``how_to_get``)
    when none is found, or naming the variable when one is set to a folder without the package."""
    for var in (variable, TOOLS_VARIABLE):
        value = os.environ.get(var)
        if value:
            for folder in variable_candidates(value, name):
                if is_package(folder):
                    return folder
            raise error(f"{var}={value} holds no {name} package (looked in it, in its {name}/ and in "
                                     f"its node_modules/{name}/); unset it to use the copy skinlod carries")
    searched = [vendored_folder(name), *_checkout_candidates(name), *_project_candidates(name)]
    for folder in searched:
        if is_package(folder):
            return folder
    for folder in _global_candidates(name):
        if is_package(folder):
            return folder
    raise error(how_to_get)

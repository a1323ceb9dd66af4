"""The Khronos glTF Validator (npm ``gltf-validator``), run by Node.js through the bundled ``validate.mjs``.

The validator is optional: skinlod's results and exit codes never depend on it. It is looked for in
``$SKINLOD_TOOLS/node_modules`` (a folder such as the checkout's ``tools/``), in the ``tools/`` of a
checkout this package runs from, on ``$NODE_PATH`` and in npm's global folder
(``npm install -g gltf-validator``). When it is absent, :class:`ValidatorUnavailable` says in one line
how to get it.
"""
from __future__ import annotations

import functools
import json
import os
import shutil
import subprocess
from pathlib import Path
from typing import Sequence

from skinlod.errors import InputError, SkinlodError

SEVERITIES = {0: "error", 1: "warning", 2: "info", 3: "hint"}
PACKAGE = "gltf-validator"
RUNNER = Path(__file__).with_name("validate.mjs")
HOW_TO_GET = f"install Node.js and run `npm install -g {PACKAGE}` (or set SKINLOD_TOOLS to a folder whose node_modules has it)"


class ValidatorUnavailable(SkinlodError):
    """Node.js or the ``gltf-validator`` npm package cannot be found; the message says how to get them."""


def _node() -> str:
    node = shutil.which("node")
    if node is None:
        raise ValidatorUnavailable(f"glTF validator unavailable: node is not on PATH; {HOW_TO_GET}")
    return node


@functools.lru_cache(maxsize=None)
def _npm_global_root() -> Path | None:
    """npm's global ``node_modules`` (asked once per process; None without npm)."""
    npm = shutil.which("npm")
    if npm is None:
        return None
    try:
        done = subprocess.run([npm, "root", "-g"], capture_output=True, text=True, timeout=30, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return Path(done.stdout.strip()) if done.returncode == 0 and done.stdout.strip() else None


def _module_folders() -> list[Path]:
    """``node_modules`` folders to look in, first match wins."""
    folders = []
    if os.environ.get("SKINLOD_TOOLS"):
        folders.append(Path(os.environ["SKINLOD_TOOLS"]) / "node_modules")
    # A checkout (editable install, or PYTHONPATH=python): <repo>/tools/node_modules from `npm ci`.
    folders += [parent / "tools" / "node_modules" for parent in Path(__file__).resolve().parents]
    folders += [Path(p) for p in os.environ.get("NODE_PATH", "").split(os.pathsep) if p]
    return folders


def find_validator() -> Path:
    """Folder of the installed ``gltf-validator`` npm package, or :class:`ValidatorUnavailable`."""
    for folder in _module_folders():
        if (folder / PACKAGE / "package.json").is_file():
            return folder / PACKAGE
    global_root = _npm_global_root()
    if global_root is not None and (global_root / PACKAGE / "package.json").is_file():
        return global_root / PACKAGE
    raise ValidatorUnavailable(f"glTF validator not installed: {HOW_TO_GET}")


def validate(path: str | Path, max_issues: int = 1000, timeout: float = 120.0) -> dict:
    """Validate a ``.glb`` / ``.gltf`` file.

    Returns ``{"errors": int, "warnings": int, "infos": int, "hints": int, "messages": [str],
    "codes": {code: count}, "error_codes": {code: count}, "report": <the validator's full JSON report>}``;
    each message reads ``"error ACCESSOR_WEIGHTS_NON_NORMALIZED /meshes/0/...: text"``; ``codes`` counts
    every severity, ``error_codes`` the errors only.
    """
    return validate_files([path], max_issues, timeout)[0]


def validate_files(paths: Sequence[str | Path], max_issues: int = 1000, timeout: float = 120.0) -> list[dict]:
    """:func:`validate` of each file, in order, by one Node.js process (``timeout`` seconds per file)."""
    paths = [Path(p) for p in paths]
    for path in paths:
        if not path.is_file():
            raise InputError(f"{path}: no such file to validate")
    if not paths:
        return []
    node = _node()
    package = find_validator()
    try:
        done = subprocess.run([node, str(RUNNER), str(max_issues), str(package), *(str(p.resolve()) for p in paths)],
                              capture_output=True, text=True, timeout=timeout * len(paths), check=False)
    except subprocess.TimeoutExpired:
        raise SkinlodError(f"{paths[0]}: the glTF validator did not finish within {timeout:.0f} s a file") from None
    lines = done.stdout.splitlines()
    if done.returncode != 0 or len(lines) != len(paths):
        raise SkinlodError(f"{paths[0]}: the glTF validator failed: {done.stderr.strip() or done.returncode}")
    return [_summary(path, json.loads(line)) for path, line in zip(paths, lines)]


def _summary(path: Path, report: dict) -> dict:
    if "skinlodError" in report:
        raise SkinlodError(f"{path}: the glTF validator failed: {report['skinlodError']}")
    issues = report.get("issues", {})
    messages, codes, error_codes = [], {}, {}
    for message in issues.get("messages", []):
        severity = SEVERITIES.get(message.get("severity"), "issue")
        code = message.get("code")
        messages.append(f"{severity} {code} {message.get('pointer', '')}: {message.get('message')}")
        codes[code] = codes.get(code, 0) + 1
        if severity == "error":
            error_codes[code] = error_codes.get(code, 0) + 1
    return {"errors": issues.get("numErrors", 0), "warnings": issues.get("numWarnings", 0),
            "infos": issues.get("numInfos", 0), "hints": issues.get("numHints", 0),
            "messages": messages, "codes": codes, "error_codes": error_codes, "report": report}

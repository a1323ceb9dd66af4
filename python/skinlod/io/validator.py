"""The Khronos glTF Validator (npm ``gltf-validator``), run by Node.js through the bundled ``validate.mjs``.

The wheel carries the validator (``skinlod/_vendor/gltf-validator``, Apache-2.0, its licence beside
it); ``$SKINLOD_VALIDATOR`` or ``$SKINLOD_TOOLS`` may name another copy (see :mod:`skinlod.npm` for
the forms they take and the other places looked at). Node.js must be on PATH to run it. When either
is missing, :class:`ValidatorUnavailable` says in one line how to get it.
"""
from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path
from typing import Sequence

from skinlod.errors import InputError, SkinlodError
from skinlod.npm import PackageUnavailable, find_package

SEVERITIES = {0: "error", 1: "warning", 2: "info", 3: "hint"}
PACKAGE = "gltf-validator"
RUNNER = Path(__file__).with_name("validate.mjs")
VARIABLE = "SKINLOD_VALIDATOR"
HOW_TO_GET = (f"install Node.js (apt-get install nodejs) and `npm install -g {PACKAGE}`, or set {VARIABLE} to "
              "its npm package folder")


class ValidatorUnavailable(PackageUnavailable):
    """Node.js or the ``gltf-validator`` npm package cannot be found; the message says how to get them."""


def _node() -> str:
    node = shutil.which("node")
    if node is None:
        raise ValidatorUnavailable("glTF validator unavailable: Node.js (node) is not on PATH; install it "
                                   "(apt-get install nodejs), skinlod carries the validator itself")
    return node


def _is_validator(folder: Path) -> bool:
    return (folder / "package.json").is_file() and (folder / "index.js").is_file()


def find_validator() -> Path:
    """Folder of the ``gltf-validator`` npm package (the bundled copy, or see :mod:`skinlod.npm`), or
    :class:`ValidatorUnavailable`."""
    return find_package(PACKAGE, _is_validator, VARIABLE, f"glTF validator not installed: {HOW_TO_GET}",
                        error=ValidatorUnavailable)


def check_available() -> None:
    """Raises :class:`ValidatorUnavailable` unless Node.js and the validator are both there: what a
    command with ``--validate`` checks before any work."""
    _node()
    find_validator()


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

"""The Khronos glTF Validator (npm ``gltf-validator``), run through ``node tools/validate.mjs``.

The validator is a development tool of this repository (``tools/``, installed by ``npm ci``), not a
runtime dependency: :class:`ValidatorUnavailable` says what is missing so tests can skip.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

from skinlod.errors import InputError, SkinlodError

SEVERITIES = {0: "error", 1: "warning", 2: "info", 3: "hint"}


class ValidatorUnavailable(SkinlodError):
    """node, ``tools/validate.mjs`` or the ``gltf-validator`` npm package cannot be found."""


def find_tools_dir() -> Path:
    """``$SKINLOD_TOOLS`` or the checkout's ``tools/`` holding validate.mjs and node_modules/gltf-validator."""
    candidates = [Path(os.environ["SKINLOD_TOOLS"])] if os.environ.get("SKINLOD_TOOLS") else []
    here = Path(__file__).resolve()
    candidates += [parent / "tools" for parent in here.parents] + [Path.cwd() / "tools"]
    for folder in candidates:
        if (folder / "validate.mjs").is_file():
            if not (folder / "node_modules" / "gltf-validator").is_dir():
                raise ValidatorUnavailable(f"{folder}/node_modules/gltf-validator missing: run `npm ci` in {folder}")
            return folder
    raise ValidatorUnavailable("tools/validate.mjs not found (set SKINLOD_TOOLS to the repository's tools/ folder)")


def validate(path: str | Path, max_issues: int = 1000, timeout: float = 120.0) -> dict:
    """Validate a ``.glb`` / ``.gltf`` file.

    Returns ``{"errors": int, "warnings": int, "infos": int, "hints": int, "messages": [str],
    "codes": {code: count}, "report": <the validator's full JSON report>}``; each message reads
    ``"error ACCESSOR_WEIGHTS_NON_NORMALIZED /meshes/0/...: text"``.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file to validate")
    node = shutil.which("node")
    if node is None:
        raise ValidatorUnavailable("node (Node.js) is not on PATH")
    tools = find_tools_dir()
    try:
        done = subprocess.run([node, str(tools / "validate.mjs"), str(path.resolve()), str(max_issues)],
                              capture_output=True, text=True, timeout=timeout, check=False)
    except subprocess.TimeoutExpired:
        raise SkinlodError(f"{path}: the glTF validator did not finish within {timeout:.0f} s") from None
    if done.returncode != 0:
        raise SkinlodError(f"{path}: the glTF validator failed: {done.stderr.strip() or done.returncode}")
    report = json.loads(done.stdout)
    issues = report.get("issues", {})
    messages, codes = [], {}
    for message in issues.get("messages", []):
        severity = SEVERITIES.get(message.get("severity"), "issue")
        messages.append(f"{severity} {message.get('code')} {message.get('pointer', '')}: {message.get('message')}")
        codes[message.get("code")] = codes.get(message.get("code"), 0) + 1
    return {"errors": issues.get("numErrors", 0), "warnings": issues.get("numWarnings", 0),
            "infos": issues.get("numInfos", 0), "hints": issues.get("numHints", 0),
            "messages": messages, "codes": codes, "report": report}

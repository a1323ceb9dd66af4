"""Finding three.js for the report page and packing the modules it needs.

skinlod does not ship three.js. ``find_three()`` looks, in order, at:

1. ``$SKINLOD_THREE``: a folder holding three's npm package (``build/three.module.js``);
2. ``tools/node_modules/three`` of a skinlod checkout above this file (the development venv lives
   inside the checkout) or above the working directory;
3. ``node_modules/three`` above the working directory (a project's own ``npm install three``);
4. the global npm folder (``npm install -g three``): ``npm root -g``, /usr/local/lib and /usr/lib.

``three_modules(folder)`` returns the ES modules the page imports (three, GLTFLoader, OrbitControls and
what they import), each with its relative imports rewritten to bare specifiers that the page's import
map resolves to in-page blob URLs: a page opened from disk cannot fetch sibling files.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

from skinlod.errors import InputError

__all__ = ["ThreeModules", "find_three", "three_modules", "MISSING_HINT"]

ENTRY = "build/three.module.js"
ADDONS = ("examples/jsm/loaders/GLTFLoader.js", "examples/jsm/controls/OrbitControls.js")
MISSING_HINT = ("three.js not found: run 'npm install -g three' (or 'npm ci' in a skinlod checkout's tools/), "
                "or set SKINLOD_THREE to the folder of three's npm package")

# `import ... from '...'`, `export ... from '...'` and bare `import '...'` (no dynamic import() in these files).
_IMPORT = re.compile(r"""((?:\bimport|\bexport)\b[^'";]*?\bfrom\s*|\bimport\s*)(['"])([^'"\n]+)\2""")


@dataclass(frozen=True)
class ThreeModules:
    """The page's modules: bare specifier -> source text. ``"three"`` is three itself; the others are
    ``"three/<path in the package>"``, e.g. ``"three/examples/jsm/loaders/GLTFLoader.js"``."""

    folder: Path
    version: str
    sources: dict[str, str]


def _is_three(folder: Path) -> bool:
    return (folder / ENTRY).is_file() and all((folder / a).is_file() for a in ADDONS)


def _checkout_candidates() -> list[Path]:
    starts = [Path(__file__).resolve().parent, Path.cwd().resolve()]
    out = []
    for start in starts:
        for folder in (start, *start.parents):
            out.append(folder / "tools" / "node_modules" / "three")
    for folder in (Path.cwd().resolve(), *Path.cwd().resolve().parents):
        out.append(folder / "node_modules" / "three")
    return out


def _global_candidates() -> list[Path]:
    out = []
    npm = shutil.which("npm")
    if npm:
        try:
            root = subprocess.run([npm, "root", "-g"], capture_output=True, text=True, timeout=20).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            root = ""
        if root:
            out.append(Path(root) / "three")
    out += [Path("/usr/local/lib/node_modules/three"), Path("/usr/lib/node_modules/three")]
    return out


def find_three() -> Path:
    """The folder of three's npm package (see the module docstring for the lookup); InputError naming how
    to get it when none is found, or when $SKINLOD_THREE is set to something else."""
    env = os.environ.get("SKINLOD_THREE")
    if env:
        folder = Path(env).expanduser()
        if not _is_three(folder):
            raise InputError(f"SKINLOD_THREE={env} is not three's npm package folder (no {ENTRY} and "
                             f"{', '.join(ADDONS)} in it)")
        return folder
    for folder in _checkout_candidates():
        if _is_three(folder):
            return folder
    for folder in _global_candidates():
        if _is_three(folder):
            return folder
    raise InputError(MISSING_HINT)


def _specifier(relative: str) -> str:
    return "three" if relative == ENTRY else f"three/{relative}"


def three_modules(folder: Path | None = None) -> ThreeModules:
    """Sources of three.js, its add-ons in ADDONS and everything they import from the package."""
    folder = find_three() if folder is None else Path(folder)
    root = folder.resolve()
    try:
        version = json.loads((folder / "package.json").read_text()).get("version", "?")
    except (OSError, ValueError):
        version = "?"
    sources: dict[str, str] = {}
    pending = [ENTRY, *ADDONS]
    while pending:
        relative = pending.pop()
        key = _specifier(relative)
        if key in sources:
            continue
        path = root / relative
        text = path.read_text(encoding="utf-8")

        def rewrite(match: re.Match) -> str:
            target = match.group(3)
            if not target.startswith("."):
                return match.group(0)  # 'three' and other bare names are already in the map
            resolved = (path.parent / target).resolve()
            if not resolved.is_file() or root not in resolved.parents:
                return match.group(0)  # e.g. an example path in a comment
            inner = resolved.relative_to(root).as_posix()
            pending.append(inner)
            return f"{match.group(1)}{match.group(2)}{_specifier(inner)}{match.group(2)}"

        sources[key] = _IMPORT.sub(rewrite, text)
    return ThreeModules(folder=folder, version=version, sources=sources)

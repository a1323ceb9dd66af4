"""Finding three.js for the report page and packing the modules it needs.

The wheel carries three.js (npm's ``three``, MIT; its licence beside it in ``skinlod/_vendor/three``).
``find_three()`` takes that copy, or another one named by ``$SKINLOD_THREE`` (or ``$SKINLOD_TOOLS``):
see :mod:`skinlod.npm` for the forms a variable takes and the order of the other places looked at.

``three_modules(folder)`` returns the ES modules the page imports (three, GLTFLoader, OrbitControls and
what they import), each with its relative imports rewritten to bare specifiers that the page's import
map resolves to in-page blob URLs: a page opened from disk cannot fetch sibling files.
"""
from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

from skinlod.npm import find_package

__all__ = ["ThreeModules", "find_three", "three_modules", "MISSING_HINT"]

ENTRY = "build/three.module.js"
ADDONS = ("examples/jsm/loaders/GLTFLoader.js", "examples/jsm/controls/OrbitControls.js")
VARIABLE = "SKINLOD_THREE"
MISSING_HINT = ("three.js not found: this skinlod was installed without the copy its wheel carries; run "
                "'npm install -g three' (or 'npm ci' in a skinlod checkout's tools/), or set SKINLOD_THREE to "
                "three's npm package folder")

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


def find_three() -> Path:
    """The folder of three's npm package (see the module docstring); :class:`skinlod.npm.PackageUnavailable`
    saying how to get it when none is found, or when a variable names a folder without it."""
    return find_package("three", _is_three, VARIABLE, MISSING_HINT)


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

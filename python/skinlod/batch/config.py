"""The batch config file (TOML): defaults for every asset, then per-asset overrides matched by glob.

    [defaults]
    ratios = [0.5, 0.25, 0.1]
    poses = "anim:16"

    [[assets]]
    match = "robots/*.glb"          # relative path under its source root; * also crosses folders
    targets = [2000, 500]           # replaces the default ratios for these assets
    importance = { Head = 4 }

A pattern without ``/`` is matched against the file name as well. Overrides apply in file order, the
later winning. Precedence: built-in defaults < ``[defaults]`` < options given on the command line
< ``[[assets]]`` overrides. Every error names the file, the line and the key.
"""
from __future__ import annotations

import fnmatch
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from skinlod.errors import InputError

from . import settings as known


@dataclass
class Override:
    pattern: str
    changes: dict[str, Any]
    line: int

    def matches(self, relative: str) -> bool:
        if fnmatch.fnmatchcase(relative, self.pattern):
            return True
        return "/" not in self.pattern and fnmatch.fnmatchcase(relative.rsplit("/", 1)[-1], self.pattern)


@dataclass
class BatchConfig:
    defaults: dict[str, Any] = field(default_factory=dict)
    overrides: list[Override] = field(default_factory=list)
    path: Path | None = None

    def effective(self, relative: str, command_line: dict[str, Any]) -> dict[str, Any]:
        """The settings of the asset at ``relative``: built-in < [defaults] < command line < overrides."""
        out = known.apply(known.defaults(), self.defaults)
        out = known.apply(out, command_line)
        for override in self.overrides:
            if override.matches(relative):
                out = known.apply(out, override.changes)
        return out


def _section_lines(lines: list[str]) -> list[tuple[str, int]]:
    """(header, line number) of every table header, in order; ('', 0) stands for the top level."""
    out = [("", 0)]
    for number, line in enumerate(lines, 1):
        match = re.match(r"\s*(\[\[?)\s*([A-Za-z0-9_.\"' -]+?)\s*\]\]?\s*(#.*)?$", line)
        if match:
            out.append((match.group(2), number))
    return out


def _key_line(lines: list[str], header: str, occurrence: int, key: str) -> int:
    """The line of ``key = ...`` inside the ``occurrence``-th table called ``header`` (0 if unknown)."""
    sections = _section_lines(lines)
    starts = [n for name, n in sections if name == header]
    if occurrence >= len(starts):
        return 0
    start = starts[occurrence]
    ends = [n for _, n in sections if n > start]
    end = ends[0] if ends else len(lines) + 1
    pattern = re.compile(r"\s*[\"']?" + re.escape(key) + r"[\"']?\s*=")
    for number in range(start + 1, end):
        if pattern.match(lines[number - 1]):
            return number
    return start


def _checked_table(table: Any, where: str, lines: list[str], header: str, occurrence: int,
                   source: Path, allow: tuple[str, ...] = ()) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise InputError(f"{source}: {where} must be a table")
    out = {}
    for key, value in table.items():
        if key in allow:
            continue
        try:
            out[key] = known.check(key, value)
        except ValueError as exc:
            line = _key_line(lines, header, occurrence, key)
            raise InputError(f"{source}:{line}: {where}: key '{key}': {exc}") from None
    return out


def load_config(path: Path) -> BatchConfig:
    """Read and check a batch config; InputError naming the line and the key of the first problem."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: no such config file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read the config ({exc})") from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from None
    lines = text.splitlines()
    unknown = [k for k in doc if k not in ("defaults", "assets")]
    if unknown:
        line = next((n for name, n in _section_lines(lines) if name == unknown[0]), 0) or \
            _key_line(lines, "", 0, unknown[0])
        raise InputError(f"{path}:{line}: unknown key '{unknown[0]}' (expected [defaults] and [[assets]] tables)")
    config = BatchConfig(path=path)
    config.defaults = _checked_table(doc.get("defaults", {}), "[defaults]", lines, "defaults", 0, path)
    entries = doc.get("assets", [])
    if not isinstance(entries, list):
        raise InputError(f"{path}: 'assets' must be an array of tables ([[assets]])")
    for i, entry in enumerate(entries):
        where = f"[[assets]] #{i + 1}"
        line = _key_line(lines, "assets", i, "match")
        if not isinstance(entry, dict) or not isinstance(entry.get("match"), str) or not entry["match"]:
            raise InputError(f"{path}:{line}: {where}: key 'match': a glob of the assets it applies to is required")
        changes = _checked_table(entry, where, lines, "assets", i, path, allow=("match",))
        config.overrides.append(Override(entry["match"], changes, line))
    return config

"""What a run tells the user: one line per mesh at most; routine notes only on request (``--verbose``).

The run's report (:attr:`skinlod.pipeline.LodRun.report`) holds every note of the reader, the core and
the budget, each mesh's prefixed with its name. Routine ones (welding stored vertices, dropping
degenerate faces) and ones another note implies (seam corners released, then the seam rules dropped at
the same face count) are detail: they go to ``--verbose`` and to the timings JSON, never lost.
"""
from __future__ import annotations

import re
from typing import Sequence

# Notes that describe normal work on ordinary input: shown with --verbose only.
ROUTINE = (re.compile(r"^welded \d+ stored vertices into \d+$"),
           re.compile(r"^removed \d+ degenerate faces"),
           re.compile(r"^level \d+ removes \d+ joint"))  # bone LOD: the names (the counts stay shown)
# The core's counts of what it repaired or gave up, as report lines (a zero count says nothing).
_CORE_NOTES = (
    ("split_vertices", "duplicated {} vertices so that non-manifold faces could be kept"),
    ("degenerate_faces", "removed {} degenerate faces (repeated corner or zero area)"),
    ("duplicate_faces", "removed {} duplicate faces"),
    ("unreferenced_vertices", "left out {} vertices used by no face"),
    ("capped_input_vertices", "reduced {} input vertices to {cap} influences"),
    ("corners_released_at", "seam corners released at {} faces (no collapse left that kept them)"),
    ("seams_released_at", "seam rules dropped at {} faces (no collapse left that kept the seams)"),
)
# A note made redundant by a stronger one about the same faces of the same mesh.
_RELEASED = re.compile(r"^seam corners released at (\d+) faces")
_DROPPED = re.compile(r"^seam rules dropped at (\d+) faces")


def split_by_mesh(report: Sequence[str], mesh_names: Sequence[str]) -> tuple[list[str], dict[str, list[str]]]:
    """(file-level notes, mesh name -> its notes without the prefix), meshes in ``mesh_names`` order."""
    names = sorted({n for n in mesh_names if n}, key=len, reverse=True)  # "Arm.L_LOD1" before "Arm.L"
    per_mesh: dict[str, list[str]] = {n: [] for n in mesh_names if n}
    general = []
    for line in report:
        owner = next((n for n in names if line.startswith(n + ": ")), None)
        if owner is None:
            general.append(line)
        else:
            per_mesh[owner].append(line[len(owner) + 2:])
    return general, per_mesh


def essential(notes: Sequence[str]) -> list[str]:
    """The notes of one mesh worth a default line: routine and implied ones left out, order kept."""
    dropped = {m.group(1) for n in notes if (m := _DROPPED.match(n))}
    out = []
    for note in notes:
        if any(p.match(note) for p in ROUTINE):
            continue
        released = _RELEASED.match(note)
        if released and released.group(1) in dropped:
            continue
        if note not in out:
            out.append(note)
    return out


def note_lines(report: Sequence[str], mesh_names: Sequence[str], verbose: bool = False) -> list[str]:
    """The ``note:`` lines to print: every note with ``verbose``, else file-level notes and at most one
    line per mesh (its essential notes joined)."""
    if verbose:
        return [f"note: {line}" for line in report]
    general, per_mesh = split_by_mesh(report, mesh_names)
    lines = [f"note: {line}" for line in general]
    for name, notes in per_mesh.items():
        kept = essential(notes)
        if kept:
            lines.append(f"note: {name}: " + "; ".join(kept))
    return lines


def core_notes(stats: dict, cap: int | None) -> list[str]:
    """Report lines for the core's ``stats`` of one simplification (``cap``: its influence cap)."""
    return [label.format(stats[key], cap=cap) for key, label in _CORE_NOTES if stats.get(key)]

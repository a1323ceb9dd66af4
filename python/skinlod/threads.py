"""How many threads the core uses: every hardware thread unless told otherwise.

    skinlod.set_threads(1)      # e.g. in each of N worker processes on N cores
    skinlod.get_threads()       # -> 1
    skinlod.set_threads(None)   # back to every hardware thread

The setting is process-wide and applies to every later :func:`skinlod.simplify`. The levels do not
depend on it: the threads share the edges' solves, and the order of the collapses is sequential.
Meshes under about a thousand edges run on one thread whatever the setting.
"""
from __future__ import annotations

from skinlod import _core

__all__ = ["get_threads", "set_threads"]


def set_threads(n: int | None) -> None:
    """Use ``n`` threads (an int >= 1), or every hardware thread (None, the default)."""
    if n is not None and (isinstance(n, bool) or not isinstance(n, int) or n < 1):
        raise ValueError(f"threads must be an integer >= 1 or None, not {n!r}")
    _core.set_threads(0 if n is None else n)


def get_threads() -> int:
    """The number of threads a simplification uses now."""
    return int(_core.threads())

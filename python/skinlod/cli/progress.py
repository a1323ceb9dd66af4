"""Progress on stderr for long work: one line that redraws itself, silent when stderr is not a terminal."""
from __future__ import annotations

import sys
import time


class ProgressBar:
    """A one-line progress bar on stderr; silent when stderr is not a terminal or with --quiet."""

    def __init__(self, enabled: bool):
        self.enabled = enabled and sys.stderr.isatty()
        self._last = 0.0

    def __call__(self, label: str, done: int, total: int) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self._last < 0.1 and done < total:
            return
        self._last = now
        frac = min(1.0, done / total) if total else 1.0
        bar = "#" * int(30 * frac)
        sys.stderr.write(f"\r{label[:24]:<24} [{bar:<30}] {100 * frac:5.1f}%")
        sys.stderr.flush()

    def done(self) -> None:
        if self.enabled:
            sys.stderr.write("\r" + " " * 70 + "\r")
            sys.stderr.flush()

"""What the command line prints: names and paths come from the input, so everything goes out escaped
(skinlod.terminal), and an error is one line, cut at ERROR_LINE_CHARS."""
from __future__ import annotations

import sys

from skinlod.terminal import printable

PROG = "skinlod"
# An error line longer than this is cut (a 5,000-character URI or list of names says nothing more).
ERROR_LINE_CHARS = 1000


def say(text: object = "", file=None) -> None:
    """Print ``text`` with control characters escaped (newlines kept)."""
    print(printable(text, keep_newlines=True), file=file if file is not None else sys.stdout)


def one_line(text: object) -> str:
    """``text`` escaped (newlines too) and cut to ERROR_LINE_CHARS."""
    text = printable(text)
    return text if len(text) <= ERROR_LINE_CHARS else text[:ERROR_LINE_CHARS - 4] + " ..."


def error(message: object) -> None:
    """The one line on stderr for a failed command."""
    print(one_line(f"{PROG}: error: {message}"), file=sys.stderr)


def warning(message: object) -> None:
    print(one_line(f"{PROG}: warning: {message}"), file=sys.stderr)

"""Text from files made safe to print: names in a glTF file are attacker-chosen, and control characters
in them (``ESC ] 0 ; title BEL``, ``CR``, bidi overrides) would retitle the terminal, rewrite lines or
reorder what the user reads. Every such character is shown as an escape (``\\x1b``, ``\\u202e``)."""
from __future__ import annotations

import re

# Not printable: Unicode categories Cc, Cf, Cs, Co, Cn, Zl, Zp, Zs except the ASCII space (str.isprintable).
_SUSPECT = re.compile(r"[^\x20-\x7e]")


def _escaped(char: str) -> str:
    code = ord(char)
    return f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}" if code < 0x10000 else f"\\U{code:08x}"


def printable(text: object, keep_newlines: bool = False) -> str:
    """``str(text)`` with every non-printable character escaped (newlines kept with ``keep_newlines``)."""
    text = str(text)
    if not _SUSPECT.search(text):  # plain ASCII: the common case, untouched
        return text
    return "".join(c if c.isprintable() or (keep_newlines and c == "\n") else _escaped(c) for c in text)

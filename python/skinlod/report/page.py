"""Assembling the self-contained HTML page: the template, the data as JSON, and the gzipped payloads
(three.js modules, the .glb files, the error arrays) as base64 text inside the page."""
from __future__ import annotations

import base64
import gzip
import html
import json
import re
from importlib import resources

from .three_source import ThreeModules

__all__ = ["Payloads", "render_page"]


def _template(name: str) -> str:
    return resources.files("skinlod.report").joinpath(name).read_text(encoding="utf-8")


class Payloads:
    """Binary blobs of the page, gzipped and base64-encoded; ``add`` returns the id the page reads."""

    def __init__(self) -> None:
        self.blocks: list[str] = []
        self.sizes: dict[str, int] = {}  # kind -> bytes in the page

    def _encoded(self, data: bytes) -> str:
        text = base64.b64encode(gzip.compress(data, compresslevel=6, mtime=0)).decode("ascii")
        return "\n".join(text[i:i + 4096] for i in range(0, len(text), 4096))

    def add(self, data: bytes, kind: str) -> str:
        ident = str(len(self.blocks))
        text = self._encoded(data)
        self.blocks.append(f'<script type="application/octet-stream" id="blob-{ident}">{text}</script>')
        self.sizes[kind] = self.sizes.get(kind, 0) + len(text)
        return ident

    def add_module(self, specifier: str, source: str) -> None:
        text = self._encoded(source.encode("utf-8"))
        self.blocks.append(f'<script type="application/x-skinlod-module" data-specifier="{html.escape(specifier)}">'
                           f'{text}</script>')
        self.sizes["three.js"] = self.sizes.get("three.js", 0) + len(text)


def _script_safe(text: str) -> str:
    """Text that cannot end its <script> element early."""
    return re.sub(r"</(script)", r"<\\/\1", text, flags=re.IGNORECASE)


def render_page(*, title: str, subtitle: str, notes: list[str], table_html: str, heldout: str, footer: str,
                data: dict, payloads: Payloads, three: ThreeModules) -> str:
    """The whole page as text. ``data`` is the viewer's JSON (see viewer.js); ``notes`` are plain text."""
    for specifier, source in sorted(three.sources.items()):
        payloads.add_module(specifier, source)
    viewer = _template("viewer.js")
    if re.search(r"</script", viewer, flags=re.IGNORECASE):
        raise RuntimeError("viewer.js must not contain '</script'")
    values = {
        "TITLE": html.escape(title),
        "SUBTITLE": html.escape(subtitle),
        "GENERATOR": html.escape(data.get("generator", "skinlod")),
        "NOTES": "<br>".join(html.escape(n) for n in notes),
        "TABLE": table_html,
        "HELDOUT": html.escape(heldout),
        "FOOTER": footer,
        "DATA": _script_safe(json.dumps(data, separators=(",", ":"))),
        "PAYLOADS": "\n".join(payloads.blocks),
        "VIEWER": viewer,
    }
    # One pass, so a value that happens to contain @NAME@ is never substituted again.
    return re.sub(r"@([A-Z]+)@", lambda m: values[m.group(1)] if m.group(1) in values else m.group(0),
                  _template("page.html"))

"""``.. skinlod-cli::``: the command-line reference, generated from skinlod's own argparse parsers.

Every command gets a section with its usage line, its description, a table of its options (names,
argument, help with defaults filled in as ``--help`` shows them) and its epilog (examples, recipes),
so the page cannot drift from ``skinlod COMMAND --help``. The texts go in as literal text, never
parsed as markup (help strings hold globs such as ``*Finger*``).
"""
from __future__ import annotations

import argparse
from typing import Any

from docutils import nodes
from sphinx.util.docutils import SphinxDirective

from skinlod.cli import build_parser


def _commands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def _option_rows(parser: argparse.ArgumentParser) -> list[tuple[str, str]]:
    formatter = parser._get_formatter()
    rows = []
    for action in parser._actions:
        if action.help == argparse.SUPPRESS or isinstance(action, argparse._SubParsersAction):
            continue
        name = ", ".join(action.option_strings) if action.option_strings else action.dest
        if action.option_strings and action.nargs != 0:
            name += " " + formatter._format_args(action, formatter._get_default_metavar_for_optional(action))
        rows.append((name, formatter._expand_help(action) if action.help else ""))
    return rows


def _table(rows: list[tuple[str, str]]) -> nodes.table:
    table = nodes.table()
    group = nodes.tgroup(cols=2)
    table += group
    group += nodes.colspec(colwidth=30)
    group += nodes.colspec(colwidth=70)
    head = nodes.thead()
    group += head
    body = nodes.tbody()
    group += body
    for target, cells in ((head, [("option", "meaning")]), (body, rows)):
        for name, text in cells:
            row = nodes.row()
            row += nodes.entry("", nodes.paragraph("", "", nodes.literal(name, name)))
            row += nodes.entry("", nodes.paragraph(text, text))
            target += row
    return table


class CliReference(SphinxDirective):
    has_content = False

    def run(self) -> list[Any]:
        parser = build_parser()
        out: list[Any] = [nodes.literal_block(text=parser.format_usage().strip()),
                          nodes.paragraph(text=parser.description or "")]
        for name, command in _commands(parser).items():
            section = nodes.section(ids=[f"command-{name}"], names=[f"skinlod {name}"])
            section += nodes.title(text=f"skinlod {name}")
            section += nodes.literal_block(text=command.format_usage().strip())
            if command.description:
                section += nodes.paragraph(text=command.description)
            section += _table(_option_rows(command))
            if command.epilog:
                section += nodes.literal_block(text=command.epilog.strip())
            out.append(section)
        return out


def setup(app: Any) -> dict[str, Any]:
    app.add_directive("skinlod-cli", CliReference)
    return {"parallel_read_safe": True, "parallel_write_safe": True}

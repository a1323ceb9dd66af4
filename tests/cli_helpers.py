"""The command line run in-process, as the CLI tests call it."""
from __future__ import annotations

from skinlod.cli import main


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    """``skinlod argv`` in-process: (exit code, stdout, stderr); argparse's SystemExit becomes its code."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    captured = capsys.readouterr()
    return code, captured.out, captured.err

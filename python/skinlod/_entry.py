"""The ``skinlod`` command's entry point: the command runs in a child process (``python -m skinlod.cli``)
and this parent reports the child's death by a signal in one line, exit 1, like any other failure,
instead of the shell's bare "Bus error" and exit 135.

A process cannot report its own SIGBUS or SIGSEGV (the faulting instruction runs again after any
handler returns), so the report comes from outside. The parent imports nothing heavy (no numpy, no
extension, no bpy): it costs one Python start-up. SIGINT (Ctrl-C) reaches the child from the terminal
and the child says "interrupted"; SIGTERM and SIGHUP sent to the parent are passed on to the child.
``python -m skinlod`` is the same entry; ``python -m skinlod.cli`` and :func:`skinlod.cli.main` run
the command in the calling process.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
from typing import Sequence

# What a death by each signal usually means, for the one line.
CAUSES = {
    "SIGBUS": "a bus error: a memory-mapped file (a shared library of Python, numpy, skinlod or Blender's bpy) "
              "could not be paged in, because the file was replaced or truncated while in use (reinstalling or "
              "rebuilding them during the run) or the disk behind it failed; run the command again once nothing "
              "rewrites them",
    "SIGSEGV": "a segmentation fault: a bug in skinlod or a library it uses; please report it with the input file",
    "SIGKILL": "killed: usually the kernel's out-of-memory killer (a lower --max-memory, fewer --poses or a "
               "smaller input) or a time limit",
    "SIGABRT": "aborted by a library (its message, if any, is above)",
    "SIGILL": "an illegal instruction: the build does not match this processor",
    "SIGFPE": "an arithmetic fault: a bug; please report it with the input file",
    "SIGTERM": "terminated by another process",
    "SIGHUP": "the terminal was closed",
    "SIGINT": "interrupted",
    "SIGPIPE": "its output pipe was closed",
}


def _describe(code: int) -> str:
    try:
        name = signal.Signals(-code).name
    except ValueError:
        name = f"signal {-code}"
    return f"died of {name} ({CAUSES.get(name, 'a signal')})"


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    child = subprocess.Popen([sys.executable, "-m", "skinlod.cli", *argv])

    def pass_on(signum, _frame):
        if child.poll() is None:
            child.send_signal(signum)

    previous = {s: signal.signal(s, pass_on) for s in (signal.SIGTERM, signal.SIGHUP)}
    previous[signal.SIGINT] = signal.signal(signal.SIGINT, signal.SIG_IGN)  # the terminal sends it to both
    try:
        code = child.wait()
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    if code >= 0:
        return code
    command = next((a for a in argv if not a.startswith("-")), "the command")
    sys.stderr.write(f"skinlod: error: {command[:40]!r} {_describe(code)}\n")
    return 1


if __name__ == "__main__":
    sys.exit(main())

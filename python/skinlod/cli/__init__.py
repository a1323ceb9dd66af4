"""The ``skinlod`` command line: simplify, lod, batch, inspect, evaluate, view, demo.

One module per command (or pair of commands sharing their options): each has ``add_parser(sub)`` (or
``add_parsers``), which registers its subcommand and sets ``run``, the function that does the work and
returns the exit code. A new command is a new module listed in :func:`build_parser`.

Exit codes (the README's table): 0 success (every file written is valid glTF), 1 the input refused or the
work failed (one line on stderr says why: a bad file, a limit, a full disk, SIGINT / SIGTERM / SIGHUP,
an internal error; a death by a signal is reported by the ``skinlod`` entry, :mod:`skinlod._entry`),
2 bad usage (one line, and where to find --help).
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import warnings
from typing import Sequence

from skinlod import __version__
from skinlod.errors import InputError, SkinlodError

from . import batch, demo, evaluate, inspect, simplify, view
from .options import Parser
from .output import PROG, error


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog=PROG,
        description="Levels of detail for skinned glTF characters that still look right when they animate "
        "(Landreneau & Schaefer 2009: per-pose quadrics, new rest positions AND new skin weights).",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=simplify.RECIPES + "\nrun 'skinlod COMMAND --help' for a command's options and examples\n"
        "from Python: chain = skinlod.lod('hero.glb', ratios=[0.5, 0.25]); chain.save('out/hero.glb') "
        "(help(skinlod.lod); the reference docs: scripts/dev docs in a checkout)",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    simplify.add_parsers(sub)
    batch.add_parser(sub)
    inspect.add_parser(sub)
    evaluate.add_parser(sub)
    view.add_parser(sub)
    demo.add_parser(sub)
    return parser


# Signals that stop a run: turned into an exception, so that what is half done is cleaned up (temporary
# files) and the user reads one line, exit 1.
STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)


class Stopped(Exception):
    """A stop signal arrived (SIGTERM, SIGHUP)."""


def _stop(signum, _frame):
    raise Stopped(signal.Signals(signum).name)


def main(argv: Sequence[str] | None = None) -> int:
    # Arithmetic on a hostile file's NaN / overflowing values warns before the checks refuse it: the
    # user gets the one error line, not numpy's warnings.
    previous = {}
    if threading.current_thread() is threading.main_thread():  # only the main thread may set handlers
        previous = {s: signal.signal(s, _stop) for s in STOP_SIGNALS}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return _main(argv)
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    args.parser = parser
    try:
        return args.run(args)
    except (InputError, SkinlodError, ValueError) as exc:
        error(exc)
        return 1
    except MemoryError:  # the estimates (skinlod.limits) missed: still one line, not a traceback
        error("out of memory (fewer poses or a coarser input, or a lower --max-memory)")
        return 1
    except RecursionError:
        error("the input is nested too deeply to process")
        return 1
    except BrokenPipeError:  # e.g. `skinlod inspect x.glb | head`
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return 0
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        error(f"{where}{exc.strerror or exc}")
        return 1
    except KeyboardInterrupt:
        error("interrupted (SIGINT); the files not yet written were not written")
        return 1
    except Stopped as exc:
        error(f"stopped by {exc}; the files not yet written were not written")
        return 1
    except Exception as exc:  # a bug: still one line and exit 1 (SKINLOD_TRACEBACK=1 shows where)
        if os.environ.get("SKINLOD_TRACEBACK"):
            raise
        error(f"internal error ({type(exc).__name__}: {exc}); please report it with the input file "
              "(SKINLOD_TRACEBACK=1 shows where)")
        return 1

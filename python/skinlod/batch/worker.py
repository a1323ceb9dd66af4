"""One asset of a batch, start to end, in whatever process runs it (a local worker or a Ray task).

:func:`process_asset` takes a plain dict (a :class:`Task` as a dict: picklable, no open handles) and
returns a plain dict for the manifest; it never raises for a bad asset: the error is the record's
``error``. Its files are written under a staging folder inside the output folder and renamed into
place only once all of them are complete, so a killed run leaves no partial output (the runner
sweeps stale staging folders when it starts).
"""
from __future__ import annotations

import os
import resource
import shutil
import time
import uuid
from pathlib import Path
from typing import Any

from skinlod.errors import InputError, SkinlodError
from skinlod.threads import set_threads

from .levels import NeedsRun, make_lods, measure_outputs, output_names  # noqa: F401 (output_names: the runner)

STAGING = ".skinlod-staging"


def _reset_peak_memory() -> bool:
    """Reset this process's peak resident size (Linux: 5 > /proc/self/clear_refs), so the peak read
    afterwards is this asset's and not an earlier one's in the same worker."""
    try:
        with open("/proc/self/clear_refs", "w") as handle:
            handle.write("5")
        return True
    except OSError:
        return False


def _peak_memory_mb() -> float:
    try:
        with open("/proc/self/status") as handle:
            for line in handle:
                if line.startswith("VmHWM:"):
                    return round(int(line.split()[1]) / 1024.0, 1)
    except OSError:
        pass
    return round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1)


def publish(staged: list[tuple[Path, Path]]) -> None:
    """Move finished files into place (same file system: each rename is atomic).

    The one place a batch's outputs are committed; kept apart so that a shared safe-write helper can
    take it over."""
    for temporary, final in staged:
        final.parent.mkdir(parents=True, exist_ok=True)
        os.replace(temporary, final)


def process_asset(task: dict[str, Any]) -> dict[str, Any]:
    """Make one asset's LODs; the manifest record (``status`` "ok" or "failed" with ``error``)."""
    start = time.perf_counter()
    exact_peak = _reset_peak_memory()
    record: dict[str, Any] = {"asset": task["relative"], "source": task["source"], "status": "failed",
                              "input_hash": task["input_hash"], "settings_hash": task["settings_hash"],
                              "settings": task["settings"], "outputs": [], "levels": [], "error": None,
                              "notes": [], "worker": os.getpid()}
    set_threads(task.get("threads"))
    outdir = Path(task["outdir"])
    previous = task.get("check_only")
    if previous:  # up to date: measure its files (--evaluate / --validate) instead of making them again
        try:
            levels, validator = measure_outputs(Path(task["source"]), outdir, previous, task["settings"])
            return {**previous, "settings": task["settings"], "levels": levels, "validator": validator,
                    "checked_only": True, "check_seconds": round(time.perf_counter() - start, 3)}
        except NeedsRun:
            pass
        except (InputError, SkinlodError, ValueError, OSError):
            pass  # the files cannot be measured as they are: make them again
    staging = outdir / STAGING / uuid.uuid4().hex
    try:
        staged, levels, notes, validator = make_lods(Path(task["source"]), task["relative"], staging,
                                                     task["settings"])
        publish([(staging / name, outdir / name) for name in staged])
        record.update(status="ok", outputs=staged, levels=levels, notes=notes, validator=validator)
    except (InputError, SkinlodError, ValueError) as exc:  # the same input fails the same way again
        record["error"], record["failure"] = _one_line(exc), "input"
    except OSError as exc:
        record["error"] = _one_line(exc)
    except MemoryError:
        record["error"] = "out of memory"
    except Exception as exc:  # a bug must not stop the other assets; the record says what it was
        record["error"] = f"internal error {type(exc).__name__}: {_one_line(exc)}"
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    record["seconds"] = round(time.perf_counter() - start, 3)
    record["peak_memory_mb"] = _peak_memory_mb()
    record["peak_memory_scope"] = "asset" if exact_peak else "worker"
    return record


def _one_line(exc: BaseException) -> str:
    text = str(exc) or type(exc).__name__
    if isinstance(exc, OSError) and exc.strerror:
        text = f"{exc.filename}: {exc.strerror}" if exc.filename else exc.strerror
    return " ".join(text.split())

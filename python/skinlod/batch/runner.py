"""A batch from start to end: discover, settle each asset's settings, skip what is current, run the
rest on a backend (local workers or Ray), stream every record into the manifest, summarise.

Incremental: an asset is skipped when its manifest record succeeded with the same input fingerprint
(its bytes and external resources) and the same settings hash, and its outputs are all there.
Resumable: outputs appear only by rename once complete (:mod:`.worker`), the manifest is rewritten
after each asset, and stale staging folders are swept at start, so a batch killed at any moment
and run again ends with exactly the files of an uninterrupted run.
"""
from __future__ import annotations

import fcntl
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from skinlod import __version__
from skinlod.errors import InputError

from . import settings as known
from .config import BatchConfig
from .discovery import discover, fingerprint
from .local import run_local
from .manifest import Manifest
from .ray_backend import run_ray
from .worker import STAGING, process_asset

LOCK = ".skinlod-batch.lock"
SAVE_INTERVAL = 1.0  # seconds between manifest rewrites during a batch


@dataclass
class BatchSummary:
    total: int = 0
    processed: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)  # asset -> error
    checked: list[str] = field(default_factory=list)  # up to date, only measured (--evaluate / --validate)
    seconds: float = 0.0

    @property
    def up_to_date(self) -> list[str]:
        """Skipped assets that succeeded before (the others are in ``failed``): processed + up_to_date
        + failed count every asset once."""
        return [a for a in self.skipped if a not in self.failed]

    @property
    def unchanged_failures(self) -> int:
        return sum(a in self.failed for a in self.skipped)

    @property
    def exit_code(self) -> int:
        return 1 if self.failed else 0


def plan(sources: list[str | Path], outdir: Path, config: BatchConfig | None,
         command_line: dict[str, Any]) -> list[dict[str, Any]]:
    """One task per asset found: source, relative path, effective settings and their hash, fingerprint."""
    config = config or BatchConfig()
    tasks = []
    for asset in discover(sources, exclude=outdir):
        effective = config.effective(asset.relative, command_line)
        problem = known.consistent(effective)
        if problem:
            raise InputError(f"{asset.relative}: {problem}")
        try:
            input_hash = fingerprint(asset.path)
        except OSError as exc:
            input_hash = f"unreadable: {exc.strerror}"
        tasks.append({"relative": asset.relative, "source": str(asset.path.resolve()), "outdir": str(outdir.resolve()),
                      "settings": effective, "settings_hash": known.settings_hash(effective, __version__),
                      "input_hash": input_hash})
    return tasks


def _size(path: str) -> int:
    try:
        return Path(path).stat().st_size
    except OSError:
        return 0


def _lock(outdir: Path):
    handle = open(outdir / LOCK, "w")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.close()
        raise InputError(f"{outdir}: another skinlod batch is writing into this folder") from None
    return handle


def _remove_stale(outdir: Path, previous: dict[str, Any] | None, record: dict[str, Any]) -> list[str]:
    """Delete the files the manifest's previous record of this asset lists and the new one does not
    (only those: never a file the batch did not write): levels the settings no longer make, or every
    output of an asset that now fails (they were made from other bytes or settings); the notes say which."""
    if not previous:
        return []
    notes = []
    root = outdir.resolve()
    why = ("a level the current settings no longer make" if record.get("status") == "ok" else
           "made by an earlier run; the asset now fails")
    for name in sorted(set(previous.get("outputs", [])) - set(record.get("outputs", []))):
        stale = outdir / name
        if stale.is_file() and not stale.is_symlink() and root in stale.resolve().parents:
            stale.unlink()
            notes.append(f"removed {name}: {why}")
    return notes


def _missing_checks(record: dict[str, Any], settings: dict[str, Any]) -> bool:
    """Whether an up-to-date asset lacks a measurement its settings now ask for (--evaluate, --validate)."""
    if record.get("status") != "ok":
        return False
    evaluate = settings.get("evaluate") and any("held_out_rms_percent" not in level
                                                for level in record.get("levels") or [{}])
    validate = settings.get("validate") and (record.get("validator") or {}).get("errors") is None
    return bool(evaluate or validate)


def run_batch(sources: list[str | Path], outdir: Path, *, config: BatchConfig | None = None,
              command_line: dict[str, Any] | None = None, jobs: int = 1, ray_address: str | None = None,
              use_ray: bool = False, retries: int = 2, timeout: float | None = None, force: bool = False,
              progress: Callable[[dict[str, Any], int, int], None] | None = None,
              function: Callable[[dict], dict] = process_asset) -> BatchSummary:
    """Process every asset of ``sources`` into ``outdir``; see the module docstring.

    ``command_line``: settings given as options (over the config's defaults, under its overrides).
    ``progress(record, done, total)`` is called after each asset (skipped ones included). ``function``
    processes one task (:func:`.worker.process_asset`; another module-level function in tests)."""
    start = time.perf_counter()
    outdir = Path(outdir)
    if outdir.exists() and not outdir.is_dir():
        raise InputError(f"{outdir}: is a file, not a folder")
    tasks = plan(sources, outdir, config, command_line or {})
    outdir.mkdir(parents=True, exist_ok=True)
    lock = _lock(outdir)
    try:
        shutil.rmtree(outdir / STAGING, ignore_errors=True)  # what a killed run was writing
        manifest = Manifest.load(outdir)
        summary = BatchSummary(total=len(tasks))
        todo = []
        for task in tasks:
            current = not force and manifest.is_current(task["relative"], task["input_hash"], task["settings_hash"])
            if current and _missing_checks(manifest.records[task["relative"]], task["settings"]):
                # Up to date but not measured as now asked: measure its files, do not make them again.
                todo.append({**task, "check_only": manifest.records[task["relative"]]})
            elif current:
                summary.skipped.append(task["relative"])
                previous = manifest.records[task["relative"]]
                if previous["status"] != "ok":
                    summary.failed[task["relative"]] = f"{previous.get('error')} (unchanged since the last run)"
                if progress:
                    progress({**manifest.records[task["relative"]], "skipped": True}, len(summary.skipped), len(tasks))
            else:
                todo.append(task)

        todo_failed: list[str] = []

        last_save = [0.0]

        def on_record(record: dict[str, Any]) -> None:
            # Levels the new settings no longer make, or the old files of an asset that now fails: not
            # left for an importer to pick up.
            checked = record.pop("checked_only", False)
            record.setdefault("notes", [])
            record["notes"] += _remove_stale(outdir, manifest.records.get(record["asset"]), record)
            manifest.put(record)
            # Rewriting the whole manifest per asset is quadratic in a big library: at most once a
            # second (a killed run reruns the few assets finished since, to the same bytes).
            if time.monotonic() - last_save[0] >= SAVE_INTERVAL:
                manifest.save(__version__)
                last_save[0] = time.monotonic()
            if record["status"] == "ok" and checked:
                summary.checked.append(record["asset"])
            elif record["status"] == "ok":
                summary.processed.append(record["asset"])
            else:
                summary.failed[record["asset"]] = record.get("error") or "failed"
                todo_failed.append(record["asset"])
            if progress:
                done = len(summary.skipped) + len(summary.processed) + len(summary.checked) + len(todo_failed)
                progress(record, done, len(tasks))

        # Largest first (by bytes, a proxy for work): the last asset to start is a small one, so the
        # workers finish together instead of one waiting on a big file at the end.
        todo.sort(key=lambda t: (-_size(t["source"]), t["relative"]))
        # The core's threads per asset: a Ray task holds one CPU, local workers share the machine's.
        threads = 1 if use_ray else max(1, (os.cpu_count() or 1) // max(1, jobs))
        for task in todo:
            task["threads"] = threads
        if todo:
            if use_ray:
                run_ray(todo, on_record, ray_address, retries, cpus=jobs if jobs > 1 else None, function=function)
            else:
                run_local(todo, on_record, max(1, jobs), retries, timeout, function)
        manifest.save(__version__)
        shutil.rmtree(outdir / STAGING, ignore_errors=True)
    finally:
        lock.close()
    summary.seconds = time.perf_counter() - start
    return summary

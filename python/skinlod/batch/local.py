"""Local scale-out: N worker processes, one asset each at a time, a dead worker's asset retried.

Each worker is a process of its own (``spawn``: a fresh interpreter, so a crash in the C++ core or an
out-of-memory kill takes only that worker); the parent knows which asset every worker holds, so when
one dies its asset alone is retried (up to ``retries`` times) and a new worker takes its place.
"""
from __future__ import annotations

import multiprocessing
import time
from multiprocessing.connection import Connection, wait
from typing import Any, Callable

from .worker import process_asset

_CONTEXT = multiprocessing.get_context("spawn")


def _serve(connection: Connection, function: Callable[[dict], dict]) -> None:
    """A worker's loop: an asset's task in, its record out, until the parent sends None."""
    while True:
        try:
            task = connection.recv()
        except EOFError:
            return
        if task is None:
            return
        connection.send(function(task))


class _Worker:
    def __init__(self, function: Callable[[dict], dict]):
        self.connection, child = _CONTEXT.Pipe()
        self.process = _CONTEXT.Process(target=_serve, args=(child, function), daemon=True)
        self.process.start()
        child.close()
        self.task: dict[str, Any] | None = None
        self.started = 0.0

    def give(self, task: dict[str, Any]) -> None:
        self.task, self.started = task, time.monotonic()
        self.connection.send(task)

    def stop(self, force: bool = False) -> None:
        if force:
            self.process.kill()
        else:
            try:
                self.connection.send(None)
            except OSError:
                pass
        self.process.join(timeout=None if force else 5)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()
        self.connection.close()


def failed_record(task: dict[str, Any], error: str, attempts: int) -> dict[str, Any]:
    return {"asset": task["relative"], "source": task["source"], "status": "failed", "error": error,
            "input_hash": task["input_hash"], "settings_hash": task["settings_hash"], "settings": task["settings"],
            "outputs": [], "levels": [], "notes": [], "attempts": attempts}


def run_local(tasks: list[dict[str, Any]], on_record: Callable[[dict[str, Any]], None], jobs: int,
              retries: int, timeout: float | None, function: Callable[[dict], dict] = process_asset) -> None:
    """Run ``tasks`` on ``jobs`` workers; ``on_record`` gets each asset's record as it finishes.
    ``function`` (a module-level function: it is pickled by name) turns a task into its record."""
    queue = list(reversed(tasks))
    attempts: dict[str, int] = {}
    workers: list[_Worker] = []
    try:
        while queue or any(w.task is not None for w in workers):
            while queue and len(workers) < jobs:
                workers.append(_Worker(function))
            for worker in workers:
                if worker.task is None and queue:
                    task = queue.pop()
                    attempts[task["relative"]] = attempts.get(task["relative"], 0) + 1
                    worker.give(task)
            busy = [w for w in workers if w.task is not None]
            waits = [w.connection for w in busy] + [w.process.sentinel for w in busy]
            wait(waits, timeout=1.0)
            for worker in busy:
                task = worker.task
                n = attempts[task["relative"]]
                if worker.connection.poll():
                    try:
                        record = worker.connection.recv()
                    except (EOFError, OSError):
                        record = None
                    if record is not None:
                        record["attempts"] = n
                        worker.task = None
                        on_record(record)
                        continue
                if not worker.process.is_alive() or worker.connection.closed:
                    code = worker.process.exitcode
                    worker.stop(force=True)
                    workers.remove(worker)
                    if n <= retries:
                        queue.append(task)
                    else:
                        on_record(failed_record(task, f"the worker died (exit code {code}) on each of {n} attempts",
                                                n))
                elif timeout is not None and time.monotonic() - worker.started > timeout:
                    worker.stop(force=True)
                    workers.remove(worker)
                    on_record(failed_record(task, f"took longer than --timeout {timeout:g} s", n))
    finally:
        for worker in workers:
            worker.stop(force=worker.task is not None)

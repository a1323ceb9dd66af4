"""Scale-out on a Ray cluster: one Ray Core task per asset, records streamed back as tasks finish.

Ray is optional (``pip install ray``). Every node must see the input and output paths (a shared file
system) and have skinlod installed. Ray retries a task whose worker process died (``max_retries``);
an asset still failing after that is reported failed. Usage statistics and the dashboard are off.
"""
from __future__ import annotations

import os
from typing import Any, Callable

from skinlod.errors import InputError

from .local import failed_record
from .worker import process_asset


def _ray():
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    try:
        import ray  # optional dependency: only `batch --ray` needs it
    except ImportError:
        raise InputError("--ray needs Ray: pip install ray") from None
    return ray


def run_ray(tasks: list[dict[str, Any]], on_record: Callable[[dict[str, Any]], None], address: str | None,
            retries: int, cpus: int | None = None, function: Callable[[dict], dict] = process_asset) -> None:
    """Run ``tasks`` as Ray tasks on the cluster at ``address`` ("auto": the running one; None: start a
    local Ray with ``cpus`` CPUs on 127.0.0.1 for this batch)."""
    ray = _ray()
    started = False
    if not ray.is_initialized():
        if address:
            ray.init(address=address, include_dashboard=False, log_to_driver=False, configure_logging=False)
        else:
            ray.init(num_cpus=cpus or os.cpu_count(), include_dashboard=False, log_to_driver=False,
                     configure_logging=False, _node_ip_address="127.0.0.1")
        started = True
    try:
        remote = ray.remote(num_cpus=1, max_retries=retries)(function)
        pending = {remote.remote(task): task for task in tasks}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                task = pending.pop(ref)
                try:
                    record = ray.get(ref)
                    record.setdefault("attempts", 1)
                except ray.exceptions.RayError as exc:
                    kind = type(exc).__name__
                    record = failed_record(task, f"the Ray worker failed ({kind}) on each of {retries + 1} attempts",
                                           retries + 1)
                record["backend"] = "ray"
                on_record(record)
    finally:
        if started:
            ray.shutdown()

"""What the benchmark scripts share: where the repository and the data are, and how results are written.

The scripts run as ``python bench/NAME.py``, so this folder is on ``sys.path`` and ``import common``
finds this file.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Callable

REPO = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("SKINLOD_DATA", REPO.parent / "shared" / "data"))


def write_results(out: Path, results: dict, markdown: Callable[[dict], str] | None = None, *,
                  keep_others: bool = False, indent: int = 1) -> dict:
    """``results`` as JSON at ``out``, and ``markdown(results)`` next to it as ``.md``. ``keep_others``:
    the entries of an existing ``out`` that ``results`` does not have are kept (a run of some parts or
    cases replaces only theirs; the markdown shows them all). Returns what was written."""
    if keep_others and out.exists():
        results = {**json.loads(out.read_text()), **results}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=indent))
    written = [str(out)]
    if markdown is not None:
        out.with_suffix(".md").write_text(markdown(results))
        written.append(str(out.with_suffix(".md")))
    print(f"wrote {' and '.join(written)}")
    return results

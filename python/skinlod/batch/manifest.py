"""OUTDIR/manifest.json (one record per asset, levels inside) and its CSV view, manifest.csv.

The records are kept sorted by asset path, whatever order the workers finish in, and the file is
rewritten (atomically) after every asset, so a killed batch leaves a manifest of what was done.
"""
from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path
from typing import Any

MANIFEST = "manifest.json"
MANIFEST_CSV = "manifest.csv"
FORMAT = "skinlod-batch-manifest"
CSV_COLUMNS = ("asset", "status", "level", "file", "triangles", "vertices", "joints", "influences",
               "influence_cap", "held_out_rms_percent", "seconds", "peak_memory_mb", "validator_errors",
               "settings_hash", "error")


def _write_atomic(path: Path, text: str) -> None:
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    temporary.write_text(text, encoding="utf-8")
    os.replace(temporary, path)


class Manifest:
    """The records of an output folder, by asset path (POSIX, relative to its source root)."""

    def __init__(self, outdir: Path, records: dict[str, dict[str, Any]] | None = None):
        self.outdir = outdir
        self.records: dict[str, dict[str, Any]] = records or {}

    @classmethod
    def load(cls, outdir: Path) -> "Manifest":
        """The folder's manifest; an empty one when there is none or it is unreadable (all assets rerun)."""
        path = outdir / MANIFEST
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return cls(outdir)
        if not isinstance(doc, dict) or doc.get("format") != FORMAT or not isinstance(doc.get("assets"), list):
            return cls(outdir)
        records = {r["asset"]: r for r in doc["assets"] if isinstance(r, dict) and isinstance(r.get("asset"), str)}
        return cls(outdir, records)

    def is_current(self, asset: str, input_hash: str, settings_hash: str) -> bool:
        """Whether ``asset`` ran with these input bytes and settings and either succeeded (its outputs are
        all there) or failed on its input (which would fail again)."""
        record = self.records.get(asset)
        if not record or record.get("input_hash") != input_hash or record.get("settings_hash") != settings_hash:
            return False
        if record.get("status") != "ok":  # bad input fails again the same way; a crash may not
            return record.get("failure") == "input"
        sizes = record.get("output_bytes") or {}
        for name in record.get("outputs", []):
            path = self.outdir / name
            if not path.is_file() or sizes.get(name) != path.stat().st_size:
                return False
        return bool(record.get("outputs"))

    def put(self, record: dict[str, Any]) -> None:
        if record.get("status") == "ok":
            record["output_bytes"] = {name: (self.outdir / name).stat().st_size for name in record["outputs"]}
        self.records[record["asset"]] = record

    def document(self, version: str) -> dict[str, Any]:
        return {"format": FORMAT, "version": 1, "skinlod": version,
                "assets": [self.records[k] for k in sorted(self.records)]}

    def save(self, version: str) -> None:
        self.outdir.mkdir(parents=True, exist_ok=True)
        _write_atomic(self.outdir / MANIFEST, json.dumps(self.document(version), indent=1, sort_keys=True) + "\n")
        _write_atomic(self.outdir / MANIFEST_CSV, self.csv())

    def csv(self) -> str:
        """One row per asset and level (one row with the error for a failed asset)."""
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=CSV_COLUMNS, extrasaction="ignore", lineterminator="\n")
        writer.writeheader()
        for name in sorted(self.records):
            record = self.records[name]
            common = {"asset": name, "status": record.get("status"), "seconds": record.get("seconds"),
                      "peak_memory_mb": record.get("peak_memory_mb"), "settings_hash": record.get("settings_hash"),
                      "error": record.get("error") or "",
                      "validator_errors": (record.get("validator") or {}).get("errors", "")}
            levels = record.get("levels") or [{}]
            for level in levels:
                writer.writerow({**common, **level})
        return buffer.getvalue()

"""skinlod batch end to end on a generated library: mirrored outputs, manifest, incremental runs, a
killed run resumed byte-identically, failures isolated, a dying worker's asset retried."""
from __future__ import annotations

import csv
import json
import os
import random
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from batch_assets import glb_json, library
from skinlod.batch.runner import run_batch
from skinlod.batch.worker import process_asset
from skinlod.cli import main

RATIOS = ["--ratios", "0.5,0.2"]


def _outputs(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*.glb"))}


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    root = tmp_path_factory.mktemp("lib")
    return root, library(root)


@pytest.fixture(scope="module")
def reference(lib, tmp_path_factory):
    """An uninterrupted run of the whole library."""
    root, _ = lib
    out = tmp_path_factory.mktemp("reference")
    assert main(["batch", str(root), "-o", str(out), *RATIOS, "-q"]) == 1  # the broken files fail
    return out


def test_batch_mirrors_the_tree_and_reports_failures(lib, reference, capsys):
    root, names = lib
    manifest = json.loads((reference / "manifest.json").read_text())
    records = {r["asset"]: r for r in manifest["assets"]}
    assert sorted(records) == sorted(names["good"] + names["broken"])
    for name in names["broken"]:
        assert records[name]["status"] == "failed" and records[name]["error"]
    for name in names["good"]:
        record = records[name]
        assert record["status"] == "ok", record["error"]
        stem = name.rsplit(".", 1)[0]
        assert record["outputs"] == [f"{stem}_LOD{i}.glb" for i in range(3)]
        triangles = [level["triangles"] for level in record["levels"]]
        assert abs(triangles[1] - 0.5 * triangles[0]) <= max(2, 0.02 * triangles[1])
        assert triangles[2] < triangles[1]
        assert record["levels"][0]["influence_cap"] == 4 and record["seconds"] > 0 and record["peak_memory_mb"] > 0
        assert len(record["settings_hash"]) == 16
        for level, output in zip(record["levels"], record["outputs"]):
            doc = glb_json(reference / output)
            assert level["file"] == output and doc["asset"]["version"] == "2.0"
    rows = list(csv.DictReader((reference / "manifest.csv").open()))
    assert len(rows) == 3 * len(names["good"]) + len(names["broken"])
    assert {r["asset"] for r in rows if r["status"] == "failed"} == set(names["broken"])
    assert not list(reference.rglob("*.tmp")) and not (reference / ".skinlod-staging").exists()


def test_second_run_skips_everything_and_a_change_reruns_only_its_asset(lib, reference, tmp_path, capsys):
    root, names = lib
    out = tmp_path / "out"
    assert main(["batch", str(root), "-o", str(out), *RATIOS, "-q"]) == 1
    capsys.readouterr()
    assert main(["batch", str(root), "-o", str(out), *RATIOS]) == 1
    captured = capsys.readouterr()
    assert "7 assets: 0 processed, 5 skipped (up to date), 2 failed (2 unchanged since the last run)" in captured.out
    assert "broken/truncated.glb" in captured.out  # the summary still lists the failures
    # Same bytes as the reference run: outputs are deterministic.
    assert _outputs(out) == _outputs(reference)
    # A per-asset override in the config changes one asset's settings: only that one runs again.
    config = tmp_path / "lods.toml"
    config.write_text('[defaults]\nratios = [0.5, 0.2]\n\n[[assets]]\nmatch = "c.glb"\nratios = [0.4]\n')
    assert main(["batch", str(root), "-o", str(out), "--config", str(config)]) == 1
    captured = capsys.readouterr()
    assert "7 assets: 1 processed, 4 skipped (up to date), 2 failed" in captured.out
    record = {r["asset"]: r for r in json.loads((out / "manifest.json").read_text())["assets"]}["chars/c.glb"]
    assert record["settings"]["ratios"] == [0.4] and len(record["levels"]) == 2
    # The level the new settings no longer make is gone (an engine's import folder would pick it up).
    assert not (out / "chars" / "c_LOD2.glb").exists() and (out / "chars" / "c_LOD1.glb").exists()
    assert "removed chars/c_LOD2.glb: a level the current settings no longer make" in record["notes"]


# The killed run: the CLI with every asset taking 0.2 s longer (batch_assets.slow_process_asset), so
# that the kill, at a random moment of the 0.6 s after the first manifest, always lands mid-run.
SLOW_BATCH = """
import sys
sys.path.insert(0, {tests!r})
import batch_assets
from skinlod.batch import runner
runner.run_batch.__kwdefaults__["function"] = batch_assets.slow_process_asset
from skinlod.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_killed_batch_resumes_to_the_same_bytes(lib, reference, tmp_path):
    root, names = lib
    out = tmp_path / "out"
    arguments = ["batch", str(root), "-o", str(out), *RATIOS]
    code = SLOW_BATCH.format(tests=str(Path(__file__).parent))
    # Its own process group: the kill takes the workers too, as a machine going down would.
    process = subprocess.Popen([sys.executable, "-c", code, *arguments, "-q"], stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, start_new_session=True)
    deadline = time.monotonic() + 120
    while not (out / "manifest.json").exists() and time.monotonic() < deadline:  # the first asset is done
        assert process.poll() is None, process.stderr.read().decode()[-2000:]
        time.sleep(0.01)
    time.sleep(random.uniform(0.0, 0.6))
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except ProcessLookupError:  # nothing left to kill: the assertion below says so
        pass
    assert process.wait() == -signal.SIGKILL, "the batch ended before the kill: the test killed nothing"
    before = {r["asset"] for r in json.loads((out / "manifest.json").read_text())["assets"]}
    total = len(names["good"]) + len(names["broken"])
    assert 1 <= len(before) < total, before
    done = subprocess.run([sys.executable, "-m", "skinlod.cli", *arguments], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 1, done.stderr
    # The resumed run kept what the manifest had and did the rest.
    summary = re.search(r"(\d+) processed, (\d+) skipped \(up to date\), (\d+) failed", done.stdout)
    assert summary, done.stdout
    processed, skipped, _ = map(int, summary.groups())
    assert skipped == len(before) and processed >= 1, done.stdout
    assert _outputs(out) == _outputs(reference)
    assert not (out / ".skinlod-staging").exists()
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]


_ATTEMPTS = "SKINLOD_TEST_ATTEMPTS"


def crash_once(task: dict) -> dict:
    """Kills its worker on the first attempt at 'a.glb' (a crash in native code, say), then works."""
    marker = Path(os.environ[_ATTEMPTS]) / task["relative"].replace("/", "_")
    if task["relative"] == "a.glb" and not marker.exists():
        marker.touch()
        os._exit(9)
    return process_asset(task)


def crash_always(task: dict) -> dict:
    if task["relative"] == "a.glb":
        os._exit(9)
    return process_asset(task)


@pytest.mark.parametrize("function,status", [(crash_once, "ok"), (crash_always, "failed")])
def test_a_dying_worker_loses_nothing(lib, tmp_path, monkeypatch, function, status):
    root, _ = lib
    monkeypatch.setenv(_ATTEMPTS, str(tmp_path))
    summary = run_batch([root / "a.glb", root / "chars"], tmp_path / "out", jobs=2, retries=1, function=function,
                        command_line={"ratios": [0.5]})
    records = {r["asset"]: r for r in json.loads((tmp_path / "out" / "manifest.json").read_text())["assets"]}
    assert records["a.glb"]["status"] == status
    assert records["a.glb"]["attempts"] == 2
    if status == "failed":
        assert "worker died" in records["a.glb"]["error"] and summary.exit_code == 1
    assert all(records[k]["status"] == "ok" for k in records if k != "a.glb")  # the others are unharmed


def test_evaluate_and_validate_fill_the_manifest(lib, tmp_path):
    """--evaluate: each level's held-out error in the manifest (and the CSV), level 0 the original itself,
    growing as the levels coarsen; --validate: the validator's counts, the same as validating the outputs."""
    from conftest import validator_report

    root, _ = lib
    out = tmp_path / "out"
    assert main(["batch", str(root / "a.glb"), "-o", str(out), *RATIOS, "--evaluate", "--validate", "-q"]) == 0
    (record,) = json.loads((out / "manifest.json").read_text())["assets"]
    errors = [level["held_out_rms_percent"] for level in record["levels"]]
    assert errors[0] < 1e-6 < errors[1] < errors[2], errors
    reports = [validator_report(out / name) for name in record["outputs"]]
    assert record["validator"] == {"errors": sum(r["errors"] for r in reports),
                                   "warnings": sum(r["warnings"] for r in reports)} and record["validator"]["errors"] == 0
    rows = list(csv.DictReader((out / "manifest.csv").open()))
    assert [float(r["held_out_rms_percent"]) for r in rows] == pytest.approx(errors)

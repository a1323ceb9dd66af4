"""Batch edges of issue 29: an asset that starts failing loses its old outputs, the summary's counts
add up to the assets, and --evaluate / --validate on up-to-date assets measure their files instead
of simplifying again."""
from __future__ import annotations

import json
from pathlib import Path

from synthetic_gltf import skinned_chain, skinned_strip

from skinlod.cli import main


def _records(out: Path) -> dict[str, dict]:
    return {r["asset"]: r for r in json.loads((out / "manifest.json").read_text())["assets"]}


def test_a_failing_asset_loses_its_old_outputs_and_counts_add_up(tmp_path, capsys):
    lib, out = tmp_path / "lib", tmp_path / "out"
    lib.mkdir()
    skinned_strip(lib / "a.glb")
    skinned_chain(lib / "b.glb")
    assert main(["batch", str(lib), "-o", str(out), "--ratios", "0.5", "-q"]) == 0
    assert (out / "b_LOD1.glb").is_file()
    (lib / "b.glb").write_bytes((lib / "b.glb").read_bytes()[:100])  # truncated: it now fails
    capsys.readouterr()
    assert main(["batch", str(lib), "-o", str(out), "--ratios", "0.5", "-q"]) == 1
    assert "2 assets: 0 processed, 1 skipped (up to date), 1 failed" in capsys.readouterr().out
    assert not (out / "b_LOD0.glb").exists() and not (out / "b_LOD1.glb").exists()
    record = _records(out)["b.glb"]
    assert record["status"] == "failed" and record["outputs"] == []
    assert "removed b_LOD1.glb: made by an earlier run; the asset now fails" in record["notes"]
    assert main(["batch", str(lib), "-o", str(out), "--ratios", "0.5", "-q"]) == 1
    assert "2 assets: 0 processed, 1 skipped (up to date), 1 failed (1 unchanged since the last run)" \
        in capsys.readouterr().out


def test_evaluate_and_validate_measure_up_to_date_outputs(tmp_path, capsys):
    lib, out = tmp_path / "lib", tmp_path / "out"
    lib.mkdir()
    skinned_strip(lib / "a.glb")
    assert main(["batch", str(lib), "-o", str(out), "--ratios", "0.5", "-q"]) == 0
    made = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in out.glob("*.glb")}
    first = _records(out)["a.glb"]
    capsys.readouterr()
    assert main(["batch", str(lib), "-o", str(out), "--ratios", "0.5", "--evaluate", "--validate", "-q"]) == 0
    assert "1 assets: 0 processed, 0 skipped (up to date), 1 up to date and measured, 0 failed" \
        in capsys.readouterr().out
    # the files were measured, not made again
    assert {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in out.glob("*.glb")} == made
    record = _records(out)["a.glb"]
    assert record["settings_hash"] == first["settings_hash"] and record["seconds"] == first["seconds"]
    assert all("held_out_rms_percent" in level for level in record["levels"])
    assert record["levels"][0]["held_out_rms_percent"] < 1e-3 < record["levels"][1]["held_out_rms_percent"]
    assert record["validator"]["errors"] == 0
    # measured once: the next run with the same flags skips it
    assert main(["batch", str(lib), "-o", str(out), "--ratios", "0.5", "--evaluate", "--validate", "-q"]) == 0
    assert "0 processed, 1 skipped (up to date), 0 failed" in capsys.readouterr().out
    # the same error as a run that makes the files and evaluates them
    fresh = tmp_path / "fresh"
    assert main(["batch", str(lib), "-o", str(fresh), "--ratios", "0.5", "--evaluate", "-q"]) == 0
    measured = [level["held_out_rms_percent"] for level in _records(fresh)["a.glb"]["levels"]]
    reused = [level["held_out_rms_percent"] for level in record["levels"]]
    assert all(abs(a - b) <= 1e-3 * max(b, 1e-3) for a, b in zip(reused, measured)), (reused, measured)

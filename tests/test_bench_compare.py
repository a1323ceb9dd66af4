"""bench/compare.py flags quality and speed regressions (exit 1) and passes equal results (exit 0)."""
from __future__ import annotations

import copy
import importlib.util
import json

import pytest

from conftest import REPO


@pytest.fixture(scope="module")
def compare():
    spec = importlib.util.spec_from_file_location("bench_compare", REPO / "bench" / "compare.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


QUALITY = {"ratios": [0.1], "files": {"Fox": {"methods": {"skinlod": {"0.1": {"mean_rms": 0.9, "triangles": 58}}}}}}
SPEED = {"main": {"skinlod_over_stock": 2.8, "static_over_stock": 0.7, "skinlod": {"peak_rss_mb": 700.0}},
         "poses": {"16": {"seconds": 4.0}, "stock": {"seconds": 1.4}}}


def run(compare, tmp_path, old, new, *extra):
    a, b = tmp_path / "old.json", tmp_path / "new.json"
    a.write_text(json.dumps(old))
    b.write_text(json.dumps(new))
    return compare.main([str(a), str(b), *extra])


def test_equal_results_pass(compare, tmp_path):
    assert run(compare, tmp_path, QUALITY, QUALITY) == 0
    assert run(compare, tmp_path, SPEED, SPEED) == 0


def test_quality_regression_is_flagged(compare, tmp_path, capsys):
    worse = copy.deepcopy(QUALITY)
    worse["files"]["Fox"]["methods"]["skinlod"]["0.1"]["mean_rms"] = 1.0
    assert run(compare, tmp_path, QUALITY, worse) == 1
    assert "Fox skinlod ratio 0.1" in capsys.readouterr().out
    assert run(compare, tmp_path, QUALITY, worse, "--quality-tol", "0.2") == 0


def test_speed_and_memory_regressions_are_flagged(compare, tmp_path, capsys):
    slower = copy.deepcopy(SPEED)
    slower["main"]["skinlod_over_stock"] = 3.5
    slower["main"]["skinlod"]["peak_rss_mb"] = 900.0
    assert run(compare, tmp_path, SPEED, slower) == 1
    out = capsys.readouterr().out
    assert "main skinlod_over_stock" in out and "memory main skinlod" in out


def test_mismatched_or_broken_input_is_bad_usage(compare, tmp_path):
    assert run(compare, tmp_path, QUALITY, SPEED) == 2
    (tmp_path / "x.json").write_text("{")
    assert compare.main([str(tmp_path / "x.json"), str(tmp_path / "x.json")]) == 2

"""The report page in a real browser: Debian's headless Chromium, driven by tools/report_browser.mjs
(playwright-core). The page must load from disk with no console error and no network request, play
(two moments of playback differ inside the models' silhouettes), turn the error colours on, and jump
to the worst frame when its marker is clicked. One screenshot is kept and listed at the end of the run.

Chromium comes from `scripts/dev setup` (apt-get install chromium); without it (or node, or
playwright-core) conftest's rule applies: in CI these tests fail with one line naming what is missing.
"""
from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import KEPT_SCREENSHOTS, require_chromium, require_node_package
from skinlod import characters
from skinlod.cli import main
from skinlod.io.character_export import write_character_glb

REPO = Path(__file__).resolve().parents[1]
DRIVER = REPO / "tools" / "report_browser.mjs"
BACKGROUND = np.array([0xEE, 0xF0, 0xF3])  # the views' clear colour (viewer.js)


def require_browser() -> None:
    require_node_package("playwright-core")
    require_chromium()


def image(path: str) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGB")).astype(np.int16)


def silhouette(*images: np.ndarray) -> np.ndarray:
    """Pixels that are not the background in any of the images (the models, their labels aside)."""
    return np.any([np.abs(im - BACKGROUND).sum(axis=2) > 30 for im in images], axis=0)


@pytest.fixture(scope="module")
def session(tmp_path_factory, screenshot_dir):
    require_browser()
    folder = tmp_path_factory.mktemp("browser")
    source = write_character_glb(characters.creature(), folder / "creature.glb", duration=2.0)
    report = folder / "creature.html"
    assert main(["lod", str(source), "-o", str(folder / "lod.glb"),
                 "--ratios", "0.25,0.05", "--report", str(report), "-q"]) == 0
    proc = subprocess.run(["node", str(DRIVER), str(report), str(folder / "shots"), "700"],
                          capture_output=True, text=True, timeout=600)
    if proc.returncode == 3:
        pytest.fail(f"headless Chromium could not run: {proc.stderr.strip()}")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    kept = screenshot_dir / "test_report_browser_errors.png"
    if "errors" in result.get("screenshots", {}):
        shutil.copyfile(result["screenshots"]["errors"], kept)
        KEPT_SCREENSHOTS.append(kept)
    return result


def test_page_loads_without_errors_or_network(session):
    assert session.get("driverError") is None, session.get("driverError")
    assert session["loadError"] is None
    assert session["consoleErrors"] == []
    assert session["requests"] == []
    assert session["models"] == 3 and session["clips"] == 1
    assert 0 < session["firstFrameMs"] < 120_000


def test_animation_advances(session):
    assert session["timeB"] != session["timeA"]
    a, b = image(session["screenshots"]["playing_a"]), image(session["screenshots"]["playing_b"])
    inside = silhouette(a, b)
    assert inside.mean() > 0.02  # the models are in view
    changed = (np.abs(a - b).sum(axis=2) > 24) & inside
    assert changed.sum() > 0.05 * inside.sum()


def test_error_colours_appear_when_turned_on(session):
    assert session["errorsOn"] and session["legendVisible"]
    plain, coloured = image(session["screenshots"]["paused"]), image(session["screenshots"]["errors"])
    inside = silhouette(plain, coloured)
    width = plain.shape[1]
    levels = inside.copy()
    levels[:, : width // 3] = False  # the first view is the original: grey in error mode
    # The creature is orange; the error ramp starts blue (low error): blue-dominant pixels appear.
    blue = (coloured[..., 2] > coloured[..., 0] + 25) & levels
    blue_before = (plain[..., 2] > plain[..., 0] + 25) & levels
    assert blue.sum() > 0.2 * levels.sum() and blue_before.sum() < 0.01 * levels.sum()


def test_texture_and_wireframe_toggles_change_the_views(session):
    plain, clay, wire = (image(session["screenshots"][k]) for k in ("paused", "clay", "wireframe"))
    inside = silhouette(plain, clay)
    # the creature's orange material gives way to grey clay (red and blue channels level)
    orange = (plain[..., 0] > plain[..., 2] + 40) & inside
    grey = (np.abs(clay[..., 0] - clay[..., 2]) < 12) & inside
    assert orange.sum() > 0.5 * inside.sum() and grey.sum() > 0.8 * inside.sum()
    # wireframe: the background shows through between the coarsest level's edges (the last view, below
    # the labels; about a third of its clay silhouette at 346 triangles)
    last = (slice(40, None), slice(2 * plain.shape[1] // 3, None))
    solid = silhouette(clay)[last]
    assert (solid & ~silhouette(wire)[last]).sum() > 0.2 * solid.sum()


def test_worst_frame_marker_jumps_there(session):
    assert session["worstMarkers"] == 2  # one per level
    assert session["timeAfterWorstClick"] == pytest.approx(session["worstTarget"], abs=1e-6)

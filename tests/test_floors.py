"""skinlod.pipeline.floors: no part of a file shatters under the shared budget (issue 10).

RobotExpressive at 10 % without floors takes its head, shoulders and hands to 19-25 % of their own size
(rest-pose Hausdorff); with the default floor (10 %) every mesh stays within it, the others pay, and the
file stops short of the ratio with ONE note giving the triangles of every mesh.
"""
from __future__ import annotations

import numpy as np
import pytest
from cli_helpers import run_cli
from conftest import data_file

from skinlod.evaluate import surface_distance
from skinlod.io import read_gltf
from skinlod.pipeline import simplify_asset
from skinlod.pipeline.floors import ERROR_FLOOR, probe_targets


def own_hausdorff(mesh, geometry) -> float:
    diagonal = np.linalg.norm(np.ptp(mesh.vertices, axis=0))
    return surface_distance(mesh, geometry, samples=5000)["max"] / diagonal


def test_probe_targets_go_down_geometrically_without_repeats():
    steps = probe_targets(10, 1000, 12)
    assert steps[0] == 1000 and steps[-1] == 10 and steps == sorted(set(steps), reverse=True)
    assert probe_targets(50, 20) == [50]


def test_no_part_of_the_robot_shatters_and_the_run_says_where_it_stopped():
    asset = read_gltf(data_file("threejs/RobotExpressive.glb"))
    floored = simplify_asset(asset, [0.1])
    worst = max(own_hausdorff(m.mesh, m.geometries[0]) for m in floored.meshes)
    assert worst <= 0.15
    notes = [line for line in floored.report if line.startswith("stopped short of the ratio")]
    assert len(notes) == 1 and floored.stopped_short == [0] and floored.floors
    for m in floored.meshes:  # every mesh's count is in the note
        assert f"{m.mesh.name} {m.reached[0]}/{len(m.mesh.faces)}" in notes[0]
    assert floored.triangle_counts()[0] > floored.budgets[0]

    free = simplify_asset(asset, [0.1], error_floor=None)
    assert abs(free.triangle_counts()[0] - free.budgets[0]) <= max(2, 0.02 * free.budgets[0])
    assert max(own_hausdorff(m.mesh, m.geometries[0]) for m in free.meshes) > 0.15 > ERROR_FLOOR
    assert not free.stopped_short and not any(line.startswith("stopped short") for line in free.report)


def test_a_file_of_one_mesh_gets_the_ratio_asked_for():
    asset = read_gltf(data_file("khronos/Fox.glb"))
    run = simplify_asset(asset, [0.05])
    assert abs(run.triangle_counts()[0] - run.budgets[0]) <= 2 and not run.floors


def test_the_level_line_says_when_the_floors_hold_it_above_its_budget(tmp_path, capsys):
    out = tmp_path / "robot.glb"
    code, stdout, stderr = run_cli(capsys, "simplify", str(data_file("threejs/RobotExpressive.glb")), "-o", str(out),
                                   "--ratio", "0.05")
    assert code == 0, stderr
    level_line = next(line for line in (stdout + stderr).splitlines() if line.startswith(str(out)))
    assert "held above it by the error floors, see --error-floor" in level_line
    code, stdout, stderr = run_cli(capsys, "simplify", str(data_file("threejs/RobotExpressive.glb")), "-o", str(out),
                                   "--ratio", "0.5")
    assert code == 0 and "error floors" not in stdout + stderr


@pytest.mark.parametrize("name", ["kaykit/Knight.glb", "kenney/mini_characters/character-female-a.glb",
                                  "threejs/RobotExpressive.glb"])
def test_a_smaller_ratio_never_gives_more_triangles(name):
    """Files of several meshes, where the floors bind: before, each run probed its floors on a grid from
    its own target up, so the Knight got 1,304 triangles at 5 % and 1,220 at 10 %, the Kenney character's
    skinned meshes 160 at 5 % and 150 at 10 %. Separate runs and one chain agree to a collapse or 2 %."""
    asset = read_gltf(data_file(name))
    ratios = [0.25, 0.1, 0.05, 0.02]
    separate = [simplify_asset(asset, [r]).triangle_counts()[0] for r in ratios]
    assert all(b <= a for a, b in zip(separate, separate[1:])), separate
    chain = simplify_asset(asset, ratios).triangle_counts()
    assert all(b <= a for a, b in zip(chain, chain[1:])), chain
    # one chain and separate runs share their floors; the budget split over the meshes may settle a few
    # triangles apart (the Knight at 10 %: 695 in the chain, 689 alone, for a budget of 695)
    assert all(abs(a - b) <= max(2, 0.02 * b) for a, b in zip(chain, separate)), (chain, separate)

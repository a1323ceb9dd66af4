"""The decimation loop's first ranking (cpp/skinlod/edge_decimater.hh, set_first_keys): a large mesh
starts from guessed keys and solves an edge only when it comes up, on every level, a small one solves
every edge first. Either way the run reaches its target."""
from __future__ import annotations

import pytest
from mesh_checks import edge_use_counts

import skinlod
from skinlod import characters


def light_run(c, *ratios: float):
    poses = c.random_poses(8, seed=5)
    return skinlod.simplify(c.vertices, c.faces, c.joints, c.weights, poses, levels=list(ratios))


def edge_count(faces) -> int:
    return len(edge_use_counts(faces)[0])


@pytest.fixture(scope="module")
def large():
    return characters.creature(2)  # about 40k edges: above the size where every edge is solved first


@pytest.mark.parametrize("ratios", [(0.9,), (1.0, 0.9), (0.95, 0.9)],
                         ids=["one level", "after the input itself as LOD0", "two levels"])
def test_a_large_mesh_solves_only_the_edges_that_come_up(large, ratios):
    result = light_run(large, *ratios)
    edges = edge_count(large.faces)
    assert edges > 20000
    assert len(result.levels[-1].faces) <= round(0.9 * len(large.faces))
    # Removing a tenth of the faces touches a fraction of the edges; solving all first would be >= edges.
    # A level that collapses nothing (LOD0, as the lod command asks for) leaves the first keys unused,
    # and the next level starts from the guesses of the edges that the last one did not come to.
    assert result.stats["solves"] < 0.5 * edges


def test_a_small_mesh_solves_every_edge_first():
    small = characters.creature(1)
    edges = edge_count(small.faces)
    assert edges < 20000
    result = light_run(small, 0.9)
    assert len(result.levels[0].faces) <= round(0.9 * len(small.faces))
    assert result.stats["solves"] >= edges

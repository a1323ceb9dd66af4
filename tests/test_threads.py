"""skinlod.set_threads: the levels are the same on any number of threads (the solves are shared out,
the collapses stay sequential), in every mode that solves in the core."""
from __future__ import annotations

import numpy as np
import pytest

import skinlod
from skinlod import characters


@pytest.fixture(autouse=True)
def every_hardware_thread_afterwards():
    yield
    skinlod.set_threads(None)


@pytest.fixture(scope="module")
def creature():
    # 27k faces: well above the size under which the core stays on one thread.
    return characters.creature(2)


def wedge_labels(c) -> np.ndarray:
    """(m, 3) label per corner: one per distinct (vertex, UV) pair, so UV seams split wedges."""
    rows = np.column_stack([c.faces.reshape(-1), c.corner_uvs.reshape(-1, 2)])
    return np.unique(rows, axis=0, return_inverse=True)[1].reshape(-1, 3).astype(np.int64)


def run(c, threads: int, **options):
    skinlod.set_threads(threads)
    assert skinlod.get_threads() == threads
    poses = c.random_poses(16, seed=3)
    return skinlod.simplify(c.vertices, c.faces, c.joints, c.weights, poses, levels=[0.3, 0.05], **options)


def assert_same_levels(a, b):
    assert len(a.levels) == len(b.levels)
    for x, y in zip(a.levels, b.levels):
        for name in ("vertices", "faces", "joints", "weights", "source_vertex", "vertex_map", "corner_source",
                     "corner_attributes", "kept_joints"):
            u, v = getattr(x, name), getattr(y, name)
            assert (u is None) == (v is None), name
            if u is not None:
                # Bit for bit (NaN where a wedge is unsolved on both).
                assert u.shape == v.shape and u.tobytes() == v.tobytes(), name
        assert x.max_collapse_error == y.max_collapse_error


@pytest.mark.parametrize("mode", ["default", "seams and UVs", "joint budgets"])
def test_levels_do_not_depend_on_the_thread_count(creature, mode):
    c = creature
    options = {}
    if mode == "seams and UVs":
        options = {"corner_groups": wedge_labels(c), "corner_attributes": c.corner_uvs}
    elif mode == "joint budgets":
        options = {"joint_parents": c.parents, "joint_budgets": [12, 6]}
    one = run(c, 1, **options)
    two = run(c, 2, **options)
    three = run(c, 3, **options)  # more threads than this machine's cores: still the same levels
    assert one.stats["collapses"] > 0.4 * len(c.faces)  # each removes two faces: to 5 % is 0.475 m
    assert_same_levels(one, two)
    assert_same_levels(one, three)


def test_set_threads_takes_a_positive_integer_or_none():
    skinlod.set_threads(1)
    assert skinlod.get_threads() == 1
    skinlod.set_threads(None)
    assert skinlod.get_threads() >= 1
    for bad in (0, -2, 1.5, "2", True):
        with pytest.raises(ValueError, match="threads must be an integer >= 1 or None"):
            skinlod.set_threads(bad)

"""skinlod.limits: documented bounds, the memory estimate, and their errors through the API and CLI."""
from __future__ import annotations

import numpy as np
import pytest

import skinlod
from skinlod.errors import ResourceLimitError
from skinlod.limits import MAX_POSES, core_memory_bytes, parse_size
from skinlod.poses import pose_spec_terms


def test_memory_estimate_matches_the_measured_peaks():
    # bench/speed.py peaks: MakeHuman subdiv1 (53,514 vertices) with 1 / 64 poses 130 / 470 MB; subdiv2 717 MB.
    for vertices, faces, poses, measured in ((53514, 107024, 1, 130), (53514, 107024, 64, 470),
                                             (214050, 428096, 16, 717)):
        estimate = core_memory_bytes(vertices, faces, poses, 163) / 2**20
        assert measured * 0.9 < estimate < measured * 1.25


def test_over_the_memory_limit_says_how_much(tmp_path):
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)
    f = np.array([[0, 1, 2], [1, 3, 2]])
    poses = np.tile(np.eye(4), (8, 1, 1, 1))
    with pytest.raises(ResourceLimitError, match=r"would need about .* KB .* limit of 1\.0 KB"):
        skinlod.simplify(v, f, np.zeros((4, 1), int), np.ones((4, 1)), poses, ratio=0.5, max_memory=1024)
    assert len(skinlod.simplify(v, f, np.zeros((4, 1), int), np.ones((4, 1)), poses, ratio=0.5).faces) >= 1


def test_pose_and_size_limits():
    with pytest.raises(ResourceLimitError, match="limit of 4,096"):
        pose_spec_terms(f"random:{MAX_POSES + 1}")
    with pytest.raises(ResourceLimitError):
        pose_spec_terms("anim:4000+random:200")
    assert parse_size("16G") == 16 * 2**30 and parse_size("512MB") == 512 * 2**20

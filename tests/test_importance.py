"""Per-vertex importance (a factor on the quadrics) and locks (vertices that never move), and the
pipeline's masks from joints (issue 5)."""
from __future__ import annotations

import numpy as np
import pytest

import skinlod
from skinlod.errors import InputError
from conftest import data_file
from test_attributes import seamed_grid


@pytest.mark.parametrize("options", [{}, {"keep_borders": False}, {"host": "openmesh"}, {"method": "static"}],
                         ids=["default", "free-borders", "openmesh-host", "static"])
def test_locked_vertices_stay_exactly_in_every_level(options):
    v, f, j, w, poses, labels = seamed_grid(8)
    lock = np.zeros(len(v), dtype=bool)
    lock[[10, 11, 20, 30, 31, 40]] = True
    result = skinlod.simplify(v, f, j, w, poses, levels=[0.5, 0.2, 10], locked=lock, **options)
    assert result.stats["locked_vertices"] == lock.sum()
    for level in result.levels:
        for i in np.nonzero(lock)[0]:
            assert np.min(np.linalg.norm(level.vertices - v[i], axis=1)) == 0.0
        # two locked vertices never merge
        assert len(np.unique(level.vertex_map[lock])) == lock.sum()


def test_importance_and_lock_validation():
    v, f, j, w, poses, _ = seamed_grid(4)
    with pytest.raises(InputError, match="vertex_importance"):
        skinlod.simplify(v, f, j, w, poses, ratio=0.5, vertex_importance=np.ones(3))
    with pytest.raises(InputError, match="vertex_importance"):
        skinlod.simplify(v, f, j, w, poses, ratio=0.5, vertex_importance=-np.ones(len(v)))
    with pytest.raises(InputError, match="locked"):
        skinlod.simplify(v, f, j, w, poses, ratio=0.5, locked=np.ones(2, dtype=bool))


@pytest.fixture(scope="module")
def fox():
    from skinlod.io import read_gltf

    asset = read_gltf(data_file("khronos/Fox.glb"))
    return asset, asset.meshes[0]


def test_joint_weight_takes_the_joints_below(fox):
    from skinlod.pipeline import joint_weight

    asset, mesh = fox
    head = joint_weight(asset, mesh, ["b_Head_05"])
    neck_and_below = joint_weight(asset, mesh, ["b_Neck_04"])
    neck_only = joint_weight(asset, mesh, ["b_Neck_04"], descendants=False)
    assert (neck_and_below >= head - 1e-12).all() and (neck_and_below >= neck_only - 1e-12).all()
    assert neck_and_below.sum() > neck_only.sum()
    assert np.allclose(joint_weight(asset, mesh, ["_rootJoint"]), 1.0)  # everything hangs below the root
    with pytest.raises(InputError, match="no joint named 'nose'"):
        joint_weight(asset, mesh, ["nose"])


def test_fox_head_importance_and_lock(fox):
    from skinlod.pipeline import joint_weight, simplify_asset

    asset, mesh = fox
    head = joint_weight(asset, mesh, ["b_Head_05"]) >= 0.5
    head_faces = head[mesh.faces].all(axis=1)

    def kept(**kw):
        run = simplify_asset(asset, [0.25], **kw)
        level = run.meshes[0].result.levels[0]
        return level, int(head_faces[level.source_face].sum())

    plain_level, plain = kept()
    _, weighted = kept(importance={"b_Head_05": 10.0})
    locked_level, locked = kept(lock_joints=["b_Head_05"])
    print(f"head faces kept at 25 %: {plain} plain, {weighted} with importance 10, {locked} locked, "
          f"of {head_faces.sum()}")
    assert weighted > plain
    assert locked == head_faces.sum()
    for p in mesh.vertices[head]:
        assert np.min(np.linalg.norm(locked_level.vertices - p, axis=1)) == 0.0
    assert abs(len(locked_level.faces) - len(plain_level.faces)) <= 2  # the budget is still met

"""skinlod.skeleton: a glTF skin's joints as a tree, and joints named by globs."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import data_file
from skinlod import InputError


@pytest.fixture(scope="module")
def male():
    from skinlod.io import read_gltf

    return read_gltf(data_file("rocketbox/Male_Adult_08.glb"))


def test_joint_parents_follow_the_node_hierarchy(male):
    from skinlod.skeleton import joint_parents

    skin = male.meshes[0].skin_index
    skeleton = male.skeletons[skin]
    parents = joint_parents(male, skin)
    assert parents.shape == (80,) and (parents == -1).sum() == 1
    graph = male.node_graph.parent
    for b, p in enumerate(parents):
        if p >= 0:  # the parent joint's node is an ancestor of the joint's node
            walk = int(graph[skeleton.joint_nodes[b]])
            while walk >= 0 and walk != skeleton.joint_nodes[p]:
                walk = int(graph[walk])
            assert walk == skeleton.joint_nodes[p]


def test_globs_name_joints_and_a_typo_is_an_error(male):
    from skinlod.skeleton import joints_matching

    skin = male.meshes[0].skin_index
    names = male.skeletons[skin].joint_names
    fingers = joints_matching(male, skin, ["*Finger*"])
    assert fingers.sum() == sum("Finger" in n for n in names) > 0
    exact = joints_matching(male, skin, [names[3]])
    assert np.flatnonzero(exact).tolist() == [3]
    with pytest.raises(InputError, match="no joint of skin"):
        joints_matching(male, skin, ["*Fingr*"])
    assert not joints_matching(male, skin, ["*Fingr*"], strict=False).any()

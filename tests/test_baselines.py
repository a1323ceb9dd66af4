"""skinlod.baselines.transfer_weights: weights read off the original surface at the closest point."""
from __future__ import annotations

import numpy as np
import pytest

from skinlod.baselines import transfer_weights
from skinlod.characters import creature
from skinlod.errors import InputError


def dense(joints: np.ndarray, weights: np.ndarray, n_bones: int) -> np.ndarray:
    """(n, k) sparse skin -> (n, n_bones) dense weights (repeated bones add up)."""
    out = np.zeros((len(joints), n_bones))
    rows = np.repeat(np.arange(len(joints)), joints.shape[1])
    np.add.at(out, (rows, joints.ravel()), weights.ravel())
    return out


def check_format(joints: np.ndarray, weights: np.ndarray, cap: int) -> None:
    assert joints.shape == weights.shape and joints.shape[1] == cap
    assert joints.dtype == np.int64 and weights.dtype == np.float64
    np.testing.assert_allclose(weights.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(weights >= 0) and np.all(np.diff(weights, axis=1) <= 0)  # largest first
    assert np.all(joints[weights == 0] == 0)  # unused slots
    for row_j, row_w in zip(joints, weights):  # no bone twice in a row
        used = row_j[row_w > 0]
        assert len(np.unique(used)) == len(used)


def test_unchanged_mesh_gets_its_own_weights_back():
    c = creature()
    j, w = transfer_weights(c.vertices, c.faces, c.joints, c.weights, c.vertices)
    check_format(j, w, 4)
    np.testing.assert_allclose(dense(j, w, c.n_bones), dense(c.joints, c.weights, c.n_bones), atol=1e-12)


def random_skin(rng, n: int, k: int, n_bones: int) -> tuple[np.ndarray, np.ndarray]:
    joints = np.stack([rng.choice(n_bones, size=k, replace=False) for _ in range(n)])
    weights = rng.random((n, k)) + 0.01
    return joints, weights / weights.sum(axis=1, keepdims=True)


def test_the_cap_keeps_the_largest_influences_renormalised():
    rng = np.random.default_rng(1)
    x, y = np.meshgrid(np.linspace(0, 1, 6), np.linspace(0, 1, 6), indexing="ij")
    v = np.stack([x.ravel(), y.ravel(), 0.2 * np.sin(3 * x.ravel())], axis=1)
    idx = np.arange(36).reshape(6, 6)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    f = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    joints, weights = random_skin(rng, len(v), 6, 30)

    j6, w6 = transfer_weights(v, f, joints, weights, v, max_influences=6)
    np.testing.assert_allclose(dense(j6, w6, 30), dense(joints, weights, 30), atol=1e-12)

    j4, w4 = transfer_weights(v, f, joints, weights, v, max_influences=4)
    check_format(j4, w4, 4)
    order = np.argsort(-weights, axis=1)[:, :4]
    top_j = np.take_along_axis(joints, order, axis=1)
    top_w = np.take_along_axis(weights, order, axis=1)
    expected = dense(top_j, top_w / top_w.sum(axis=1, keepdims=True), 30)
    np.testing.assert_allclose(dense(j4, w4, 30), expected, atol=1e-12)

    j8, w8 = transfer_weights(v, f, joints, weights, v, max_influences=8)  # wider than needed: padded
    check_format(j8, w8, 8)
    assert np.all(w8[:, 6:] == 0)


def test_points_over_a_triangle_blend_its_corners_weights():
    """One triangle whose corners share a bone: the blend is the barycentric mix, bones merged."""
    v = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    f = np.array([[0, 1, 2]])
    joints = np.array([[3, 5, 0], [5, 7, 0], [7, 3, 9]])
    weights = np.array([[0.6, 0.4, 0.0], [0.5, 0.5, 0.0], [0.2, 0.3, 0.5]])
    rng = np.random.default_rng(2)
    r = rng.random((200, 2))
    r = np.where(r.sum(axis=1, keepdims=True) > 1, 1 - r, r)  # uniform in the triangle
    bary = np.stack([1 - r.sum(axis=1), r[:, 0], r[:, 1]], axis=1)
    heights = rng.normal(size=(200, 1)) * 0.5  # above and below: the closest point is the foot
    q = bary @ v + heights * [0.0, 0.0, 1.0]
    j, w = transfer_weights(v, f, joints, weights, q, max_influences=4)
    check_format(j, w, 4)
    expected = bary @ dense(joints, weights, 10)  # bones 3, 5, 7, 9: four, within the cap
    np.testing.assert_allclose(dense(j, w, 10), expected, atol=1e-9)

    # Beyond the edge between corners 1 and 2, the closest point is on that edge.
    mid = np.array([[1.0, 0.5, 0.0]]) + 0.3 * np.array([[1.0, 2.0, 0.0]]) / np.sqrt(5.0)
    j, w = transfer_weights(v, f, joints, weights, mid)
    np.testing.assert_allclose(dense(j, w, 10)[0], 0.5 * dense(joints, weights, 10)[1:].sum(axis=0), atol=1e-9)


def test_cap_of_one_is_the_dominant_bone():
    c = creature()
    j, w = transfer_weights(c.vertices, c.faces, c.joints, c.weights, c.vertices, max_influences=1)
    check_format(j, w, 1)
    best = np.take_along_axis(c.joints, np.argmax(c.weights, axis=1)[:, None], axis=1)[:, 0]
    # Ties (two equal weights) may go either way; elsewhere the dominant bone wins.
    top2 = np.sort(c.weights, axis=1)[:, -2:]
    clear = top2[:, 1] > top2[:, 0] + 1e-9
    np.testing.assert_array_equal(j[clear, 0], best[clear])


def test_no_new_vertices():
    c = creature()
    j, w = transfer_weights(c.vertices, c.faces, c.joints, c.weights, np.zeros((0, 3)), max_influences=3)
    assert j.shape == (0, 3) and w.shape == (0, 3)


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(orig_faces=np.array([[0, 1, 99]])), "outside"),
        (dict(orig_faces=np.zeros((0, 3), np.int64)), "empty"),
        (dict(orig_weights=-np.ones((3, 1))), "negative weight"),
        (dict(orig_weights=np.zeros((3, 1))), "all zero"),
        (dict(orig_joints=np.zeros((2, 1), np.int64)), "orig_joints must have shape"),
        (dict(new_vertices=np.zeros((4, 2))), "new_vertices must have shape"),
        (dict(new_vertices=np.array([[0.0, np.nan, 0.0]])), "NaN"),
        (dict(max_influences=0), "max_influences"),
    ],
)
def test_bad_input(change, message):
    args = dict(orig_vertices=np.eye(3), orig_faces=np.array([[0, 1, 2]]), orig_joints=np.zeros((3, 1), np.int64),
                orig_weights=np.ones((3, 1)), new_vertices=np.zeros((1, 3)), max_influences=4)
    args.update(change)
    with pytest.raises(InputError, match=message):
        transfer_weights(**args)

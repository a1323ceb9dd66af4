"""skinlod.evaluate: skinning, area-uniform sampling, two-sided surface distance, errors over poses."""
from __future__ import annotations

import numpy as np
import pytest

from skinlod.characters import bent_cylinder, creature
from skinlod.errors import InputError
from skinlod.evaluate import (
    PoseErrors,
    SkinnedSurface,
    pose_errors,
    sample_surface,
    skin,
    surface_distance,
)


def icosphere(subdivisions: int, radius: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    t = (1.0 + 5.0**0.5) / 2.0
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
         (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2),
         (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11),
         (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    verts = [np.array(p, float) / np.linalg.norm(p) for p in v]
    for _ in range(subdivisions):
        cache: dict[tuple[int, int], int] = {}

        def mid(a: int, b: int) -> int:
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = verts[a] + verts[b]
                verts.append(m / np.linalg.norm(m))
                cache[key] = len(verts) - 1
            return cache[key]

        f = [tri for a, b, c in f for tri in (
            (a, mid(a, b), mid(c, a)), (b, mid(b, c), mid(a, b)), (c, mid(c, a), mid(b, c)),
            (mid(a, b), mid(b, c), mid(c, a)))]
    return radius * np.array(verts), np.array(f, dtype=np.int64)


def square(side: float = 1.0, z: float = 0.0, origin=(0.0, 0.0), n: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """A flat n x n grid of the square [origin, origin + side]^2 at height z."""
    x, y = np.meshgrid(np.linspace(0, side, n + 1), np.linspace(0, side, n + 1), indexing="ij")
    v = np.stack([x + origin[0], y + origin[1], np.full_like(x, z)], axis=-1).reshape(-1, 3)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    return v, np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


# --- skin --------------------------------------------------------------------------------------------


def test_skin_matches_the_characters_own_lbs():
    c = creature()
    poses = c.random_poses(3, seed=4)
    np.testing.assert_allclose(skin(c.vertices, c.joints, c.weights, poses), c.skin(poses), atol=1e-12)
    # (P, B, 3, 4) is the same as (P, B, 4, 4).
    np.testing.assert_allclose(skin(c.vertices, c.joints, c.weights, poses[:, :, :3]), c.skin(poses), atol=1e-12)


def test_skin_identity_and_translation():
    c = bent_cylinder()
    eye = np.tile(np.eye(4), (2, c.n_bones, 1, 1))
    eye[1, :, :3, 3] = [1.0, -2.0, 0.5]  # every bone translated: the whole mesh translates
    out = skin(c.vertices, c.joints, c.weights, eye)
    assert out.shape == (2, len(c.vertices), 3)
    np.testing.assert_allclose(out[0], c.vertices, atol=1e-12)
    np.testing.assert_allclose(out[1], c.vertices + [1.0, -2.0, 0.5], atol=1e-12)


def test_skin_uses_weights_as_given_and_ignores_zero_weight_joints():
    v = np.array([[1.0, 0.0, 0.0]])
    m = np.tile(np.eye(4), (1, 2, 1, 1))
    m[0, 1, :3, 3] = [0.0, 1.0, 0.0]
    # Zero-weight slot with an out-of-range joint is ignored; weights 0.25/0.75 blend.
    out = skin(v, [[0, 1, 99]], [[0.25, 0.75, 0.0]], m)
    np.testing.assert_allclose(out[0, 0], [1.0, 0.75, 0.0])


def test_skin_rejects_a_joint_outside_the_skeleton():
    c = bent_cylinder(bones=3)
    poses = np.tile(np.eye(4), (1, 2, 1, 1))  # only 2 bones
    with pytest.raises(InputError, match="2 bones"):
        skin(c.vertices, c.joints, c.weights, poses)


# --- sample_surface ----------------------------------------------------------------------------------


def test_samples_are_area_uniform_and_on_the_surface():
    # Two triangles of areas 1/2 (z = 0) and 3/2 (z = 1): 1:3.
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [3, 0, 1], [0, 1, 1]], dtype=float)
    f = np.array([[0, 1, 2], [3, 4, 5]])
    for stratified in (True, False):
        pts = sample_surface(v, f, 40_000, rng=1, stratified=stratified)
        assert pts.shape == (40_000, 3)
        low = pts[:, 2] == 0.0
        assert np.all(low | np.isclose(pts[:, 2], 1.0, rtol=0, atol=1e-15))
        frac = low.mean()
        assert abs(frac - 0.25) < (1e-4 if stratified else 0.01)
        # Inside each triangle, and uniform: the mean is the centroid.
        assert np.all(pts[low, 0] + pts[low, 1] <= 1.0 + 1e-12)
        assert np.all(pts[~low, 0] / 3.0 + pts[~low, 1] <= 1.0 + 1e-12) and np.all(pts[:, :2] >= 0.0)
        np.testing.assert_allclose(pts[low, :2].mean(axis=0), [1 / 3, 1 / 3], atol=0.01)
        np.testing.assert_allclose(pts[~low, :2].mean(axis=0), [1.0, 1 / 3], atol=0.02)


def test_sampling_is_deterministic_for_a_seed():
    v, f = icosphere(2)
    a = sample_surface(v, f, 500, rng=7)
    np.testing.assert_array_equal(a, sample_surface(v, f, 500, rng=np.random.default_rng(7)))
    assert not np.array_equal(a, sample_surface(v, f, 500, rng=8))


# --- surface_distance --------------------------------------------------------------------------------


def test_distance_of_a_mesh_to_itself_is_zero():
    v, f = icosphere(3)
    d = surface_distance((v, f), (v, f), samples=5000)
    assert d["rms"] < 1e-12 and d["max"] < 1e-12 and d["mean"] < 1e-12


def test_sphere_to_a_slightly_larger_sphere_is_the_radius_difference():
    v, f = icosphere(4)  # 5,120 faces
    d = surface_distance((v, f), (1.01 * v, f), samples=20_000)
    # Faces are parallel and the distance between them is 0.01 x their distance to the centre, which
    # is 1 at the vertices and at least cos(half the edge angle) in between.
    assert d["rms"] == pytest.approx(0.01, rel=0.003)
    assert d["max"] == pytest.approx(0.01, rel=1e-9)  # attained at the larger sphere's vertices
    assert d["rms_ab"] == pytest.approx(0.01, rel=0.003) and d["rms_ba"] == pytest.approx(0.01, rel=0.003)
    assert d["rms_ab"] < 0.01 and d["max_ab"] <= 0.01 * (1 + 1e-9)  # the inner sphere's points: <= 0.01
    assert d["area_b"] == pytest.approx(1.01**2 * d["area_a"], rel=1e-9)
    assert d["area_a"] == pytest.approx(4 * np.pi, rel=0.01)


def test_parallel_squares_are_exactly_their_gap_apart():
    a = square(z=0.0)
    b = square(z=0.03, n=7)
    d = surface_distance(a, b, samples=2000)
    for key in ("rms", "max", "mean", "rms_ab", "rms_ba", "max_ab", "max_ba"):
        assert d[key] == pytest.approx(0.03, rel=1e-9), key


def test_one_sided_rms_is_the_area_integral_and_the_sides_combine_by_area():
    """A: unit square at z = 0. B: the square [-0.5, 1.5]^2 at z = h. From A every point is h from B;
    from B the squared distance to A is h^2 + (distance in the plane to the unit square)^2, whose
    mean over B is integrated here on a fine grid."""
    h = 0.1
    a = square(1.0, 0.0)
    b = square(2.0, h, origin=(-0.5, -0.5))
    d = surface_distance(a, b, samples=50_000, rng=3)
    assert d["rms_ab"] == pytest.approx(h, rel=1e-9)
    x = np.linspace(-0.5, 1.5, 2001)
    x = 0.5 * (x[1:] + x[:-1])  # cell centres
    gap = np.maximum(0.0, np.maximum(-x, x - 1.0))
    mean_sq_b = h**2 + 2 * np.mean(gap**2)  # dx and dy are independent on the square
    assert d["rms_ba"] == pytest.approx(np.sqrt(mean_sq_b), rel=0.01)
    assert d["max_ba"] == pytest.approx(np.sqrt(h**2 + 2 * 0.5**2), rel=1e-9)  # B's corners
    combined = np.sqrt((1.0 * h**2 + 4.0 * mean_sq_b) / 5.0)
    assert d["rms"] == pytest.approx(combined, rel=0.01)
    assert d["max"] == d["max_ba"]


def test_surface_distance_rejects_bad_meshes():
    v, f = icosphere(1)
    with pytest.raises(InputError, match="outside"):
        surface_distance((v, f + 1000), (v, f))
    with pytest.raises(InputError, match="empty"):
        surface_distance((v, f[:0]), (v, f))
    with pytest.raises(InputError, match="samples"):
        surface_distance((v, f), (v, f), samples=0)


# --- pose_errors -------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def animal():
    return creature()


@pytest.fixture(scope="module")
def poses(animal):
    return animal.random_poses(4, seed=2)


def perturbed(c, amount: float, seed: int = 0) -> SkinnedSurface:
    rng = np.random.default_rng(seed)
    step = rng.normal(size=c.vertices.shape)
    step /= np.linalg.norm(step, axis=1, keepdims=True)
    return SkinnedSurface(c.vertices + amount * step, c.faces, c.joints, c.weights)


def test_pose_errors_of_the_character_against_itself_are_zero(animal, poses):
    e = pose_errors(animal, (animal.vertices, animal.faces, animal.joints, animal.weights), poses,
                    samples_per_pose=3000)
    assert isinstance(e, PoseErrors) and e.n_poses == 4
    assert np.all(e.rms < 1e-9) and np.all(e.max < 1e-9)
    assert e.diagonal == pytest.approx(np.linalg.norm(np.ptp(animal.vertices, axis=0)))


def test_pose_errors_grow_with_the_perturbation(animal, poses):
    results = [pose_errors(animal, perturbed(animal, s), poses, samples_per_pose=5000) for s in (0.002, 0.005, 0.01)]
    for e in results:
        assert np.all(e.rms > 0) and np.all(e.max >= e.rms) and np.all(e.rms_forward > 0)
        assert e.rms.shape == e.max.shape == e.rms_backward.shape == (4,)
        assert e.mean_rms == pytest.approx(np.mean(e.rms)) and e.worst_max == pytest.approx(np.max(e.max))
    for small, large in zip(results, results[1:]):
        assert np.all(large.rms > small.rms) and large.mean_max > small.mean_max
    # Percent of the diagonal: a random displacement of length s moves the surface by ~s/2 on average
    # in the normal direction; so the RMS is of the order of s, far from 100 s or s / 100.
    s_pct = 0.01 / results[0].diagonal * 100
    assert 0.1 * s_pct < results[2].mean_rms < s_pct


def test_pose_errors_are_percent_of_the_original_rest_diagonal():
    """Two parallel squares 0.03 apart on one bone: any rigid pose keeps the gap, so every pose's RMS
    and max are 0.03 / diagonal(original) = 0.03 / sqrt(2) in percent, whatever the simplified size."""
    va, fa = square(1.0, 0.0)
    vb, fb = square(1.0, 0.03, n=3)
    one = lambda n: (np.zeros((n, 1), np.int64), np.ones((n, 1)))  # noqa: E731
    rot = np.eye(4)
    rot[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    rot[:3, 3] = [5.0, 1.0, -2.0]
    poses = np.stack([np.eye(4), rot])[:, None]  # (2, 1, 4, 4)
    e = pose_errors((va, fa, *one(len(va))), (vb, fb, *one(len(vb))), poses, samples_per_pose=500)
    expected = 0.03 / np.sqrt(2.0) * 100.0
    assert e.diagonal == pytest.approx(np.sqrt(2.0))
    np.testing.assert_allclose(e.rms, expected, rtol=1e-9)
    np.testing.assert_allclose(e.max, expected, rtol=1e-9)
    np.testing.assert_allclose(e.mean, expected, rtol=1e-9)
    # The diagonal is the original's, not the simplified surface's (half as large here).
    e2 = pose_errors((vb, fb, *one(len(vb))), (0.5 * va, fa, *one(len(va))), poses, samples_per_pose=500)
    assert e2.diagonal == pytest.approx(np.sqrt(2.0))


def test_each_surface_is_posed_with_its_own_weights(animal, poses):
    """Same rest shape, but every vertex bound to the root: no error at rest, large error when posed."""
    rigid = SkinnedSurface(animal.vertices, animal.faces, np.zeros_like(animal.joints),
                           np.pad(np.ones((len(animal.vertices), 1)), ((0, 0), (0, 3))))
    rest = np.tile(np.eye(4), (1, animal.n_bones, 1, 1))
    assert pose_errors(animal, rigid, rest, samples_per_pose=2000).max[0] < 1e-9
    assert pose_errors(animal, rigid, poses, samples_per_pose=2000).mean_rms > 0.5


def test_pose_errors_are_deterministic_for_a_seed(animal, poses):
    other = perturbed(animal, 0.005)
    a = pose_errors(animal, other, poses, samples_per_pose=2000, seed=5)
    b = pose_errors(animal, other, poses[:, :, :3], samples_per_pose=2000, seed=5)
    np.testing.assert_array_equal(a.rms, b.rms)
    np.testing.assert_array_equal(a.max, b.max)
    c = pose_errors(animal, other, poses, samples_per_pose=2000, seed=6)
    assert not np.array_equal(a.rms, c.rms)
    assert np.allclose(a.rms, c.rms, rtol=0.05)  # but a close estimate


def test_bone_count_mismatch_is_an_input_error(animal, poses):
    bad_joints = animal.joints.copy()
    bad_joints[10, 0] = animal.n_bones  # one past the skeleton, with a non-zero weight
    assert animal.weights[10, 0] > 0
    with pytest.raises(InputError, match=r"simplified joints\[10\].*poses have %d bones" % animal.n_bones):
        pose_errors(animal, (animal.vertices, animal.faces, bad_joints, animal.weights), poses)
    with pytest.raises(InputError, match="original joints"):
        pose_errors((animal.vertices, animal.faces, bad_joints, animal.weights), animal, poses)
    with pytest.raises(InputError, match="bones"):
        pose_errors(animal, animal, poses[:, :-1])  # poses of a smaller skeleton


def test_pose_errors_rejects_malformed_input(animal, poses):
    with pytest.raises(InputError, match="tuple"):
        pose_errors(animal, (animal.vertices, animal.faces), poses)
    with pytest.raises(InputError, match="poses must have shape"):
        pose_errors(animal, animal, poses[0])
    with pytest.raises(InputError, match="weights must have shape"):
        pose_errors(animal, (animal.vertices, animal.faces, animal.joints, animal.weights[:, :2]), poses)

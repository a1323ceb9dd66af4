"""Independent checks of simplifier output used by several test files."""
from __future__ import annotations

import numpy as np

from conftest import validator_report


def edge_use_counts(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Undirected edges and how many faces use each."""
    e = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    edges, counts = np.unique(e, axis=0, return_counts=True)
    return edges, counts


def assert_valid_skin(joints, weights, max_influences, n_bones):
    assert weights.shape == joints.shape
    assert weights.shape[1] == max_influences
    assert np.all(weights >= 0)
    np.testing.assert_allclose(weights.sum(axis=1), 1.0, atol=1e-6)
    assert np.all((weights > 0).sum(axis=1) <= max_influences)
    assert joints.min() >= 0 and joints[weights > 0].max() < n_bones
    assert np.all(joints[weights == 0] == 0), "unused slots must be joint 0"


def assert_manifold(faces: np.ndarray, closed: bool):
    assert faces.ndim == 2 and faces.shape[1] == 3
    assert np.all(faces[:, 0] != faces[:, 1]) and np.all(faces[:, 1] != faces[:, 2]) and np.all(faces[:, 0] != faces[:, 2])
    _, counts = edge_use_counts(faces)
    assert counts.max() <= 2, "non-manifold edge in the output"
    if closed:
        assert counts.min() == 2, "a closed input produced a hole"
    # Consistent orientation: every directed edge at most once.
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    _, dcounts = np.unique(directed, axis=0, return_counts=True)
    assert dcounts.max() == 1, "inconsistently oriented faces"


def posed(vertices, joints, weights, matrices):
    """(P, n, 3) linear blend skinning, written independently of the library."""
    m = np.asarray(matrices)[:, :, :3, :]
    hom = np.concatenate([vertices, np.ones((len(vertices), 1))], axis=1)
    out = np.zeros((len(m), len(vertices), 3))
    for k in range(joints.shape[1]):
        out += weights[None, :, k, None] * np.einsum("pnij,nj->pni", m[:, joints[:, k]], hom)
    return out


def face_normals(points, faces):
    """(..., m, 3) unnormalised normals of faces for points (..., n, 3)."""
    a, b, c = (points[..., faces[:, i], :] for i in range(3))
    return np.cross(b - a, c - a)


def assert_valid_gltf(path) -> dict:
    """Zero Khronos validator errors for the file (conftest's rule when the validator is missing)."""
    result = validator_report(path)
    errors = [m for m in result["messages"] if m.startswith("error")]
    assert result["errors"] == 0, f"{path}: {errors[:10]}"
    return result

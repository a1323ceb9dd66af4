"""Baselines the paper compares against, and the pieces they need.

:func:`transfer_weights` gives a mesh that was simplified without looking at the skin (e.g. static QEM
in the rest pose, ``skinlod._core.stock_decimate``) skin weights taken from the ORIGINAL surface:

    joints, weights = transfer_weights(v, f, j, w, new_vertices)

This is the "static QEM + weights transferred from the original surface" baseline.
"""
from __future__ import annotations

import numpy as np

from skinlod import _core
from skinlod.checks import as_array
from skinlod.errors import InputError

__all__ = ["transfer_weights"]


def transfer_weights(
    orig_vertices,
    orig_faces,
    orig_joints,
    orig_weights,
    new_vertices,
    max_influences: int = 4,
) -> tuple[np.ndarray, np.ndarray]:
    """Skin weights for new vertices, read off the original skinned surface.

    For each new vertex: the exact closest point on the original surface (any triangle, found by the
    C++ AABB tree), the barycentric blend of that triangle's three corners' sparse weights (bones
    shared by corners add up), then the ``max_influences`` largest kept and renormalised to sum to one.

    Parameters
    ----------
    orig_vertices : (n, 3) float -- original rest positions.
    orig_faces : (m, 3) int -- original triangles (m >= 1).
    orig_joints, orig_weights : (n, k) int / float -- the original sparse skin (zero weights ignored).
    new_vertices : (n', 3) float -- positions to skin, in the same (rest) space.
    max_influences : int >= 1 -- width of the result.

    Returns
    -------
    joints : (n', max_influences) int64 and weights : (n', max_influences) float64, each row sorted by
    decreasing weight, summing to one; unused slots are joint 0 with weight 0.
    """

    if isinstance(max_influences, (bool, np.bool_)) or not isinstance(max_influences, (int, np.integer)) \
            or max_influences < 1:
        raise InputError(f"max_influences must be an integer of at least 1, got {max_influences!r}")
    cap = int(max_influences)
    v = as_array("orig_vertices", orig_vertices, np.float64, (None, 3))
    f = as_array("orig_faces", orig_faces, np.int64, (None, 3))
    if len(v) == 0 or len(f) == 0:
        raise InputError("the original mesh is empty (no vertices or no faces)")
    if f.min() < 0 or f.max() >= len(v):
        bad = int(np.argmax((f < 0).any(axis=1) | (f >= len(v)).any(axis=1)))
        raise InputError(f"orig_faces[{bad}] = {f[bad].tolist()} refers to a vertex outside 0..{len(v) - 1}")
    j = as_array("orig_joints", orig_joints, np.int64, (len(v), None))
    w = as_array("orig_weights", orig_weights, np.float64, j.shape)
    if j.shape[1] == 0:
        raise InputError("orig_joints and orig_weights have no influence columns")
    if (w < 0).any():
        row = int(np.argmax((w < 0).any(axis=1)))
        raise InputError(f"orig_weights[{row}] has a negative weight: {w[row].tolist()}")
    if ((j < 0) & (w > 0)).any():
        row = int(np.argmax(((j < 0) & (w > 0)).any(axis=1)))
        raise InputError(f"orig_joints[{row}] has a negative bone index: {j[row].tolist()}")
    used = np.unique(f)
    sums = w[used].sum(axis=1)
    if (sums <= 0).any():
        raise InputError(f"orig_weights of vertex {int(used[np.argmax(sums <= 0)])} are all zero")
    q = as_array("new_vertices", new_vertices, np.float64, (None, 3))
    n_new = len(q)
    if n_new == 0:
        return np.zeros((0, cap), np.int64), np.zeros((0, cap))

    _, face, bary = _core.closest_points(v, f, q)
    corners = f[face]  # (n', 3)
    k = j.shape[1]
    cand_j = j[corners].reshape(n_new, 3 * k)
    cand_w = (w[corners] * bary[:, :, None]).reshape(n_new, 3 * k)
    cand_j = np.where(cand_w > 0, cand_j, -1)  # empty slots: never merged with a real bone
    cand_w = np.where(cand_w > 0, cand_w, 0.0)

    # Merge equal bones per row: sort by bone, sum runs.
    order = np.argsort(cand_j, axis=1, kind="stable")
    sj = np.take_along_axis(cand_j, order, axis=1)
    sw = np.take_along_axis(cand_w, order, axis=1)
    starts = np.ones_like(sj, dtype=bool)
    starts[:, 1:] = sj[:, 1:] != sj[:, :-1]
    group = np.cumsum(starts, axis=1) - 1  # (n', 3k) run index within the row
    width = 3 * k
    flat = (np.arange(n_new)[:, None] * width + group).ravel()
    merged_w = np.bincount(flat, weights=sw.ravel(), minlength=n_new * width).reshape(n_new, width)
    merged_j = np.full((n_new, width), -1, dtype=np.int64)
    merged_j.reshape(-1)[flat] = sj.ravel()
    merged_w[merged_j < 0] = 0.0

    # Keep the largest `cap` (ties: lower bone first), renormalise.
    top = _top_k(merged_w, merged_j, cap)
    out_w = np.take_along_axis(merged_w, top, axis=1)
    out_j = np.take_along_axis(merged_j, top, axis=1)
    if out_w.shape[1] < cap:
        pad = cap - out_w.shape[1]
        out_w = np.pad(out_w, ((0, 0), (0, pad)))
        out_j = np.pad(out_j, ((0, 0), (0, pad)))
    total = out_w.sum(axis=1, keepdims=True)
    out_w = out_w / total
    out_j = np.where(out_w > 0, out_j, 0)
    return np.ascontiguousarray(out_j, dtype=np.int64), np.ascontiguousarray(out_w)


def _top_k(weights: np.ndarray, joints: np.ndarray, k: int) -> np.ndarray:
    """Column indices of each row's ``k`` largest weights, largest first; ties go to the lower bone."""
    # Sort by (-weight, bone): lexsort's last key is the primary one.
    big = np.iinfo(np.int64).max
    keys_bone = np.where(joints < 0, big, joints)
    order = np.lexsort((keys_bone, -weights), axis=-1)
    return order[:, :k]

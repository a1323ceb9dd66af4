"""Row-wise set operations: small integer tables (face keys, (vertex, chart, group) triples) and float rows.

``np.unique(..., axis=0)`` sorts a structured view of the rows, several times slower than a 1-D sort;
on a 100k-face mesh the attribute interpolation spent most of its time there. Here each row is packed
into one int64 (columns shifted to start at 0, first column most significant), so the sort is 1-D and
the order is the same lexicographic order.
"""
from __future__ import annotations

import numpy as np

__all__ = ["unique_rows", "row_keys"]


def unique_rows(rows: np.ndarray, return_inverse: bool = False):
    """``np.unique(rows, axis=0[, return_inverse=True])`` for an (n, k) integer array."""
    rows = np.asarray(rows)
    if rows.ndim != 2 or rows.shape[0] == 0 or not np.issubdtype(rows.dtype, np.integer):
        return np.unique(rows, axis=0, return_inverse=return_inverse)
    # Spans in Python integers (an int64 difference can wrap); packing needs their product < 2**62.
    low_ints = [int(x) for x in rows.min(axis=0)]
    high_ints = [int(x) for x in rows.max(axis=0)]
    spans = [hi - lo + 1 for hi, lo in zip(high_ints, low_ints)]
    if float(np.prod([float(s) for s in spans])) >= 2.0 ** 62 or max(map(abs, low_ints + high_ints)) >= 2 ** 62:
        return np.unique(rows, axis=0, return_inverse=return_inverse)  # would not pack: the general path
    low = np.array(low_ints, dtype=np.int64)
    span = np.array(spans, dtype=np.int64)
    stride = np.ones(len(span), dtype=np.int64)
    for i in range(len(span) - 2, -1, -1):
        stride[i] = stride[i + 1] * span[i + 1]
    key = (rows.astype(np.int64) - low) @ stride
    if return_inverse:
        keys, first, inverse = np.unique(key, return_index=True, return_inverse=True)
        return rows[first], inverse.ravel()
    _, first = np.unique(key, return_index=True)
    return rows[first]


def row_keys(values: np.ndarray) -> np.ndarray:
    """One hashable (void) key per row of a float array (-0.0 and 0.0 equal; NaN rows equal)."""
    rows = np.ascontiguousarray(np.nan_to_num(np.asarray(values, dtype=np.float64), nan=np.inf) + 0.0)
    return rows.view(np.dtype((np.void, rows.dtype.itemsize * rows.shape[1]))).ravel()

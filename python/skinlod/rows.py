"""Row-wise set operations: small integer tables (face keys, (vertex, chart, group) triples) and float rows.

``np.unique(..., axis=0)`` sorts a structured view of the rows, several times slower than a 1-D sort;
on a 100k-face mesh the attribute interpolation spent most of its time there. Here each row is packed
into one int64 (columns shifted to start at 0, first column most significant), so the sort is 1-D and
the order is the same lexicographic order.
"""
from __future__ import annotations

import numpy as np

__all__ = ["unique_rows", "row_keys", "row_groups", "first_use_numbering"]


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


_MIX = np.uint64(0x9E3779B97F4A7C15)


def row_groups(values: np.ndarray) -> np.ndarray:
    """Labels (n,) int64 of the classes of equal rows of a float array, equality as :func:`row_keys`
    defines it; the labels' order is unspecified (use them only as a partition).

    Rows are hashed to one uint64 each and grouped by a 1-D sort, then every row is compared with
    its group's first row; a hash collision (never seen in practice) falls back to sorting the void
    keys. 3-5x faster than ``np.unique(row_keys(values), return_inverse=True)`` on a million rows.
    """
    rows = np.asarray(values, dtype=np.float64)
    if rows.ndim != 2 or len(rows) == 0:
        return np.zeros(len(rows), dtype=np.int64)
    # Column-major bits: every pass below reads one contiguous column (a strided column of a wide
    # table, or a 2-D gather, costs several times more).
    columns = np.ascontiguousarray(rows.T)
    columns = np.nan_to_num(columns, nan=np.inf, copy=False) + 0.0
    bits = columns.view(np.uint64)
    hashed = np.zeros(len(rows), dtype=np.uint64)
    for column in bits:  # uint64 arithmetic wraps: a multiply-xorshift mix per column
        hashed ^= column
        hashed *= _MIX
        hashed ^= hashed >> np.uint64(29)
    order = np.argsort(hashed)  # unstable is fine: only the partition is returned
    sorted_hash = hashed[order]
    starts = np.ones(len(order), dtype=bool)
    starts[1:] = sorted_hash[1:] != sorted_hash[:-1]
    labels = np.empty(len(order), dtype=np.int64)
    labels[order] = np.cumsum(starts) - 1
    representative = order[starts]  # one row of each group
    if all(np.array_equal(column[representative][labels], column) for column in bits):
        return labels
    _, labels = np.unique(row_keys(rows), return_inverse=True)
    return labels.ravel().astype(np.int64)


def first_use_numbering(labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Renumber a partition (``labels`` (n,), any integer ids) by first use, without a sort.

    Returns ``first`` (g,) int64, the index of each class's first element in increasing order, and
    ``local`` (n,) int64, the class of each element numbered 0..g-1 in that order: what
    ``np.unique(labels, return_index=True, return_inverse=True)`` followed by a stable argsort of
    the first indices gives, in linear passes when the ids span less than 4n (``row_groups``').
    """
    labels = np.asarray(labels, dtype=np.int64).ravel()
    n = len(labels)
    if n == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    low, high = int(labels.min()), int(labels.max())
    if high - low < 4 * n:
        dense = labels - low
    else:  # sparse ids (e.g. vertex * wedges + wedge): made dense by one sort
        dense = np.unique(labels, return_inverse=True)[1].ravel()
    first_of = np.full(int(dense.max()) + 1, n, dtype=np.int64)
    np.minimum.at(first_of, dense, np.arange(n, dtype=np.int64))
    is_first = np.zeros(n, dtype=bool)
    is_first[first_of[first_of < n]] = True
    rank = np.cumsum(is_first) - 1
    return np.flatnonzero(is_first), rank[first_of[dense]]

"""skinlod.rows.unique_rows: the same answer as np.unique(axis=0), by a packed 1-D key."""
from __future__ import annotations

import numpy as np
import pytest

from skinlod.rows import first_use_numbering, row_groups, row_keys, unique_rows


def test_unique_rows_matches_numpy_including_the_inverse():
    rng = np.random.default_rng(5)
    for shape, low, high in (((500, 3), -4, 9), ((1000, 2), 0, 3), ((1, 4), 7, 8), ((300, 1), -100, 100)):
        rows = rng.integers(low, high, shape)
        expected, expected_inverse = np.unique(rows, axis=0, return_inverse=True)
        got, inverse = unique_rows(rows, return_inverse=True)
        np.testing.assert_array_equal(got, expected)
        np.testing.assert_array_equal(inverse, expected_inverse.ravel())
        np.testing.assert_array_equal(got[inverse], rows)
        np.testing.assert_array_equal(unique_rows(rows), expected)


def test_rows_too_wide_to_pack_and_other_inputs_take_numpy():
    rows = np.array([[2 ** 40, -2 ** 40, 3], [0, 0, 0], [2 ** 40, -2 ** 40, 3]], dtype=np.int64)
    got, inverse = unique_rows(rows, return_inverse=True)
    np.testing.assert_array_equal(got, np.unique(rows, axis=0))
    np.testing.assert_array_equal(got[inverse], rows)
    floats = np.array([[0.5, 1.0], [0.5, 1.0], [0.25, 3.0]])
    np.testing.assert_array_equal(unique_rows(floats), np.unique(floats, axis=0))
    assert unique_rows(np.zeros((0, 2), dtype=np.int64)).shape == (0, 2)


def test_extreme_values_do_not_wrap():
    """The review's cases: spans that overflow int64 and uint64 values past 2**63 keep numpy's order."""
    signed = np.array([[-2 ** 62, 0], [2 ** 62, 0], [0, 0]], dtype=np.int64)
    np.testing.assert_array_equal(unique_rows(signed), np.unique(signed, axis=0))
    unsigned = np.array([[2 ** 63 + 5, 1], [3, 1], [2 ** 63 + 5, 1]], dtype=np.uint64)
    got, inverse = unique_rows(unsigned, return_inverse=True)
    np.testing.assert_array_equal(got, np.unique(unsigned, axis=0))
    np.testing.assert_array_equal(got[inverse], unsigned)


def test_row_groups_is_the_partition_of_row_keys():
    """Hashed grouping: the same classes as sorting the void keys (-0.0 == 0.0, NaN rows equal)."""
    rng = np.random.default_rng(5)
    values = rng.integers(-2, 3, (500, 4)).astype(float) * 0.5
    values[rng.random(values.shape) < 0.1] = np.nan
    values[rng.random(values.shape) < 0.1] *= -0.0
    labels = row_groups(values)
    _, expected = np.unique(row_keys(values), return_inverse=True)
    pairs = np.unique(np.column_stack([labels, expected.ravel()]), axis=0)
    assert len(pairs) == len(np.unique(labels)) == len(np.unique(expected))
    assert len(row_groups(np.zeros((0, 3)))) == 0


@pytest.mark.parametrize("span", [7, 5000, 10**12])
def test_first_use_numbering_is_unique_then_first_use_order(span):
    labels = np.random.default_rng(span % 97).integers(0, 3000, 20000) * (span // 3000 + 1) - 11
    _, first, inverse = np.unique(labels, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    renumber = np.empty(len(order), dtype=np.int64)
    renumber[order] = np.arange(len(order))
    got_first, got_local = first_use_numbering(labels)
    assert np.array_equal(got_first, first[order])
    assert np.array_equal(got_local, renumber[inverse.ravel()])
    assert got_local[0] == 0 and np.all(np.diff(got_first) > 0)

"""skinlod.components: vectorised connected components against a plain union-find."""
import numpy as np
import pytest

from skinlod.components import connected_components


def union_find_minimum(count: int, pairs: np.ndarray) -> np.ndarray:
    parent = list(range(count))

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for a, b in pairs.tolist():
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    return np.array([find(i) for i in range(count)], dtype=np.int64)


@pytest.mark.parametrize("count,edges", [(1, 0), (12, 6), (500, 300), (500, 2000), (20000, 15000)])
def test_matches_union_find_on_random_graphs(count, edges):
    rng = np.random.default_rng(count + edges)
    for _ in range(3):
        pairs = rng.integers(0, count, size=(edges, 2))
        assert np.array_equal(connected_components(count, pairs), union_find_minimum(count, pairs))


def test_label_is_the_smallest_member_and_singletons_are_their_own():
    labels = connected_components(6, np.array([[5, 3], [3, 4], [1, 1]]))
    assert labels.tolist() == [0, 1, 2, 3, 3, 3]
    assert connected_components(3, np.zeros((0, 2), dtype=np.int64)).tolist() == [0, 1, 2]


def test_a_long_shuffled_chain_is_one_component():
    rng = np.random.default_rng(0)
    order = rng.permutation(100_000)
    labels = connected_components(len(order), np.stack([order[:-1], order[1:]], axis=1))
    assert (labels == 0).all()

"""Connected components of a graph given as an edge list, vectorised (no per-edge Python loop).

Used for UV charts (faces joined across edges whose corners share their wedges) and for the sectors
of the attribute interpolation (skinlod.pipeline.surface). On a 428k-face mesh a Python union-find
spent 5 s on the charts; this takes a few array passes.
"""
from __future__ import annotations

import numpy as np

__all__ = ["connected_components"]


def connected_components(count: int, pairs: np.ndarray) -> np.ndarray:
    """(count,) int64: for every element 0..count-1 the smallest element of its component.

    ``pairs`` is an (e, 2) integer array of joined elements. Each round hooks every root that an
    unresolved pair touches onto the smallest root it is paired with, then compresses the forest
    fully, so a pointer always goes to a smaller element and a root is its component's minimum; the
    number of components touched by an unresolved pair at least halves per round.
    """
    parent = np.arange(count, dtype=np.int64)
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    u, v = pairs[:, 0], pairs[:, 1]
    while len(u):
        root_u, root_v = parent[u], parent[v]
        open_ = root_u != root_v
        if not open_.any():
            break
        u, v, root_u, root_v = u[open_], v[open_], root_u[open_], root_v[open_]
        np.minimum.at(parent, np.maximum(root_u, root_v), np.minimum(root_u, root_v))
        while True:  # pointer jumping until every element points at its root
            grand = parent[parent]
            if np.array_equal(grand, parent):
                break
            parent = grand
    return parent

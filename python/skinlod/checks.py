"""Input checking shared by the array-taking functions: one message style for every argument."""
from __future__ import annotations

import math

import numpy as np

from skinlod.errors import InputError


def as_array(name: str, value, dtype, shape: tuple[int | None, ...]) -> np.ndarray:
    """``value`` as a C-contiguous ``dtype`` array of ``shape`` (None: any size); InputError if not.

    Integer dtypes accept integral floats; float dtypes reject NaN and infinity (naming the index).
    """
    try:
        arr = np.asarray(value)
    except Exception as exc:  # ragged lists and the like
        raise InputError(f"{name} is not an array: {exc}") from None
    want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
    if arr.ndim != len(shape) or any(s is not None and a != s for a, s in zip(arr.shape, shape)):
        raise InputError(f"{name} must have shape {want}, got {arr.shape}")
    if arr.size and not (np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)):
        raise InputError(f"{name} must be numeric, got dtype {arr.dtype}")
    if np.issubdtype(dtype, np.integer):
        if arr.size and not np.issubdtype(arr.dtype, np.integer):
            if not np.all(np.isfinite(arr)) or np.any(arr != np.round(arr)):
                raise InputError(f"{name} must hold integers, got dtype {arr.dtype}")
        return np.ascontiguousarray(arr, dtype=dtype)
    arr = np.ascontiguousarray(arr, dtype=dtype)
    if not np.all(np.isfinite(arr)):
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise InputError(f"{name} has a NaN or infinite value at index {bad}")
    return arr


def as_number(name: str, value, *, minimum: float, strict: bool = False, allow_inf: bool = False) -> float:
    """A numeric option as a float; InputError for NaN, infinity (unless allowed) or below ``minimum``."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if math.isnan(x) or (math.isinf(x) and not allow_inf) or x < minimum or (strict and x == minimum):
        bound = f"{'above' if strict else 'at least'} {minimum:g}"
        raise InputError(f"{name} must be a {'' if allow_inf else 'finite '}number {bound}, got {value!r}")
    return x


def vertex_flags(name: str, value, n: int) -> np.ndarray | None:
    """An optional (n,) mask as the core's uint8 flags."""
    if value is None:
        return None
    flags = np.asarray(value)
    if flags.shape != (n,):
        raise InputError(f"{name} must have shape ({n},), got {flags.shape}")
    return np.ascontiguousarray(flags.astype(bool), dtype=np.uint8)


# A pose that carries a bone farther than this many times the mesh's own size (its farthest vertex from
# the origin plus its bounding diagonal) is not a pose of that mesh: the pose quadrics and the distances
# of such a pose lose every digit (or overflow) and would decide the result in silence.
POSE_REACH = 1e6


def check_pose_reach(name: str, vertices: np.ndarray, poses: np.ndarray, bones: np.ndarray) -> None:
    """InputError when a pose ``poses`` (P, B, 3, 4) moves one of ``bones`` (B,) bool (those that weight
    a vertex, or may come to) farther than :data:`POSE_REACH` x the mesh's size (``vertices`` (n, 3))."""
    used = np.flatnonzero(bones)
    if used.size == 0 or len(vertices) == 0:
        return
    reach = float(np.linalg.norm(vertices, axis=1).max())
    size = reach + float(np.linalg.norm(np.ptp(vertices, axis=0)))
    m = poses[:, used]  # (P, U, 3, 4)
    with np.errstate(over="ignore", invalid="ignore"):
        # |M x| <= |R|_F |x| + |t|: a bound of how far the bone carries any vertex of the mesh.
        bound = np.linalg.norm(m[..., :3], axis=(2, 3)) * reach + np.linalg.norm(m[..., 3], axis=2)
    bad = ~(bound <= POSE_REACH * size) if size > 0 else ~np.isfinite(bound)
    if bad.any():
        p, b = np.argwhere(bad)[0]
        raise InputError(f"{name}[{p}] carries bone {int(used[b])} {float(bound[p, b]):.3g} from the origin, over "
                         f"{POSE_REACH:.0e} x the mesh's size ({size:.3g}): not a pose of this mesh")

"""The units of the collapse cost: attribute channels made lengths, in the poses' own units.

    scales = attribute_scales(vertices, faces, corner_attributes, weights, length_scale=pose_length_scale(poses, j, w))

The geometric error is an area x a squared distance on the POSED surface, summed over the example
poses; an attribute channel enters it as a length (``weight x diagonal``), and the rest-space attribute
error is brought to posed units by :func:`pose_length_scale`. So a file gives the same levels in any
units (a mesh in centimetres under a 0.01 node scale, or the same mesh in metres).
"""
from __future__ import annotations

import numpy as np

from skinlod.errors import InputError

__all__ = ["DEFAULT_ATTRIBUTE_WEIGHT", "attribute_weights", "attribute_scales", "pose_length_scale", "bounding_diagonal",
           "channel_ranges"]

# The weight of every corner attribute channel when ``corner_attributes`` are given without
# ``attribute_weights`` (units: see :func:`attribute_scales`; chosen by measurement, see README).
DEFAULT_ATTRIBUTE_WEIGHT = 0.1


def attribute_weights(value, channels: int) -> np.ndarray:
    """(channels,) the weight of each corner attribute channel: ``value`` (None, a number or one per channel),
    checked (finite, >= 0)."""
    if value is None:
        return np.full(channels, DEFAULT_ATTRIBUTE_WEIGHT)
    try:
        w = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"attribute_weights must be numbers, got {value!r}") from None
    if w.ndim == 0:
        w = np.full(channels, float(w))
    if w.shape != (channels,):
        raise InputError(f"attribute_weights must be a number or have shape ({channels},) (one per channel of "
                         f"corner_attributes), got shape {w.shape}")
    if not np.isfinite(w).all() or (w < 0).any():
        raise InputError(f"attribute_weights must be finite numbers >= 0, got {w.tolist()}")
    return w


def attribute_scales(vertices, faces, corner_attributes, attribute_weights, length_scale: float = 1.0) -> np.ndarray:
    """(c,) the factor each attribute channel is multiplied by before it enters the cost (0: left out).

    The attribute error is added to the geometric quadric error, which is an area x a squared distance
    summed over the example poses. Each channel is made a length: ``weight x diagonal``, with the
    bounding-box diagonal of the mesh's rest positions (used vertices). So with weight w, a deviation of
    the attribute by t of ITS OWN units costs what moving the surface by ``w x t`` bounding-box diagonals
    costs, over the same area, in every example pose (the rest-pose attribute error is counted once per
    pose). UVs: weight 1 makes a texture shift of 1 % of its width weigh like a 1 %-of-the-diagonal
    displacement, in u and v alike; colours: 1 % of full intensity. One unit for every channel, not a
    per-channel range: a channel that barely varies (float noise on a white alpha) then costs barely
    anything, and u and v of one chart stay isotropic. Constant channels and weights of 0 give 0.

    ``length_scale`` (:func:`pose_length_scale`): how much the example poses scale rest lengths. The
    geometric error is measured on the POSED surface and the attribute error on the REST one, so a
    file whose rest positions are in centimetres under a 0.01 node scale (or inverse bind matrices
    that absorb one) would otherwise weigh its attributes 10^8 times more than the same file in
    metres; the factor ``length_scale ** 2`` makes both terms posed area x posed length squared.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    a = np.asarray(corner_attributes, dtype=np.float64)
    diagonal = bounding_diagonal(v, f)
    span = channel_ranges(a)[1]
    weights = np.broadcast_to(np.asarray(attribute_weights, dtype=np.float64), span.shape)
    ok = np.isfinite(span) & (span > 0) & (weights > 0) & (diagonal > 0)
    return np.where(ok, weights * diagonal * float(length_scale) ** 2, 0.0)


def pose_length_scale(poses, joints, weights) -> float:
    """How much the example poses scale rest-space lengths: the geometric mean, over the poses and the
    vertices' weighted bones, of ``|det R| ** (1/3)`` of each bone matrix's linear part ``R``.

    ``poses`` (P, B, 3, 4) float64 bone matrices; ``joints`` / ``weights`` (n, k). 1 for rigid motions;
    0.01 for a mesh in centimetres under a 0.01 scale. Degenerate matrices (det 0) are left out; 1 when
    nothing is left.
    """
    p = np.asarray(poses, dtype=np.float64)
    j = np.asarray(joints, dtype=np.int64)
    w = np.asarray(weights, dtype=np.float64)
    det = np.abs(np.linalg.det(p[:, :, :3, :3]))  # (P, B)
    bone_use = np.bincount(j.ravel(), weights=w.ravel(), minlength=p.shape[1])[: p.shape[1]]
    ok = (det > 0) & np.isfinite(det) & (bone_use[None] > 0)
    if not ok.any():
        return 1.0
    use = np.broadcast_to(bone_use[None], det.shape)
    log_scale = np.sum(np.log(det[ok]) / 3.0 * use[ok]) / np.sum(use[ok])
    return float(np.exp(log_scale))


def bounding_diagonal(vertices, faces) -> float:
    """The bounding-box diagonal of the vertices the faces use (0 for no face): the length unit of
    the attribute weights."""
    used = np.asarray(vertices, dtype=np.float64)[np.unique(np.asarray(faces))]
    return float(np.linalg.norm(used.max(axis=0) - used.min(axis=0))) if len(used) else 0.0


def channel_ranges(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(low, high - low) of every channel over its finite values (NaN / inf span where it has none)."""
    values = a.reshape(-1, a.shape[-1])
    finite = np.isfinite(values)
    with np.errstate(invalid="ignore"):
        low = np.where(finite, values, np.inf).min(axis=0)
        return low, np.where(finite, values, -np.inf).max(axis=0) - low

"""The attribute part of the collapse cost: which vertex attributes weigh in, and how much.

Owns the attribute modes (how output corners get their values), the default weights of UVs, colours and
morph targets in the cost, and the arrays :func:`skinlod.simplify` takes for them
(:func:`attribute_cost_inputs`).
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from skinlod.cost_units import bounding_diagonal
from skinlod.errors import InputError
from skinlod.io import SkinnedMesh

# How output corners get their attribute values: interpolated on the input surface, copied from a wedge,
# or (the attributes in the collapse cost) solved: each wedge's optimal values from its attribute quadric.
ATTRIBUTE_MODES = ("interpolate", "copy", "solved")


# The attributes whose error the collapse cost can include (seams on), and their weights when it does
# (skinlod.simplify's attribute_weights, per channel: w x a shift of one UV / colour unit weighs like a
# move of w bounding-box diagonals, see skinlod.cost_units.attribute_scales). Chosen by measurement on
# CesiumMan and the Fox (bench/attributes.py); COLOR_0 takes the UVs' weight (no test file has painted
# vertex colours to measure).
# MORPH: the POSITION deltas of every morph target, as extra example deformations: each target at
# weight 1 costs what one more example pose costs (in length units, not range-relative).
# NORMAL: the wedges' unit normals, in the cost only where a mesh's creases are priced
# (PRICED_CREASE_WEIGHT below); the writer recomputes the normals it writes.
ATTRIBUTE_COST_WEIGHTS = {"TEXCOORD_0": 0.1, "COLOR_0": 0.1, "MORPH": 1.0, "NORMAL": 0.0}
# The attribute cost when simplify_asset(attribute_weights=None): per attribute mode, overrides of
# ATTRIBUTE_COST_WEIGHTS. Measured (bench/attributes.py): with interpolated (or copied) values the UV
# cost alone does not improve the renders, so it is off there; solved values come from the attribute
# quadrics, so they take ATTRIBUTE_COST_WEIGHTS. MORPH is off by default: on RobotExpressive (the only
# file with morph targets) it moved collapses away from the face without lowering the morphed error
# (50 %: 0.157 -> 0.185 % RMS at weight 1; 25 %: 0.788 -> 0.788), the interpolated deltas already
# follow the targets as closely as the rest shape.
DEFAULT_COST_BY_MODE = {"interpolate": {"TEXCOORD_0": 0.0, "COLOR_0": 0.0, "MORPH": 0.0},
                        "copy": {"TEXCOORD_0": 0.0, "COLOR_0": 0.0, "MORPH": 0.0}, "solved": {"MORPH": 0.0}}


def attribute_cost_inputs(mesh: SkinnedMesh, weights: float | dict[str, float] | None = None, poses: int = 1,
                          ignore: dict[str, np.ndarray] | None = None
                          ) -> tuple[np.ndarray, np.ndarray, list[tuple[str, int]]] | None:
    """What :func:`skinlod.simplify` takes as ``corner_attributes`` / ``attribute_weights`` for ``mesh``:
    ``(values (m, 3, c), weights (c,), layout)``, or None when nothing would be weighted; ``layout``
    lists (attribute name, channels) in the order of the c channels.

    The attributes are those of :data:`ATTRIBUTE_COST_WEIGHTS` the mesh has (TEXCOORD_0, COLOR_0 when
    present, MORPH: the position deltas of all morph targets, 3 channels per target), each corner's
    wedge's values (NaN where a primitive lacks the attribute). ``weights``: None for
    :data:`ATTRIBUTE_COST_WEIGHTS`, a number for every attribute, or attribute name -> weight (names not
    given keep their default; 0 leaves an attribute out). ``poses``: the number of example poses of the
    run, which a MORPH weight is relative to (weight 1: every target costs like one more pose).
    ``ignore`` (see :func:`skinlod.pipeline.corner_groups`): wedges whose values are left out (NaN: no
    cost there).
    """
    if weights is None or isinstance(weights, dict):
        table = dict(ATTRIBUTE_COST_WEIGHTS)
        for name, w in (weights or {}).items():
            if name not in ATTRIBUTE_COST_WEIGHTS:
                raise InputError(f"attribute_weights: {name!r} is not one of {', '.join(ATTRIBUTE_COST_WEIGHTS)}")
            table[name] = w
    else:  # a number weighs the UVs and colours; morph targets and normals are weighed by name only
        table = {name: (weights if name not in ("MORPH", "NORMAL") else 0.0) for name in ATTRIBUTE_COST_WEIGHTS}
    columns, channel_weights, layout = [], [], []
    for name, w in table.items():
        try:
            w = float(w)
        except (TypeError, ValueError):
            raise InputError(f"attribute weight of {name} must be a number, got {w!r}") from None
        if not (np.isfinite(w) and w >= 0):
            raise InputError(f"attribute weight of {name} must be a finite number >= 0, got {w!r}")
        values = _morph_positions(mesh) if name == "MORPH" else mesh.wedge_attributes.get(name)
        unused = (ignore or {}).get(name)
        if values is None or w == 0 or (unused is not None and unused.all()):
            continue
        if unused is not None:
            values = np.where(unused[:, None], np.nan, values)
        if np.isinf(values).any():  # NaN is a missing value; an infinity is no value glTF allows
            raise InputError(f"{mesh.name}: {name} has infinite values")
        corner_values = values[mesh.face_wedges]
        if name == "MORPH":
            # Deltas are lengths already and the core counts a wedge's attribute error once per pose
            # (see attribute_scales: scale = weight x diagonal): a scale of sqrt(w / poses) makes each
            # target weigh like w example poses.
            diagonal = bounding_diagonal(mesh.vertices, mesh.faces)
            scale = np.sqrt(w / max(int(poses), 1)) / diagonal if diagonal > 0 else 0.0
            channel_weights += [scale] * values.shape[1]
        else:
            channel_weights += [w] * values.shape[1]
        columns.append(corner_values)
        layout.append((name, int(values.shape[1])))
    if not columns:
        return None
    return np.concatenate(columns, axis=2), np.array(channel_weights), layout


def _morph_positions(mesh: SkinnedMesh) -> np.ndarray | None:
    """(wedges, 3 x targets) the POSITION deltas of every morph target that moves the mesh, or None."""
    deltas = [np.asarray(t["POSITION"], dtype=np.float64) for t in mesh.morph_targets if "POSITION" in t]
    deltas = [d for d in deltas if np.nan_to_num(d).any()]
    return np.concatenate(deltas, axis=1) if deltas else None


def any_weight(attribute_weights) -> bool:
    """Whether attribute weights (None, a number or name -> number) put any attribute in the cost."""
    if isinstance(attribute_weights, dict):
        return any(attribute_weights.values())
    return bool(attribute_weights)


def unused_weight_notes(jobs: Sequence[SkinnedMesh], attribute_weights) -> list[str]:
    """Report lines for attribute weights the user set on attributes no mesh has."""
    if not isinstance(attribute_weights, dict):
        return []
    lines = []
    for name, w in attribute_weights.items():
        if not w:
            continue
        has = any(m.morph_targets if name == "MORPH" else name in m.wedge_attributes for m in jobs)
        if not has:
            what = "morph targets" if name == "MORPH" else f"a {name} attribute"
            lines.append(f"attribute weight of {name} has no effect: no mesh has {what}")
    return lines


# Priced seams (the default with solved attributes): the UV / colour weights of the cost, over
# ATTRIBUTE_COST_WEIGHTS. Crossing a seam is paid in attribute error, so the weight sets the exchange rate
# between texture and geometry; measured on CesiumMan and the Fox (bench/defaults.py): 1.0 lowered both
# the held-out error (Fox 10 %: 1.18 -> 1.04 %) and the texture displacement (CesiumMan 10 %: 6.9 -> 2.4 %
# of the surface over 4 texels, Fox 66.8 -> 62.9 %) against 0.1.
PRICED_COST_WEIGHTS = {"TEXCOORD_0": 1.0, "COLOR_0": 1.0}
# Attributes whose seams a priced run prices (the others, and material borders, stay walls).
PRICED_PREFIXES = ("TEXCOORD_", "COLOR_")
# Creases (a creased mesh's split normals) are priced like UV seams: a collapse may cross or move one,
# paying the normal attribute error of the wedges on both sides (NORMAL in the cost at this weight,
# units as TEXCOORD_0's: a unit of normal deviation like a move of w diagonals) and the seam-line
# planes; the wedges keep their sides, so written normals stay hard where the input's are. Measured
# (bench/creases.py, 10 % / 5 %): walls at creases sharper than 60 degrees, as first planned, cost the
# Quaternius mech 0.82 % held-out RMS against 0.33 % with every crease priced (walls everywhere: 0.64 %),
# the face planes keep sharp edges as it is; weights of 0.01 and up cost Male_Adult_08 12-30 % RMS.
# Flat-shaded meshes have no creases to price (every edge is hard); ``hard_creases`` makes every crease
# a wall (the rule before).
PRICED_CREASE_WEIGHT = 0.001


def crease_attribute_weights(attribute_weights, priced_creases: bool):
    """The attribute weights of one mesh: NORMAL at :data:`PRICED_CREASE_WEIGHT` where its creases are
    priced (unless the caller weighed it), else out of the cost."""
    if isinstance(attribute_weights, dict) or attribute_weights is None:
        table = dict(attribute_weights or {})
    else:  # a number weighs the UVs and colours (attribute_cost_inputs), morph targets stay out
        table = {"TEXCOORD_0": attribute_weights, "COLOR_0": attribute_weights, "MORPH": 0.0}
    if not priced_creases:
        table["NORMAL"] = 0.0
    elif not (isinstance(attribute_weights, dict) and "NORMAL" in attribute_weights):
        table["NORMAL"] = PRICED_CREASE_WEIGHT
    return table

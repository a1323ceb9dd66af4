"""``skinlod.simplify``: arrays in, levels of detail out. Validation here, the work in C++.

    result = skinlod.simplify(vertices, faces, joints, weights, poses, ratio=0.1)
    result.vertices, result.faces, result.joints, result.weights

    chain = skinlod.simplify(..., levels=[0.5, 0.25, 0.1, 0.05])   # one decimation run
    for level in chain.levels: ...
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from skinlod import _core  # the compiled core (skinlod.io and skinlod.poses import without it)
from skinlod.bone_lod import JointPlan, ancestors, joint_plan
from skinlod.checks import as_array, as_number as _number, check_pose_reach, vertex_flags
from skinlod.errors import InputError
from skinlod.joint_choice import best_per_level, unfitted
from skinlod.cost_units import (DEFAULT_ATTRIBUTE_WEIGHT, attribute_scales, attribute_weights as _attribute_weights,
                                bounding_diagonal, channel_ranges, pose_length_scale)
from skinlod.limits import DEFAULT_MAX_MEMORY, MAX_LEVELS, check_core_memory, out_of_memory
from skinlod.notes import core_notes

__all__ = ["simplify", "SimplifyResult", "Level", "LevelRefit", "METHODS", "REFIT_METHODS", "prepare_skin", "prepare_poses", "attribute_scales",
           "pose_length_scale",
           "DEFAULT_ATTRIBUTE_WEIGHT"]

# Each method is the same decimater with a different cost and placement, so only the method differs.
#   poses:     which poses the quadrics are summed over ("examples" or just the rest pose)
#   placement: "optimal" (solve the rest position) or "endpoint" (halfedge collapse)
#   weights:   "solve" (active-set QP over the union of bones) or "endpoint" (keep the survivor's)
METHODS: dict[str, dict[str, str]] = {
    "skinlod": {"poses": "examples", "placement": "optimal", "weights": "solve"},
    "static": {"poses": "rest", "placement": "endpoint", "weights": "endpoint"},
    # In the rest pose alone the weights do not change E, so solving them returns the regularisation
    # target, the interpolated weights: "interpolate" is the same answer without the QP.
    "static-optimal": {"poses": "rest", "placement": "optimal", "weights": "interpolate"},
    "mohr-gleicher": {"poses": "examples", "placement": "endpoint", "weights": "endpoint"},
    "decoro": {"poses": "examples", "placement": "optimal", "weights": "interpolate"},
}

# Methods refitted by default (``simplify(refit=None)``): skinlod's own; the baselines stay as published
# (:func:`skinlod.pipeline.simplify_asset` refits the rigid meshes of a skinlod run, made with
# static-optimal, too).
REFIT_METHODS = ("skinlod",)

# Influence slots when the cap is lifted (max_influences=None): the solver's half-width.
UNCAPPED_INFLUENCES = 32


@dataclass(frozen=True)
class LevelRefit:
    """What the refit did to one level: the example-pose error (two-sided RMS over the example poses, in % of
    the posed original's bounding-box diagonal) before and after it, and the rounds it kept (0: none helped,
    the level is as the greedy run left it)."""

    error_before: float
    error_after: float
    rounds: int
    samples: int  # correspondences of the last round (both directions)
    backed_off: int  # vertex steps shortened or undone so that no face flips in any example pose
    held: int  # vertices whose rest position stays (on open borders, walls, material borders; locked)
    seconds: float


@dataclass
class Level:
    """One level of detail. Shapes: n' vertices, m' faces, q = max_influences (or widest used)."""

    vertices: np.ndarray  # (n', 3) float64 rest positions
    faces: np.ndarray  # (m', 3) int64
    joints: np.ndarray  # (n', q) int64 bone indices, unused slots 0
    weights: np.ndarray  # (n', q) float64, rows sum to one, unused slots 0
    source_vertex: np.ndarray  # (n',) int64: the input vertex each output vertex grew from
    source_face: np.ndarray  # (m',) int64: the input face each output face is
    vertex_map: np.ndarray  # (n,) int64: output vertex each input vertex merged into (-1: unused)
    target_faces: int
    max_collapse_error: float  # largest collapse cost (quadric error over poses) paid so far
    # (m', 3) int64 when ``corner_groups`` were given: the INPUT corner (index into ``faces.ravel()``,
    # i.e. 3 * input face + k) whose attributes (wedge) each output corner carries; else None.
    corner_source: np.ndarray | None = None
    # (m', 3, c) float64 when ``corner_attributes`` were given: the best value of each output corner's
    # wedge at its vertex (the minimiser of the wedge's attribute quadric; NaN for channels left out
    # of the cost: weight 0, constant, or no value; and for the wedges of a vertex that a relaxed seam
    # rule let move or merge, which may straddle a discontinuity or lie off their chart; and for
    # vertices of vertex_importance 0, whose quadrics weigh nothing); else None.
    corner_attributes: np.ndarray | None = None
    kept_joints: np.ndarray | None = None  # (B',) int64 bones this level keeps (joint budgets); None: all
    refit: LevelRefit | None = None  # the refit's errors; None: not refitted (off, or the input itself)

    @property
    def n_faces(self) -> int:
        return len(self.faces)


@dataclass
class SimplifyResult:
    """All requested levels (largest first); the attributes of the smallest are exposed directly."""

    levels: list[Level]
    method: str
    report: list[str] = field(default_factory=list)  # repairs done to the input, in words
    stats: dict = field(default_factory=dict)  # counts and timings

    @property
    def final(self) -> Level:
        return self.levels[-1]

    @property
    def vertices(self) -> np.ndarray:
        return self.final.vertices

    @property
    def faces(self) -> np.ndarray:
        return self.final.faces

    @property
    def joints(self) -> np.ndarray:
        return self.final.joints

    @property
    def weights(self) -> np.ndarray:
        return self.final.weights


def _array(name: str, value, dtype, ndim: int) -> np.ndarray:
    return as_array(name, value, dtype, (None,) * ndim)


def prepare_poses(poses, n_bones_needed: int) -> np.ndarray:
    """(P, B, 4, 4) or (P, B, 3, 4) bone matrices -> contiguous (P, B, 3, 4) float64, checked."""
    p = _array("poses", poses, np.float64, 4)
    if p.shape[0] < 1 or p.shape[1] < 1 or p.shape[2:] not in ((4, 4), (3, 4)):
        raise InputError(f"poses must have shape (P, B, 4, 4) or (P, B, 3, 4) with P, B >= 1, got {p.shape}")
    if p.shape[2] == 4:
        bottom = p[:, :, 3, :]
        if not np.allclose(bottom, [0.0, 0.0, 0.0, 1.0], atol=1e-6):
            raise InputError("poses must be affine: the last row of every 4x4 bone matrix must be [0, 0, 0, 1]")
        p = np.ascontiguousarray(p[:, :, :3, :])
    if p.shape[1] < n_bones_needed:
        raise InputError(f"joints refer to bone {n_bones_needed - 1} but poses have only {p.shape[1]} bones "
                         "(poses.shape[1])")
    return p


def prepare_skin(vertices, faces, joints, weights) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """Checks and normalises the skinned mesh arrays; returns them with a list of repairs made."""
    report: list[str] = []
    v = _array("vertices", vertices, np.float64, 2)
    if v.shape[0] == 0:
        raise InputError("the mesh is empty: vertices has no rows")
    if v.shape[1] != 3:
        raise InputError(f"vertices must have shape (n, 3), got {v.shape}")
    f = _array("faces", faces, np.int64, 2)
    if f.shape[0] == 0:
        raise InputError("the mesh is empty: faces has no rows")
    if f.shape[1] != 3:
        raise InputError(f"faces must have shape (m, 3) (triangles), got {f.shape}")
    if f.min() < 0 or f.max() >= len(v):
        bad = int(np.argmax((f < 0).any(axis=1) | (f >= len(v)).any(axis=1)))
        raise InputError(f"faces[{bad}] = {f[bad].tolist()} refers to a vertex outside 0..{len(v) - 1}")
    j = _array("joints", joints, np.int64, 2)
    w = _array("weights", weights, np.float64, 2)
    if j.shape[0] != len(v) or w.shape != j.shape:
        raise InputError(f"joints and weights must both have shape (n, k) with n = {len(v)} vertices; "
                         f"got joints {j.shape} and weights {w.shape}")
    if j.shape[1] == 0:
        raise InputError("joints and weights have no influence columns (k = 0)")
    if (j < 0).any():
        row = int(np.argmax((j < 0).any(axis=1)))
        raise InputError(f"joints[{row}] has a negative bone index: {j[row].tolist()}")
    if (w < 0).any():
        row = int(np.argmax((w < 0).any(axis=1)))
        raise InputError(f"weights[{row}] has a negative weight: {w[row].tolist()}")
    sums = w.sum(axis=1)
    if (sums <= 0).any():
        row = int(np.argmax(sums <= 0))
        raise InputError(f"weights[{row}] are all zero: vertex {row} is bound to no bone")
    off = np.abs(sums - 1.0) > 1e-6
    if off.any():
        report.append(f"renormalised weights on {int(off.sum())} of {len(v)} vertices "
                      f"(sums {sums.min():.3f}-{sums.max():.3f})")
        w = w / sums[:, None]
    return v, f, j, w, report


def _face_targets(n_faces: int, target_faces, ratio, levels) -> list[int]:
    """Face counts wanted: floats are ratios of the input's faces, integers are face counts."""
    if sum(x is not None for x in (target_faces, ratio, levels)) != 1:
        raise InputError("give exactly one of target_faces, ratio or levels")
    if target_faces is not None:
        items = [_as_count(target_faces)]
    elif ratio is not None:
        items = [float(ratio)]
    else:
        if isinstance(levels, (int, float, str)) or not 0 < len(levels) <= MAX_LEVELS:
            raise InputError(f"levels must be a non-empty sequence of at most {MAX_LEVELS} ratios in (0, 1] or face counts")
        items = [_as_count(x) if isinstance(x, (int, np.integer)) else float(x) for x in levels]
    targets = []
    for item in items:
        if isinstance(item, float):
            if not (0.0 < item <= 1.0):
                raise InputError(f"ratio must be in (0, 1], got {item}")
            item = max(1, int(round(item * n_faces)))
        targets.append(item)
    return targets


def _as_count(x) -> int:
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, np.integer)) or x < 1:
        raise InputError(f"a target face count must be an integer of at least 1, got {x!r}")
    return int(x)


def simplify(
    vertices,
    faces,
    joints,
    weights,
    poses,
    *,
    target_faces: int | None = None,
    ratio: float | None = None,
    levels: Sequence[float | int] | None = None,
    max_influences: int | None = 4,
    method: str = "skinlod",
    weight_regularization: float = 1e-4,
    boundary_weight: float = 1.0,
    max_error: float | None = None,
    check_flips: bool = True,
    guard_slivers: bool = True,
    min_quality: float = 0.1,
    max_valence: int = 12,
    progress: Callable[[int, int], None] | None = None,
    host: str = "edge",
    corner_groups=None,
    keep_borders: bool = True,
    seam_weight: float = 1.0,
    relax_seams: bool = True,
    vertex_importance=None,
    locked=None,
    refit_held=None,
    corner_attributes=None,
    attribute_weights=None,
    attributes_move_position: bool = True,
    wall_groups=None,
    max_memory: int | None = DEFAULT_MAX_MEMORY,
    joint_parents=None, joint_budgets: Sequence[int | float | None] | None = None, removable_joints=None,
    remove_joints=None, joint_removal: str = "solve", joint_target: str = "reduced", joint_probe_poses=None,
    joint_probe_frames=None,
    joint_solver: Mapping[str, Any] | None = None, joint_choice: bool = True,
    refit: bool | None = None,
) -> SimplifyResult:
    """Simplify a skinned mesh so that it stays close to the original in the example poses.

    Parameters
    ----------
    vertices : (n, 3) float -- rest positions.
    faces : (m, 3) int -- triangles.
    joints : (n, k) int -- bone indices of each vertex's k influences (zero-padded).
    weights : (n, k) float -- skin weights, non-negative; rows not summing to one are renormalised
        (and reported in ``result.report``).
    poses : (P, B, 4, 4) or (P, B, 3, 4) float -- bone matrices M_b of P example poses
        (glTF: global joint matrix times inverse bind matrix).
    target_faces, ratio, levels : exactly one. ``levels`` (a list of ratios in (0, 1] or of face
        counts) returns every level from ONE decimation run.
    max_influences : at most this many bones per output vertex (1..16; None lifts the cap).
    method : "skinlod" (Landreneau & Schaefer), "static" (rest-pose QEM, halfedge collapse, weights of
        the surviving endpoint), "static-optimal" (rest-pose QEM with optimal placement),
        "mohr-gleicher" (quadrics over the poses, endpoint placement and weights).
    weight_regularization : Tikhonov weight (relative to H's mean diagonal) pulling the solved weights
        toward the endpoints' weights interpolated along the edge; makes the solve unique.
    boundary_weight : weight of the planes holding open borders (0 lets them erode).
    max_error : stop before a collapse costs more than this (quadric error summed over poses).
    check_flips, guard_slivers, min_quality, max_valence : legality checks (see README).
    progress : called as ``progress(done, expected)`` collapses every few thousand collapses.
    host : "edge" (skinlod's EdgeDecimaterT) or "openmesh" (OpenMesh's stock DecimaterT with the same
        modules; for comparison only: it re-ranks only the removed vertex's ring, so around the moved
        survivor its costs and legality go stale -- slower, and worse, see bench/speed.py "host").
    corner_groups : (m, 3) int, optional -- a label per face corner naming the attribute set (wedge:
        UVs, normal, material...) the corner uses; corners of one vertex with equal labels share it
        (any integers; only equality at the same vertex matters). An edge whose two faces disagree
        on the label of either endpoint is a SEAM. Seams stay seams: a seam vertex collapses only
        along a seam edge into a vertex of the same seam (held on the seam line by seam quadrics),
        an interior vertex merges into a seam vertex at the seam vertex's place, and seam corners
        (where seams meet or end) do not move. Each level then has ``corner_source``: which input
        corner's attributes every output corner carries. None: no attribute seams.
    wall_groups : (m, 3) int, optional -- PRICED seams: labels of the seams that stay walls; the others
        may be crossed or moved, paying attribute error and seam planes (wedges then unsolved, NaN).
    keep_borders : open borders (edges with one face) follow the same rules as seams (default);
        False lets border vertices move (held only by the border quadrics, ``boundary_weight``).
    seam_weight : weight of the seam-line planes (relative to the face planes, x squared edge length).
    relax_seams : when the seam rules stall above a target, release the seam corners, then the rules
        (reported; ``stats["corners_released_at"]`` / ``["seams_released_at"]``, 0: never). False: stop.
    vertex_importance : (n,) float >= 0, optional -- a factor on each vertex's quadrics (the cost
        of moving the surface there): e.g. 10 on the face and hands keeps their detail longer, 0
        lets a region go first. See :func:`skinlod.pipeline.joint_importance` for masks from joints.
    locked : (n,) bool, optional -- vertices that never move: a collapse onto one keeps it in place,
        two locked vertices never merge (never relaxed, unlike the seam rules).
    refit_held : (n,) bool, optional -- texture-seam vertices: the refit keeps every level vertex whose
        survivor, or a neighbour's, is one (the pipeline gives the vertices on UV seams).
    corner_attributes : (m, 3, c) or (m, 3) float, optional (needs ``corner_groups``) -- attribute values
        per face corner, aligned with ``corner_groups`` (e.g. UVs, colours); NaN: no value (the face
        then adds nothing for that channel). The collapse cost then includes ATTRIBUTE ERROR (Garland &
        Heckbert 1998 / Hoppe 1999): every wedge (a vertex's corners with one label) carries an
        attribute quadric, the rest-area-weighted squared deviation of its faces' linear attribute
        models from the wedge's value; merged wedges' quadrics are summed, each wedge's value is solved
        in closed form (linear in the position), and the cost of a collapse is E(v*, alpha*) plus the
        minimum of every wedge quadric of the merged vertex at v*. ``level.corner_attributes`` are those
        solved values. Bit-identical to no attributes when every weight is 0.
    attribute_weights : float or (c,) floats >= 0, optional -- per channel (default
        ``DEFAULT_ATTRIBUTE_WEIGHT``); 0 leaves a channel out. Units: see :func:`attribute_scales`
        (weight x the bounding-box diagonal: a deviation of one attribute unit weighs like a move of
        ``weight`` diagonals).
    attributes_move_position : the attribute error also takes part in the position step (Hoppe's joint
        minimisation: the merged vertex goes where geometry and attributes are best kept); False
        keeps v* from the geometry alone and only adds the attribute error to the cost.
    max_memory : bytes the core may need (None: no limit); see :func:`skinlod.limits.check_core_memory`.
    joint_parents, joint_budgets, removable_joints, remove_joints, joint_removal, joint_target,
    joint_probe_poses, joint_probe_frames, joint_solver : bone LOD, see :func:`skinlod.bone_lod.joint_plan`;
        each level's joints are then in ``level.kept_joints``. With ``joint_removal="solve"`` and probe
        poses, each level that removes joints keeps the best on the probe poses (and probe frames) of
        the re-solved, the reparented and the every-joint-then-reparented levels
        (:mod:`skinlod.joint_choice`: up to three core runs;
        ``joint_choice=False``: the re-solve's, as for a run whose result is not final).
    refit : after the greedy run, fit every level's rest positions and weights (connectivity fixed) so that
        its surface lies close to the original's over the example poses (see :data:`REFIT_METHODS`; the
        C++ ``refit.hh``). None (default): on for the methods of :data:`REFIT_METHODS`, off for the
        baselines. Each refitted level's ``refit`` holds its example-pose error before and after.

    Returns
    -------
    SimplifyResult with ``levels`` (largest first); ``.vertices/.faces/.joints/.weights`` are
    those of the smallest level. ``joints``/``weights`` have ``max_influences`` columns.
    """

    if method not in METHODS:
        raise InputError(f"method must be one of {', '.join(METHODS)}; got {method!r}")
    if max_influences is not None and not (isinstance(max_influences, (int, np.integer)) and 1 <= max_influences <= 16):
        raise InputError(f"max_influences must be an integer from 1 to 16 (or None), got {max_influences!r}")
    # Options the core would take silently: NaN or a negative weight gives a run that does nothing
    # (max_error=nan, max_valence=-1) or an unsolved weight step (weight_regularization <= 0).
    weight_regularization = _number("weight_regularization", weight_regularization, minimum=0.0, strict=True)
    boundary_weight = _number("boundary_weight", boundary_weight, minimum=0.0)
    seam_weight = _number("seam_weight", seam_weight, minimum=0.0)
    min_quality = _number("min_quality", min_quality, minimum=0.0)
    if max_error is not None:
        max_error = _number("max_error", max_error, minimum=0.0, allow_inf=True)
    if isinstance(max_valence, (bool, np.bool_)) or not isinstance(max_valence, (int, np.integer)) or max_valence < 3:
        raise InputError(f"max_valence must be an integer of at least 3, got {max_valence!r}")
    v, f, j, w, report = prepare_skin(vertices, faces, joints, weights)
    used_bones = int(j[w > 0].max()) + 1
    example_poses = prepare_poses(poses, used_bones)
    targets = _face_targets(len(f), target_faces, ratio, levels)
    order = sorted(range(len(targets)), key=lambda i: -targets[i])  # the core's level order, stable
    plan = joint_plan(len(targets), example_poses.shape[1], order, joint_parents, joint_budgets, removable_joints,
                      remove_joints, joint_removal, joint_target, joint_probe_poses, joint_solver, joint_probe_frames)
    weighted = np.zeros(example_poses.shape[1], dtype=bool)
    weighted[j[w > 0]] = True
    if plan is not None:  # a joint removal hands weight to the ancestors
        weighted |= ancestors(plan.parents, weighted)
    check_pose_reach("poses", v, example_poses, weighted)
    if plan is not None:
        for name in ("probe_poses", "probe_frames"):
            if getattr(plan, name) is not None:
                check_pose_reach("joint_" + name, v, getattr(plan, name), weighted)
        plan.probe_frames = unfitted(plan.probe_frames, example_poses)
    preset = METHODS[method]
    if preset["poses"] == "rest":
        example_poses = np.ascontiguousarray(np.broadcast_to(np.eye(4)[:3], (1, example_poses.shape[1], 3, 4)))
    cap = UNCAPPED_INFLUENCES if max_influences is None else int(max_influences)
    importance = None
    if vertex_importance is not None:
        importance = _array("vertex_importance", vertex_importance, np.float64, 1)
        if importance.shape != (len(v),):
            raise InputError(f"vertex_importance must have shape ({len(v)},), got {importance.shape}")
        if (importance < 0).any():
            raise InputError(f"vertex_importance[{int(np.argmax(importance < 0))}] is negative")
    lock, held = (vertex_flags(name, value, len(v)) for name, value in (("locked", locked), ("refit_held", refit_held)))
    groups = None
    if corner_groups is not None:
        groups = _array("corner_groups", corner_groups, np.int64, 2)
        if groups.shape != f.shape:
            raise InputError(f"corner_groups must have the shape of faces {f.shape}, got {groups.shape}")
    walls = None if wall_groups is None else _array("wall_groups", wall_groups, np.int64, 2)
    if walls is not None and (groups is None or walls.shape != f.shape):
        raise InputError(f"wall_groups need corner_groups (the seams they leave to the cost), shape {f.shape}")
    attributes, scales = None, None
    if corner_attributes is not None:
        if groups is None:
            raise InputError("corner_attributes need corner_groups (the wedges the values belong to)")
        try:
            values = np.asarray(corner_attributes, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError("corner_attributes must be an (m, 3, c) array of numbers") from None
        if values.ndim == 2:
            values = values[:, :, None]
        if values.ndim != 3 or values.shape[:2] != f.shape or values.shape[2] < 1:
            raise InputError(f"corner_attributes must have shape ({len(f)}, 3, c) (aligned with faces), "
                             f"got {values.shape}")
        if np.isinf(values).any():
            raise InputError("corner_attributes must be finite (NaN for a missing value), not infinite")
        scales = attribute_scales(v, f, values, _attribute_weights(attribute_weights, values.shape[2]),
                                  length_scale=pose_length_scale(example_poses, j, w))
        kept = np.flatnonzero(scales > 0)
        # Centred on each channel's minimum: the core's quadrics subtract large products, which an
        # offset (UVs at 1e3 with a range of 1e-3) would cancel to nothing.
        offsets = channel_ranges(values)[0]
        if kept.size:  # else: no attribute cost at all, exactly the attribute-blind cost
            attributes = np.ascontiguousarray((values[:, :, kept] - offsets[kept]) * scales[kept])

    refit = method in REFIT_METHODS if refit is None else bool(refit)
    need = check_core_memory(v, f, example_poses, attributes, max_memory)

    def run_core(joint_plan_used: JointPlan | None) -> tuple[list[dict], dict]:
        try:
            return _core.simplify(
                v, f, j, w, example_poses, targets,
                max_influences=cap,
                placement=preset["placement"],
                weight_mode=preset["weights"],
                weight_regularization=float(weight_regularization),
                boundary_weight=float(boundary_weight),
                max_error=math.inf if max_error is None else float(max_error),
                check_flips=bool(check_flips),
                guard_slivers=bool(guard_slivers),
                min_quality=float(min_quality),
                max_valence=int(max_valence),
                progress=progress,
                host=host,
                corner_groups=groups,
                keep_borders=bool(keep_borders),
                seam_weight=float(seam_weight),
                relax_seams=bool(relax_seams),
                vertex_importance=importance,
                locked=lock,
                refit_held=held,
                corner_attributes=attributes,
                attributes_move_position=bool(attributes_move_position),
                wall_groups=walls,
                refit=bool(refit),
                **({} if joint_plan_used is None else joint_plan_used.core_arguments()),
            )
        except ValueError as exc:  # the core's own input checks (e.g. no usable face left)
            raise InputError(str(exc)) from None
        except MemoryError:  # std::bad_alloc in the core (pybind11 turns it into MemoryError)
            raise out_of_memory(need) from None
    raw_levels, stats = run_core(plan)
    stats = dict(stats)
    if joint_choice and plan is not None and plan.removal == "solve":  # per level, the best of three (.joint_choice)
        raw_levels, stats["joint_levels"], chosen = best_per_level(raw_levels, stats["joint_levels"], run_core, plan,
                                                                   (v, f, j, w))  # each run reports progress
        report.extend(chosen)
    report.extend(core_notes(stats, cap))
    width = cap if max_influences is not None else max(lv["joints"].shape[1] for lv in raw_levels)
    out_levels = []
    for lv in raw_levels:
        lv["joints"], lv["weights"] = plan.on_kept_joints(lv, report) if plan is not None else (lv["joints"], lv["weights"])
        pad = width - lv["joints"].shape[1]
        solved = None
        if attributes is not None:  # back to the input's units, NaN for the channels left out
            solved = np.full((len(lv["faces"]), 3, len(scales)), np.nan)
            if lv["corner_attributes"] is not None:
                solved[:, :, kept] = lv["corner_attributes"] / scales[kept] + offsets[kept]
        out_levels.append(
            Level(
                vertices=lv["vertices"], faces=lv["faces"],
                joints=np.pad(lv["joints"], ((0, 0), (0, pad))),
                weights=np.pad(lv["weights"], ((0, 0), (0, pad))),
                source_vertex=lv["source_vertex"],
                source_face=lv["source_face"],
                vertex_map=lv["vertex_map"],
                target_faces=int(lv["target_faces"]),
                max_collapse_error=float(lv["max_collapse_error"]),
                corner_source=lv["corner_source"],
                corner_attributes=solved,
                kept_joints=lv["kept_joints"],
                refit=LevelRefit(**{k: lv["refit"][k] for k in ("error_before", "error_after", "rounds", "samples",
                                                                "backed_off", "held", "seconds")})
                if lv["refit"]["applied"] else None,
            )
        )
    report.extend(plan.report(stats["joint_levels"]) if plan is not None else [])
    stats["n_poses"] = int(example_poses.shape[0])
    stats["refit"] = bool(refit)
    stats["joint_choice"] = bool(joint_choice)
    stats["attribute_channels"] = 0 if attributes is None else int(attributes.shape[2])
    stats["input_faces"] = int(len(f))
    return SimplifyResult(levels=out_levels, method=method, report=report, stats=stats)

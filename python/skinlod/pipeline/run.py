"""The run over a whole file: every mesh of an asset simplified to every level, timed and reported.

Owns :func:`simplify_asset` and its result types (:class:`LodRun`, :class:`MeshLods`): pose sampling per
skin, one decimation run per mesh for all levels, rigid meshes in their rest pose, and the passes that
share the file's budget (:mod:`.budget`). Rigid meshes (unskinned parts, e.g. parented to joint nodes) are
simplified as one-bone meshes in their rest pose: their motion is rigid, so their rest-space error is
their error in every pose.
"""
from __future__ import annotations

import inspect
import math
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from skinlod.api import METHODS, REFIT_METHODS, SimplifyResult, simplify
from skinlod.errors import InputError
from skinlod.io import Asset, MeshGeometry, SkinnedMesh, posing
from skinlod.io.summary import all_triangles
from skinlod.normals import CREASE_DEG, normal_style
from skinlod.poses import parse_pose_spec

from .arguments import check_run_arguments
from .attribute_cost import (ATTRIBUTE_MODES, DEFAULT_COST_BY_MODE, PRICED_COST_WEIGHTS, PRICED_PREFIXES, any_weight,
                             attribute_cost_inputs, crease_attribute_weights, unused_weight_notes)
from .budget import MAX_PASSES, initial_targets, level_budgets, rebalance
from .allocation import balanced_targets, cost_unit, error_curve
from .floors import ERROR_FLOOR, apply_floors, floor_note, probe_grid
from .importance import (checked_importance, checked_joint_names, color_importance, joint_importance, joint_weight,
                         parse_color_mask)
from .joints import joint_notes, joint_options, kept_joint_names
from .levels import is_full_detail, level_geometry
from .seam_sets import seam_set_notes, unread_texcoords
from .seams import corner_groups, seam_vertices, uv_charts

NORMAL_MODES = ("auto", "smooth", "recompute", "copy")


@dataclass
class MeshLods:
    mesh: SkinnedMesh
    result: SimplifyResult
    geometries: list[MeshGeometry]  # one per level, largest first
    targets: list[int] = field(default_factory=list)  # face budget of each level given to this mesh (final)
    runs: int = 1  # decimation runs this mesh took (> 1: it absorbed another mesh's shortfall)
    kept_joints: list[list[str]] | None = None  # bone LOD: names of the joints each level keeps
    skin_joints: int = 0  # joints of the mesh's skin (0: rigid)

    @property
    def reached(self) -> list[int]:
        return [len(g.faces) for g in self.geometries]

    @property
    def stalled(self) -> list[bool]:
        """Per level: the decimater stopped above this mesh's target (no legal collapse was left)."""
        return [r > t for r, t in zip(self.reached, self.targets)]

    def summary(self) -> dict:
        return {"mesh_index": self.mesh.mesh_index, "name": self.mesh.name,
                "kind": "skinned" if self.mesh.is_skinned else "rigid", "method": self.result.method,
                "input_triangles": int(len(self.mesh.faces)), "targets": list(self.targets),
                "reached": self.reached, "stalled": self.stalled, "runs": self.runs,
                **({} if self.kept_joints is None else {"kept_joints": self.kept_joints})}


@dataclass
class LodRun:
    meshes: list[MeshLods]
    ratios: list[float]
    pose_labels: dict[int, list[str]]  # skin index -> labels of the example poses used
    seconds: dict[str, float] = field(default_factory=dict)  # poses, decimate
    report: list[str] = field(default_factory=list)
    budgets: list[int] = field(default_factory=list)  # triangles wanted per level over the simplified meshes
    untouched_triangles: int = 0  # triangles of the file's meshes not simplified (kept as they are)
    passes: int = 1  # decimation passes the budget allocation took
    normal_modes: dict[int, str] = field(default_factory=dict)  # mesh index -> the writer's normals mode
    floors: dict[int, int] = field(default_factory=dict)  # mesh index -> fewest faces its error floor allows
    stopped_short: list[int] = field(default_factory=list)  # levels the error floors kept above their budget
    error_stops: dict[int, int] = field(default_factory=dict)  # level -> triangles asked for, where --max-error stopped it

    def writer_normals(self) -> dict[int, str]:
        """What :func:`skinlod.io.write_gltf` takes as ``normals``: per mesh, "faceted" for flat-shaded
        meshes, "recompute" or "copy" (see ``simplify_asset(normals=)``)."""
        return dict(self.normal_modes)

    def replacements(self) -> dict[int, list[MeshGeometry]]:
        """What :func:`skinlod.io.write_gltf` takes: mesh index -> levels."""
        return {m.mesh.mesh_index: m.geometries for m in self.meshes}

    def level_joints(self) -> dict[int, list]:
        """What :func:`skinlod.io.write_gltf` takes as ``level_joints``: per mesh with a joint reduction,
        each level's kept bones (None where it keeps every joint, e.g. full detail)."""
        out = {}
        for m in self.meshes:
            if m.kept_joints is None:
                continue
            # A full-detail level also writes vertices that only degenerate faces use, with the input's
            # weights: their joints stay in its skin.
            out[m.mesh.mesh_index] = [
                None if lv.kept_joints is None or len(lv.kept_joints) == m.skin_joints
                else np.union1d(lv.kept_joints, np.asarray(g.joints)[np.asarray(g.weights) > 0])
                for lv, g in zip(m.result.levels, m.geometries)]
        return out

    def refit_errors(self) -> list[tuple[float, float] | None]:
        """Per level: the example-pose error (RMS, % of each mesh's posed diagonal) before and after the refit,
        over the meshes refitted (their squares weighted by their input triangles); None where no mesh was."""
        out: list[tuple[float, float] | None] = []
        for i in range(len(self.ratios)):
            fits = [(len(m.mesh.faces), m.result.levels[i].refit) for m in self.meshes
                    if i < len(m.result.levels) and m.result.levels[i].refit is not None]
            total = sum(n for n, _ in fits)
            out.append(None if not total else tuple(
                math.sqrt(sum(n * getattr(r, key) ** 2 for n, r in fits) / total)
                for key in ("error_before", "error_after")))
        return out

    def refit_seconds(self) -> float:
        """Seconds the refit took over every mesh (part of ``seconds["decimate"]``)."""
        return float(sum(m.result.stats.get("seconds_refit", 0.0) for m in self.meshes))

    def triangle_counts(self) -> list[int]:
        """Triangles of each level summed over the simplified meshes."""
        return [sum(len(m.geometries[i].faces) for m in self.meshes) for i in range(len(self.ratios))]

    def file_triangle_counts(self) -> list[int]:
        """Triangles of each level's whole file: simplified meshes plus the untouched ones."""
        return [n + self.untouched_triangles for n in self.triangle_counts()]

    def mesh_table(self) -> list[dict]:
        """Per mesh: input triangles, target and reached triangles of every level, stalls, runs."""
        return [m.summary() for m in self.meshes]


def rigid_method(method: str) -> str:
    """The rest-pose method for rigid meshes matching ``method``'s placement."""
    return "static-optimal" if METHODS[method]["placement"] == "optimal" else "static"


def _reached(mesh: SkinnedMesh, result: SimplifyResult) -> list[int]:
    return [len(mesh.faces) if is_full_detail(mesh, lv) else lv.n_faces for lv in result.levels]


def simplify_asset(
    asset: Asset,
    ratios: Sequence[float | int],
    *,
    poses: str = "auto",
    method: str = "skinlod",
    max_influences: int | None = 4,
    skinned_only: bool = False,
    seams: bool = True,
    normal_crease_deg: float | None = None,
    importance: dict[str, float] | None = None,
    lock_joints: Sequence[str] | None = None,
    importance_color: str | None = None,
    attributes: str = "auto",
    attribute_weights: float | dict[str, float] | None = None,
    hard_seams: bool = False,
    hard_creases: bool = False,
    keep_seams: Sequence[str] | None = None,
    normals: str = "auto",
    error_floor: float | None = ERROR_FLOOR,
    progress: Callable[[str, int, int], None] | None = None,
    joint_budgets: Sequence[int | float | None] | None = None,
    remove_joints: Sequence[tuple[int, str]] | None = None,
    keep_joints: Sequence[str] | None = None,
    joint_removal: str = "solve",
    joint_target: str = "reduced",
    refit: bool | None = None,
    **options,
) -> LodRun:
    """Simplify every mesh of ``asset`` (skinned, and rigid unless ``skinned_only``) to each level.

    ``ratios``: per level, a ratio in (0, 1] of the simplified meshes' triangles, or an integer triangle
    count. The file's budget of each level is split over the meshes in proportion to their triangles,
    and what a mesh cannot remove is passed to the others (see the module docstring); every mesh takes
    ONE decimation run for all levels per pass. ``poses`` is a pose spec (see
    :func:`skinlod.poses.parse_pose_spec`); "auto" takes 16 frames of the file's animations, or 16 seeded
    random poses (45 degrees) when it has none. Rigid meshes use :func:`rigid_method` of ``method`` in
    their rest pose. ``progress(mesh_name, done, expected)`` is forwarded from the decimater.

    ``seams`` (default): every mesh is simplified with its :func:`corner_groups` (UV, colour, morph and
    material seams stay seams, and every output corner carries a wedge of its own sector);
    ``normal_crease_deg`` makes hard normal edges seams too. ``seams=False`` is the attribute-blind
    run (corners mapped afterwards by :func:`corner_wedges`). Open borders are kept unless
    ``keep_borders=False`` is passed (an option of :func:`skinlod.simplify`).

    ``importance`` (joint name -> factor, see :func:`joint_importance`) scales the cost around those
    joints on every skinned mesh; ``lock_joints``: vertices weighted at least half to these joints (and
    the joints below them) never move. Both are for skinned meshes (rigid ones are left as they are).
    ``importance_color``: a painted mask, ``"ATTR[:CHANNEL][=FACTOR]"`` (e.g. ``"COLOR_0:r=10"``; channel
    r/g/b/a or 0-3, default r; factor at full paint, default 10): every mesh with that attribute takes
    :func:`color_importance` (multiplied with the joints' importance); an error if no mesh has it.

    ``attributes``: "auto" (default) is "solved" with ``seams``, else "interpolate" (measured in
    bench/attributes.py: solved UVs render CesiumMan 21-29 % and the Fox at 10 % 19 % closer to the
    original for 0-10 % more geometric error); with the refit on, "auto" then fits the levels' UVs to
    where the input's texture lands on them (:func:`skinlod.pipeline.uv_fit.fit_corner_uvs`). "interpolate" gives every output corner the UVs, colours
    and morph deltas of the input surface at its place (:func:`interpolate_corner_attributes`); "copy"
    the values of the one input wedge it maps to (the behaviour before interpolation).

    ``attributes="solved"``: the UVs and colours in the collapse cost take each wedge's solved
    values (the attribute quadric's optimum at the vertex: a least-squares fit over the merged region,
    rather than exact at the corner) and the rest is interpolated; see :func:`level_geometry`.

    ``attribute_weights`` (with ``seams``): the collapse cost includes the error of TEXCOORD_0 and
    COLOR_0 (attribute quadrics, see :func:`skinlod.simplify`), weighted per attribute: a number weights
    every attribute alike, a dict names them (others take :data:`ATTRIBUTE_COST_WEIGHTS`), 0 is the
    geometric cost alone (bit-identical to a run without attributes); None takes
    :data:`DEFAULT_COST_BY_MODE` of ``attributes`` (off for "interpolate" and "copy",
    :data:`ATTRIBUTE_COST_WEIGHTS` for "solved", MORPH off), and a dict's names override that default.
    MORPH weighs the morph targets' position deltas as extra example deformations (each target like
    that many example poses). See :func:`attribute_cost_inputs`.

    Seams that matter (``seams``): a TEXCOORD_n set that no texture of a primitive's material reads is
    no seam there and not in the cost (gltfpack's rule; ``keep_seams`` names sets to count anyway).
    UV and colour seams in the cost are PRICED (``skinlod.simplify(wall_groups=)``): a collapse may
    cross or move them, paying their attribute error and the seam planes, at the weights of
    :data:`PRICED_COST_WEIGHTS`; material borders, morph seams and open borders stay walls. A creased
    mesh's creases are priced too (the normal attribute error at :data:`skinlod.pipeline.attribute_cost.PRICED_CREASE_WEIGHT` and the
    seam planes); ``hard_creases=True`` keeps every crease a wall. ``hard_seams=True`` makes every seam a wall (the rule before). The report says which
    sets were seams.

    ``normals``: "auto" (default) reads each mesh's own normals (:func:`skinlod.normals.normal_style`):
    a flat-shaded mesh is written with face normals ("faceted"), a creased one keeps its creases as
    seams (``normal_crease_deg``, default :data:`skinlod.normals.CREASE_DEG`) and recomputes smooth
    normals between them; "smooth" (or "recompute") recomputes smooth normals everywhere with creases
    only where ``normal_crease_deg`` says; "copy" copies the source normals. The writer's modes are
    ``run.writer_normals()``.

    ``error_floor`` (default :data:`skinlod.pipeline.floors.ERROR_FLOOR`; None: off): in a file of
    several meshes, none past a rest-pose Hausdorff distance of that fraction of its own diagonal, nor
    with faces turned over; a mesh at its floor keeps its triangles, the others pay, and a level the
    floors keep above its budget stops short (one report line with the triangles of every mesh;
    ``run.stopped_short``, ``run.floors``). A file of one mesh gets the ratio asked for.

    Bone LOD (skinned meshes; see :func:`skinlod.pipeline.joints.joint_options`): ``joint_budgets`` per
    level (a joint count, a fraction of the skin's joints, or None), ``remove_joints`` (level index,
    name or glob) pairs gone from that level on, ``keep_joints`` names or globs never removed,
    ``joint_removal`` "solve" (default) or "reparent"; ``joint_target`` "reduced" (default) or
    "original" (see :func:`skinlod.bone_lod.joint_plan`). Each mesh's levels then list their joints
    (``MeshLods.kept_joints``; :meth:`LodRun.level_joints` for the writer).

    ``refit`` (default None: on with ``method="skinlod"``, never for the baselines): every level of every mesh,
    rigid ones included, is refitted after its greedy run (see :func:`skinlod.simplify`); the example-pose
    error of each level before and after is in :meth:`LodRun.refit_errors`.
    """
    check_run_arguments(asset, ratios, options, OWN_KEYWORDS)
    importance = checked_importance(importance)
    lock_joints = checked_joint_names(lock_joints, "lock_joints")
    options["refit"] = method in REFIT_METHODS if refit is None else bool(refit) and method in REFIT_METHODS
    # The default attributes of a refitted run fit their UVs too (uv_fit); a mode asked for is kept as it is.
    fit_uvs = attributes == "auto" and seams and options["refit"]
    if attributes == "auto":
        attributes = "solved" if seams else "interpolate"
    if attributes not in ATTRIBUTE_MODES:
        raise InputError(f"attributes must be auto or one of {', '.join(ATTRIBUTE_MODES)}; got {attributes!r}")
    if method not in METHODS:
        raise InputError(f"method must be one of {', '.join(METHODS)}; got {method!r}")
    if normals not in NORMAL_MODES:
        raise InputError(f"normals must be one of {', '.join(NORMAL_MODES)}; got {normals!r}")
    if error_floor is not None and not (np.isfinite(error_floor) and error_floor > 0):
        raise InputError(f"error_floor must be a fraction > 0 or None, got {error_floor!r}")
    bad_keep = [n for n in (keep_seams or ()) if not str(n).startswith("TEXCOORD_")]
    if bad_keep:
        raise InputError(f"keep_seams takes TEXCOORD_n names, got {', '.join(map(repr, bad_keep))}")
    user_weights = attribute_weights
    mode_default = DEFAULT_COST_BY_MODE[attributes]
    if attributes == "solved" and seams and not hard_seams:
        mode_default = {**mode_default, **PRICED_COST_WEIGHTS}
    if attribute_weights is None:
        attribute_weights = mode_default
    elif isinstance(attribute_weights, dict):  # the names given, over the mode's default
        attribute_weights = {**(mode_default or {}), **attribute_weights}
    if not seams and any_weight(attribute_weights):
        raise InputError("attribute_weights need seams (the attribute quadrics live on the seam-aware wedges); "
                         "drop them or keep the seams")
    if attributes == "solved" and not seams:
        raise InputError("attributes='solved' needs seams (the attribute quadrics live on the seam-aware wedges)")

    t0 = time.perf_counter()
    spec = poses
    if spec == "auto":
        spec = "anim:16" if asset.animations else "random:16:45"
    pose_sets, pose_labels = {}, {}
    for mesh in asset.meshes:
        if mesh.skin_index not in pose_sets:
            pose_sets[mesh.skin_index] = parse_pose_spec(spec, asset, mesh.skin_index)
            pose_labels[mesh.skin_index] = list(pose_sets[mesh.skin_index].labels)
    pose_seconds = time.perf_counter() - t0

    joints = joint_options(asset, asset.meshes, len(ratios), joint_budgets, remove_joints, keep_joints, joint_removal,
                           joint_target)
    t0 = time.perf_counter()
    notes: list[str] = []
    rigid = [] if skinned_only else [m for m in asset.rigid_meshes if len(m.faces)]
    color_mask = None if importance_color is None else parse_color_mask(importance_color)
    if color_mask is not None:
        painted = [m.name for m in [*asset.meshes, *rigid] if color_mask[0] in m.wedge_attributes]
        if not painted:
            raise InputError(f"{asset.path.name}: no mesh has a {color_mask[0]} attribute to take the importance from")
        notes.append(f"importance from {color_mask[0]} channel {color_mask[1]} (x{1 + color_mask[2]:g} at full "
                     f"paint) on {', '.join(painted)}")
    while True:  # restarts only when a rigid mesh turns out to have nothing to simplify
        jobs = [*asset.meshes, *rigid]
        try:
            run = _allocate_and_decimate(asset, jobs, ratios, pose_sets, method, max_influences, progress, options,
                                         seams, normal_crease_deg, importance, lock_joints, attributes,
                                         attribute_weights, color_mask, hard_seams, keep_seams, normals,
                                         error_floor, joints, hard_creases, fit_uvs)
            break
        except _RigidFailure as failure:
            rigid.remove(failure.mesh)
            notes.append(f"rigid mesh {failure.mesh.name!r} left unchanged: {failure.error}")
    if user_weights is not None:
        notes += unused_weight_notes(jobs, user_weights)
    run.pose_labels = pose_labels
    run.untouched_triangles = max(all_triangles(asset.gltf) - sum(len(m.faces) for m in jobs), 0)
    if run.untouched_triangles:
        why = "rigid meshes, skinned only" if skinned_only else "meshes not simplified"
        notes.append(f"kept {run.untouched_triangles} triangles as they are ({why})")
    run.report = notes + run.report
    run.seconds = {"poses": pose_seconds, "decimate": time.perf_counter() - t0}
    return run


OWN_KEYWORDS = [name for name in inspect.signature(simplify_asset).parameters if name not in ("asset", "ratios",
                                                                                            "options")]


class _RigidFailure(Exception):
    def __init__(self, mesh: SkinnedMesh, error: Exception):
        super().__init__(str(error))
        self.mesh, self.error = mesh, error


def _allocate_and_decimate(asset: Asset, jobs: list[SkinnedMesh], ratios, pose_sets: dict, method: str,
                           max_influences, progress, options: dict, seams: bool = True,
                           normal_crease_deg: float | None = None, importance: dict[str, float] | None = None,
                           lock_joints: Sequence[str] | None = None, attributes: str = "interpolate",
                           attribute_weights: float | dict[str, float] | None = None,
                           color_mask: tuple[str, int, float] | None = None, hard_seams: bool = False,
                           keep_seams: Sequence[str] | None = None, normals: str = "auto",
                           error_floor: float | None = None,
                           joints: dict[int, dict] | None = None, hard_creases: bool = False,
                           fit_uvs: bool = False) -> LodRun:
    face_counts = np.array([len(m.faces) for m in jobs], dtype=np.int64)
    if len(jobs) == 0 or face_counts.sum() == 0:
        raise InputError(f"{asset.path.name}: no triangles to simplify")
    level_ratios, totals = level_budgets(int(face_counts.sum()), ratios)
    if any(b > a for a, b in zip(totals, totals[1:])):  # one greedy run makes the levels finest first
        raise InputError(f"levels must not grow from the first to the last: budgets {totals} for {list(ratios)}")
    run = LodRun(meshes=[], ratios=level_ratios, pose_labels={}, budgets=totals)
    identity = np.eye(4)[None, None]
    ignored = {m.mesh_index: unread_texcoords(asset.gltf, m, keep_seams or ()) for m in jobs} if seams else {}
    styles = {m.mesh_index: normal_style(m) for m in jobs}
    run.normal_modes = {m.mesh_index: "copy" if normals == "copy" else
                        "faceted" if normals == "auto" and styles[m.mesh_index] == "faceted" else "recompute"
                        for m in jobs}
    creases = {m.mesh_index: CREASE_DEG if normal_crease_deg is None and normals in ("auto", "copy")
               and styles[m.mesh_index] == "creased" else normal_crease_deg for m in jobs}
    groups = [corner_groups(m, creases[m.mesh_index], ignored.get(m.mesh_index)) for m in jobs]
    per_mesh: list[dict] = []
    layouts: list[list[tuple[str, int]] | None] = []
    priced_names: set[str] = set()
    crease_rule: str | None = None  # "priced" or "wall" when a mesh has creases
    for mesh, group in zip(jobs, groups):
        extra = dict(options, corner_groups=group) if seams else dict(options)
        n_poses = len(pose_sets[mesh.skin_index].matrices) if mesh.is_skinned else 1
        crease = creases[mesh.mesh_index]
        priced_creases = (seams and not hard_seams and not hard_creases and crease is not None
                          and styles[mesh.mesh_index] == "creased")
        cost = attribute_cost_inputs(mesh, crease_attribute_weights(attribute_weights, priced_creases), n_poses,
                                     ignored.get(mesh.mesh_index)) if seams else None
        layouts.append(None if cost is None else cost[2])
        if cost is not None:
            extra["corner_attributes"], extra["attribute_weights"], _ = cost
            priced = [name for name, _ in cost[2] if name.startswith(PRICED_PREFIXES)]
            if (priced or priced_creases) and not hard_seams:  # the other seams are walls
                priced_names.update(priced)
                if priced:  # the refit keeps the texture seams and their neighbours (not the creases)
                    extra["refit_held"] = seam_vertices(mesh.faces, corner_groups(
                        mesh, None, ignored.get(mesh.mesh_index)), len(mesh.vertices))
                extra["wall_groups"] = corner_groups(mesh, None if priced_creases else crease,
                                                     ignored.get(mesh.mesh_index), exclude=priced)
        if seams and crease is not None and styles[mesh.mesh_index] == "creased":
            crease_rule = "priced" if priced_creases and "wall_groups" in extra else crease_rule or "wall"
        if mesh.is_skinned and importance:
            extra["vertex_importance"] = joint_importance(asset, mesh, importance)
        if color_mask is not None and color_mask[0] in mesh.wedge_attributes:
            painted = color_importance(mesh, *color_mask)
            extra["vertex_importance"] = extra.get("vertex_importance", 1.0) * painted
        if mesh.is_skinned and lock_joints:
            extra["locked"] = joint_weight(asset, mesh, list(lock_joints)) >= 0.5
        extra.update((joints or {}).get(mesh.mesh_index, {}))
        per_mesh.append(extra)

    # The refit (options["refit"]) runs on the first pass and on the final results only: the allocation's
    # probe runs, the passes that rebalance the budget and the error floors' probes go without it. A mesh
    # with bone LOD gets both it and the choice of skinlod.joint_choice (three runs) on its final result
    # only, made again once the passes are over.
    refit_wanted = bool(options.get("refit"))
    first_pass = True

    def decimate(k: int, targets: np.ndarray, refit: bool | None = None, with_joints: bool = True) -> SimplifyResult:
        mesh = jobs[k]
        final = (first_pass and "joint_parents" not in per_mesh[k]) if refit is None else refit
        mesh_options = dict(per_mesh[k], refit=refit_wanted and final, joint_choice=final)
        if not with_joints:  # a probe run (allocation, floors), on its own grid of levels: with every joint
            mesh_options = {key: value for key, value in mesh_options.items()
                            if key not in (joints or {}).get(mesh.mesh_index, {})}
        callback = None
        if progress is not None:
            callback = lambda done, expected, name=mesh.name: progress(name, done, expected)  # noqa: E731
        levels = [int(t) for t in targets]
        if mesh.is_skinned:
            return simplify(mesh.vertices, mesh.faces, mesh.joints, mesh.weights, pose_sets[mesh.skin_index].matrices,
                            levels=levels, method=method, max_influences=max_influences, progress=callback,
                            **mesh_options)
        n = len(mesh.vertices)
        try:
            return simplify(mesh.vertices, mesh.faces, np.zeros((n, 1), dtype=np.int64), np.ones((n, 1)), identity,
                            levels=levels, method=rigid_method(method), max_influences=1, progress=callback,
                            **mesh_options)
        except (InputError, ValueError) as exc:  # the core says ValueError for "no usable face"
            raise _RigidFailure(mesh, exc) from None

    targets = initial_targets(face_counts, totals)
    probes: list[SimplifyResult | None] = [None] * len(jobs)
    if len(jobs) > 1:  # the budget goes where the collapses cost least (.allocation), read off one probe run each
        probes = [decimate(k, np.array(probe_grid(len(mesh.faces))), refit=False, with_joints=False)
                  for k, mesh in enumerate(jobs)]
        curves = [error_curve([lv.n_faces for lv in probe.levels], [lv.max_collapse_error for lv in probe.levels],
                              len(mesh.faces), cost_unit(asset, mesh, pose_sets)) for mesh, probe in zip(jobs, probes)]
        targets = balanced_targets(curves, face_counts, totals)
    results: list[SimplifyResult] = [decimate(k, targets[k]) for k in range(len(jobs))]
    first_pass = False
    runs = np.ones(len(jobs), dtype=np.int64)
    reached = np.array([_reached(m, r) for m, r in zip(jobs, results)], dtype=np.int64).reshape(targets.shape)
    for p in range(1, MAX_PASSES):
        new = rebalance(targets, reached, totals, face_counts, first=p == 1)
        again = np.nonzero((new != targets).any(axis=1))[0]
        if again.size == 0:
            break
        targets = new
        run.passes = p + 1
        for k in again:
            results[k] = decimate(int(k), targets[k])
            runs[k] += 1
            reached[k] = _reached(jobs[k], results[k])

    floors = np.ones(len(jobs), dtype=np.int64)
    if error_floor is not None and len(jobs) > 1:  # the shared budget's guard (see .floors)
        targets, reached = apply_floors(jobs, results, targets, reached, runs, floors, totals, face_counts, probes,
                                        # a probe run has its own grid of levels, which joint budgets are not for
                                        lambda k, t: decimate(k, t, with_joints=len(t) == len(ratios)), _reached,
                                        error_floor)
        run.floors = {jobs[k].mesh_index: int(floors[k]) for k in range(len(jobs)) if floors[k] > 1}
    for k in range(len(jobs)):  # the final results of the later passes, refitted and chosen (the same faces)
        if (refit_wanted or "joint_parents" in per_mesh[k]) and not results[k].stats.get("joint_choice"):
            results[k] = decimate(k, targets[k], refit=True)
    if seams:
        run.report += seam_set_notes(jobs, ignored, sorted(priced_names), hard_seams, crease_rule)

    charts: dict[int, np.ndarray] = {}
    for k, (mesh, result) in enumerate(zip(jobs, results)):
        if mesh.mesh_index not in charts:
            charts[mesh.mesh_index] = uv_charts(mesh, groups[k])
        geometries = [level_geometry(mesh, lv, charts[mesh.mesh_index], groups[k], attributes, layouts[k],
                                     fit_uvs=fit_uvs) for lv in result.levels]
        lods = MeshLods(mesh=mesh, result=result, geometries=geometries, targets=[int(t) for t in targets[k]],
                        runs=int(runs[k]), kept_joints=kept_joint_names(asset, mesh, result),
                        skin_joints=asset.skeletons[mesh.skin_index].bone_count if mesh.is_skinned else 0)
        run.meshes.append(lods)
        run.report += [f"{mesh.name}: {line}" for line in mesh.report + result.report + joint_notes(asset, mesh, result)]
        stalls = [i for i, s in enumerate(lods.stalled) if s]
        if stalls:
            i = stalls[0]
            run.report.append(f"{mesh.name}: no legal collapse left at {lods.reached[i]} triangles "
                              f"(level {i}: target {lods.targets[i]})")
    for i, (total, budget) in enumerate(zip(run.triangle_counts(), totals)):
        # A collapse removes two triangles (one at a border): a level can land one or two off.
        if abs(total - budget) <= max(0.02 * budget, 2):
            continue
        if total > budget and any(m.targets[i] <= run.floors.get(m.mesh.mesh_index, 0) for m in run.meshes):
            run.stopped_short.append(i)  # held by the floors: one note for all such levels, below
            continue
        why = "the meshes could not remove more" if total > budget else "the last collapses removed more than asked"
        run.report.append(f"level {i}: {total} triangles for a budget of {budget} "
                          f"({100 * (total - budget) / budget:+.1f} %): {why}")
    note = floor_note(run, totals, error_floor or 0.0)
    if note:
        run.report.append(note)
    return run

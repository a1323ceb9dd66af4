"""The option objects of the Python API: four small groups with the names of the command line's options.

    skinlod.Sampling(poses="anim:16+random:8")                      # which example poses (--poses)
    skinlod.Seams(hard_seams=True, normals="smooth")                  # seams, attributes, normals
    skinlod.Skinning(max_influences=8, max_joints=[40, 20])           # influences, joints, importance
    skinlod.Limits(max_error=0.5, error_floor=5.0, max_memory="8G")   # bounds of the run

Each field is the option of ``skinlod lod`` with ``_`` for ``-`` (``--no-relax-seams`` is
``Seams(no_relax_seams=True)``) and takes what the option takes, as Python values. Every value is
checked when the object is made: a wrong type or value raises :class:`skinlod.ArgumentError` naming the
field and what it takes. :func:`pipeline_keywords` maps the groups onto the keywords of
:func:`skinlod.pipeline.simplify_asset`, for :func:`skinlod.lod`, the command line and the batch alike.
"""
from __future__ import annotations

import difflib
import functools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from os import PathLike
from typing import Any, TypeVar, dataclass_transform

from skinlod.batch import settings as known
from skinlod.errors import ArgumentError, InputError
from skinlod.limits import DEFAULT_MAX_MEMORY, parse_size

__all__ = ["Sampling", "Seams", "Skinning", "Limits", "option_group", "pipeline_keywords", "joint_keywords",
           "from_settings", "unknown_keyword", "option_class", "NORMALS"]

NORMALS = ("auto", "smooth", "copy")  # "recompute" is accepted as the old spelling of "smooth"
JOINT_REMOVALS = ("solve", "reparent")


Cls = TypeVar("Cls")


# The option groups' fields, by group name (filled in below, once the classes exist): an unknown keyword
# that is a group's field says which group takes it.
GROUP_FIELDS: dict[str, tuple[str, str]] = {}


def unknown_keyword(where: str, name: str, known_names: Sequence[str]) -> ArgumentError:
    """The error for a keyword ``where`` does not take, with the nearest known name, or the option group
    it belongs to (``max_influences`` -> ``skinning=skinlod.Skinning(max_influences=...)``)."""
    if name in GROUP_FIELDS and name not in known_names:
        group, keyword = GROUP_FIELDS[name]
        if keyword in known_names:
            return ArgumentError(f"{where} got an unknown keyword {name!r}: it is an option of skinlod.{group}, "
                                 f"give it as {keyword}=skinlod.{group}({name}=...)")
    close = difflib.get_close_matches(name, list(known_names), n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return ArgumentError(f"{where} got an unknown keyword {name!r}{hint}; it takes: {', '.join(known_names)}")


@dataclass_transform(field_specifiers=(field,))
def option_class(cls: type[Cls]) -> type[Cls]:
    """A frozen dataclass whose constructor names an unknown keyword with an :class:`ArgumentError`
    (and the nearest field), instead of Python's TypeError."""
    made: Any = dataclass(frozen=True)(cls)
    names = [f.name for f in fields(made)]
    init: Callable[..., None] = made.__init__

    @functools.wraps(init)
    def checked_init(self: Any, *args: Any, **kwargs: Any) -> None:
        for key in kwargs:
            if key not in names:
                raise unknown_keyword(f"skinlod.{made.__name__}()", key, names)
        if len(args) > len(names):
            raise ArgumentError(f"skinlod.{made.__name__}() takes at most {len(names)} values, got {len(args)}")
        init(self, *args, **kwargs)

    made.__init__ = checked_init
    result: type[Cls] = made
    return result


def _known(group: str, name: str, value: Any) -> Any:
    """``value`` checked as the batch settings (the same rules as the command line) check it."""
    try:
        return known.check(name, value)
    except ValueError as exc:
        raise ArgumentError(f"{group}.{name}: {exc}") from None


def _flag(group: str, name: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ArgumentError(f"{group}.{name} must be True or False, got {value!r}")
    return value


def _names(group: str, name: str, value: Any, what: str) -> tuple[str, ...] | None:
    if value is None:
        return None
    if isinstance(value, str) or not isinstance(value, Sequence) or not value \
            or not all(isinstance(v, str) and v for v in value):
        raise ArgumentError(f"{group}.{name} must be a non-empty list of {what} (strings), got {value!r}")
    return tuple(value)


def _table(group: str, name: str, value: Any) -> dict[str, float] | None:
    if value is not None and not isinstance(value, Mapping):
        raise ArgumentError(f"{group}.{name} must be a dict of name -> number, got {value!r}")
    checked: dict[str, float] | None = _known(group, name, None if value is None else dict(value))
    return checked


@option_class
class Sampling:
    """Pose sampling: the example poses whose deformed surfaces the collapse cost sums over.

    ``poses`` is a pose spec, as ``--poses`` takes it: ``"anim:16"`` (16 frames uniform over all clips;
    ``"anim:16:Walk"`` one clip), ``"distinct:16"``, ``"random:16:45[:SEED]"``, ``"rest"``, or a union
    such as ``"anim:16+random:8"``. ``"auto"`` (default): ``anim:16``, or ``random:16:45`` for a file
    without animation."""

    poses: str = "auto"

    def __post_init__(self) -> None:
        _known("Sampling", "poses", self.poses)


@option_class
class Seams:
    """Seams, attributes and normals: what the levels keep of the surface's texture and shading.

    Attributes
    ----------
    normals
        ``"auto"`` (flat-shaded meshes stay faceted, the input's hard edges are kept), ``"smooth"``
        (recomputed everywhere; ``"recompute"`` is the old spelling) or ``"copy"``.
    attributes
        ``"auto"``, ``"solved"``, ``"interpolate"`` or ``"copy"`` (``--attributes``).
    attribute_weight
        ``{"TEXCOORD_0": w, "COLOR_0": w, "MORPH": w}`` (``--attribute-weight``).
    ignore_seams, hard_seams
        Drop every seam, or make UV and colour seams walls (default: priced in the cost).
    hard_creases
        Make the input's hard normal edges walls (default: priced in the cost, hard where they stay).
    keep_seams
        TEXCOORD_n sets that count as seams even where no texture reads them.
    crease_angle
        Also keep normal edges sharper than this many degrees.
    free_borders, no_relax_seams
        Let open borders erode; stop where the seam rules stall instead of relaxing them.
    importance_color
        A painted mask ``"COLOR_0:r=10"`` scaling the cost (``--importance-color``).
    """

    normals: str = "auto"
    attributes: str = "auto"
    attribute_weight: Mapping[str, float] | None = None
    ignore_seams: bool = False
    hard_seams: bool = False
    hard_creases: bool = False
    keep_seams: Sequence[str] | None = None
    crease_angle: float | None = None
    free_borders: bool = False
    no_relax_seams: bool = False
    importance_color: str | None = None

    def __post_init__(self) -> None:
        group = "Seams"
        if self.normals not in (*NORMALS, "recompute"):
            raise ArgumentError(f"Seams.normals must be one of {', '.join(map(repr, NORMALS))}, got {self.normals!r}")
        object.__setattr__(self, "normals", "smooth" if self.normals == "recompute" else self.normals)
        _known(group, "attributes", self.attributes)
        object.__setattr__(self, "attribute_weight", _table(group, "attribute_weight", self.attribute_weight))
        for name in ("ignore_seams", "hard_seams", "hard_creases", "free_borders", "no_relax_seams"):
            _flag(group, name, getattr(self, name))
        keep = _names(group, "keep_seams", self.keep_seams, "TEXCOORD_n names")
        object.__setattr__(self, "keep_seams", None if keep is None else tuple(_known(group, "keep_seams", list(keep))))
        if self.crease_angle is not None and (isinstance(self.crease_angle, bool)
                                              or not isinstance(self.crease_angle, (int, float))):
            raise ArgumentError(f"Seams.crease_angle must be a number of degrees in [0, 180] or None, "
                                f"got {self.crease_angle!r}")
        _known(group, "crease_angle", self.crease_angle)
        _known(group, "importance_color", self.importance_color)
        if self.ignore_seams and (self.attributes == "solved" or any((self.attribute_weight or {}).values())):
            raise ArgumentError("Seams: attributes='solved' and attribute_weight need the seams (drop ignore_seams)")
        if self.ignore_seams and (self.hard_seams or self.hard_creases or self.keep_seams):
            raise ArgumentError("Seams: hard_seams, hard_creases and keep_seams say how to keep seams, ignore_seams "
                                "drops them (choose one)")


def _joint_budgets(value: Any) -> tuple[int | float, ...] | None:
    if value is None:
        return None
    items = [value] if isinstance(value, (int, float)) else value
    if isinstance(items, str) or not isinstance(items, Sequence) or not items:
        raise ArgumentError(f"Skinning.max_joints must be a joint count, a fraction in (0, 1] or a list of them "
                            f"(one per level), got {value!r}")
    for item in items:
        ok = (not isinstance(item, bool)) and (
            (isinstance(item, int) and item >= 1)
            or (isinstance(item, float) and math.isfinite(item) and 0.0 < item <= 1.0))
        if not ok:
            raise ArgumentError(f"Skinning.max_joints: a joint budget is a count >= 1 or a fraction in (0, 1], "
                                f"got {item!r}")
    return tuple(items)


def _removals(value: Any) -> tuple[tuple[int, str], ...] | None:
    """'[LOD:]PATTERN' strings (as --remove-joints takes them) or (lod, pattern) pairs, LOD >= 1."""
    if value is None:
        return None
    if isinstance(value, str) or not isinstance(value, Sequence) or not value:
        raise ArgumentError(f"Skinning.remove_joints must be a list of '[LOD:]PATTERN' strings or (lod, pattern) "
                            f"pairs, got {value!r}")
    out = []
    for item in value:
        if isinstance(item, str):
            head, sep, rest = item.partition(":")
            item = (int(head), rest) if sep and head.isdigit() else (1, item)
        if not (isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], int)
                and not isinstance(item[0], bool) and item[0] >= 1 and isinstance(item[1], str) and item[1]):
            raise ArgumentError(f"Skinning.remove_joints: expected '[LOD:]PATTERN' or (lod, pattern) with lod >= 1, "
                                f"got {item!r}")
        out.append((item[0], item[1]))
    return tuple(out)


@option_class
class Skinning:
    """Influences and joints: the skin of every level, and where it spends its triangles.

    Attributes
    ----------
    max_influences
        At most this many bones per vertex on every level, 1..16 (None lifts the cap).
    importance
        ``{"head": 4}`` scales the cost around these joints and their children.
    lock_joints
        Vertices weighted mostly to these joints (or their children) never move.
    max_joints
        Joints kept in LOD1, LOD2, ... (counts or fractions such as 0.5; one value: every level).
    remove_joints
        ``["*Finger*", "2:*Twist*"]``: joints gone from LOD (default 1) on, with those below them.
    keep_joints
        Joints never removed, with their ancestors.
    joint_removal
        ``"solve"`` (weights re-solved over the remaining joints) or ``"reparent"``.
    refit
        Refit each level's rest positions and weights to the original over the example poses after
        the collapses, the same triangles (default); False keeps the levels as the collapses leave them.
    """

    max_influences: int | None = 4
    importance: Mapping[str, float] | None = None
    lock_joints: Sequence[str] | None = None
    max_joints: Sequence[int | float] | int | float | None = None
    remove_joints: Sequence[str | tuple[int, str]] | None = None
    keep_joints: Sequence[str] | None = None
    joint_removal: str = "solve"
    refit: bool = True

    def __post_init__(self) -> None:
        group = "Skinning"
        _flag(group, "refit", self.refit)
        cap = self.max_influences
        if cap is not None and (isinstance(cap, bool) or not isinstance(cap, int) or not 1 <= cap <= 16):
            raise ArgumentError(f"Skinning.max_influences must be an integer from 1 to 16 or None (no cap), "
                                f"got {cap!r}")
        object.__setattr__(self, "importance", _table(group, "importance", self.importance))
        object.__setattr__(self, "lock_joints", _names(group, "lock_joints", self.lock_joints, "joint names"))
        object.__setattr__(self, "max_joints", _joint_budgets(self.max_joints))
        object.__setattr__(self, "remove_joints", _removals(self.remove_joints))
        object.__setattr__(self, "keep_joints", _names(group, "keep_joints", self.keep_joints, "joint names or globs"))
        if self.joint_removal not in JOINT_REMOVALS:
            raise ArgumentError(f"Skinning.joint_removal must be one of {', '.join(JOINT_REMOVALS)}, "
                                f"got {self.joint_removal!r}")
        if self.keep_joints and self.max_joints is None and not self.remove_joints:
            raise ArgumentError("Skinning.keep_joints protects joints from the removals of max_joints or "
                                "remove_joints; give one of those")


@option_class
class Limits:
    """Bounds of the run.

    Attributes
    ----------
    max_error
        Stop a level early (more triangles) where it would be more than this % of the bounding-box
        diagonal off the original (None: the ratios decide).
    error_floor
        In files of several meshes, none past a rest-pose Hausdorff distance of this % of its own
        diagonal (default 10; None lifts the floor).
    max_memory
        Refuse a decimation estimated to need more bytes than this (an int, or ``"8G"``; None: no limit).
    strict
        Refuse an input with spec violations skinlod cannot repair.
    allow_path
        Folders besides the input's own that its buffer and image URIs may name.
    """

    max_error: float | None = None
    error_floor: float | None = 10.0
    max_memory: int | str | None = DEFAULT_MAX_MEMORY
    strict: bool = False
    allow_path: Sequence[str | PathLike[str]] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        group = "Limits"
        for name in ("max_error", "error_floor"):
            value = getattr(self, name)
            if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))):
                raise ArgumentError(f"Limits.{name} must be a percentage > 0 or None, got {value!r}")
            _known(group, name, value)
        memory = self.max_memory
        if isinstance(memory, str):
            try:
                memory = parse_size(memory)
            except InputError as exc:
                raise ArgumentError(f"Limits.max_memory: {exc}") from None
        if memory is not None and (isinstance(memory, bool) or not isinstance(memory, int) or memory < 1):
            raise ArgumentError(f"Limits.max_memory must be a number of bytes >= 1, a size such as '8G', or None, "
                                f"got {self.max_memory!r}")
        object.__setattr__(self, "max_memory", memory)
        _flag(group, "strict", self.strict)
        paths = self.allow_path
        if isinstance(paths, (str, PathLike)) or not isinstance(paths, Sequence) \
                or not all(isinstance(p, (str, PathLike)) for p in paths):
            raise ArgumentError(f"Limits.allow_path must be a list of folders, got {paths!r}")
        object.__setattr__(self, "allow_path", tuple(paths))


Group = TypeVar("Group", Sampling, Seams, Skinning, Limits)
GROUP_FIELDS.update({f.name: (kind.__name__, keyword) for kind, keyword in
                     ((Sampling, "sampling"), (Seams, "seams"), (Skinning, "skinning"), (Limits, "limits"))
                     for f in fields(kind)})


def option_group(argument: str, value: Group | Mapping[str, Any] | None, kind: type[Group]) -> Group:
    """``value`` as a ``kind``: the object itself, a dict of its fields, or None (the defaults)."""
    if value is None:
        return kind()
    if isinstance(value, kind):
        return value
    if isinstance(value, Mapping):
        names = [f.name for f in fields(kind)]
        for key in value:
            if key not in names:
                raise unknown_keyword(f"{argument}=skinlod.{kind.__name__}", str(key), names)
        return kind(**value)
    raise ArgumentError(f"{argument} must be a skinlod.{kind.__name__} (or a dict of its fields), "
                        f"got {type(value).__name__} {value!r}")


def joint_keywords(skinning: Skinning, n_levels: int, first_lod: int) -> dict[str, Any]:
    """simplify_asset's joint keywords for ``n_levels`` levels, the first of which is LOD ``first_lod``
    (0 when the chain starts with LOD0, which keeps every joint)."""
    simplified = [i for i in range(n_levels) if not (i == 0 and first_lod == 0)]
    budgets: list[int | float | None] | None = None
    max_joints = skinning.max_joints
    if max_joints is not None:
        values = list(max_joints) if isinstance(max_joints, Sequence) else [max_joints]
        if len(values) not in (1, len(simplified)):
            raise ArgumentError(f"max_joints needs one value or one per level ({len(simplified)}), got {len(values)}")
        values = values * len(simplified) if len(values) == 1 else values
        budgets = [None] * n_levels
        for i, value in zip(simplified, values):
            budgets[i] = value
    removals = []
    for item in skinning.remove_joints or ():
        lod, pattern = (1, item) if isinstance(item, str) else item  # checked: (lod, pattern) pairs
        if lod - first_lod >= n_levels:
            raise ArgumentError(f"remove_joints {lod}:{pattern}: there is no LOD{lod}")
        removals.append((lod - first_lod, pattern))
    return {"joint_budgets": budgets, "remove_joints": removals or None,
            "keep_joints": None if skinning.keep_joints is None else list(skinning.keep_joints),
            "joint_removal": skinning.joint_removal}


def pipeline_keywords(sampling: Sampling, seams: Seams, skinning: Skinning, limits: Limits, *, method: str,
                      skinned_only: bool, n_levels: int, first_lod: int) -> dict[str, Any]:
    """The keywords of :func:`skinlod.pipeline.simplify_asset` (besides the levels and ``progress``)."""
    return dict(poses=sampling.poses, method=method, max_influences=skinning.max_influences,
                skinned_only=skinned_only, seams=not seams.ignore_seams, normal_crease_deg=seams.crease_angle,
                importance=None if skinning.importance is None else dict(skinning.importance),
                lock_joints=None if skinning.lock_joints is None else list(skinning.lock_joints),
                keep_borders=not seams.free_borders, relax_seams=not seams.no_relax_seams,
                attributes=seams.attributes,
                attribute_weights=None if seams.attribute_weight is None else dict(seams.attribute_weight),
                importance_color=seams.importance_color, hard_seams=seams.hard_seams,
                hard_creases=seams.hard_creases,
                keep_seams=None if seams.keep_seams is None else list(seams.keep_seams), normals=seams.normals,
                error_floor=None if limits.error_floor is None else limits.error_floor / 100.0,
                max_memory=limits.max_memory, refit=None if skinning.refit else False,
                **joint_keywords(skinning, n_levels, first_lod))


def from_settings(settings: Mapping[str, Any]) -> tuple[Sampling, Seams, Skinning, Limits]:
    """The four groups from a flat mapping of option names (the command line's namespace, a batch
    asset's settings); names it lacks take their defaults, names of no group are ignored."""
    def group(kind: type[Group]) -> Group:
        return kind(**{f.name: settings[f.name] for f in fields(kind) if f.name in settings})
    return group(Sampling), group(Seams), group(Skinning), group(Limits)

"""The settings of one asset's LOD run: names, checks, defaults, the hash that makes runs incremental.

The names are those of ``skinlod lod``'s options with ``_`` for ``-`` (``max_influences``,
``ignore_seams``...), so a TOML config reads like the command line. Each check takes the value as
TOML or argparse gives it and returns it normalised, or raises ValueError saying what was expected.
"""
from __future__ import annotations

import hashlib
import json
import math
from typing import Any, Callable

from skinlod.api import METHODS
from skinlod.errors import InputError
from skinlod.pipeline import ATTRIBUTE_COST_WEIGHTS, parse_color_mask
from skinlod.poses import pose_spec_terms

NAMINGS = ("plain", "unity", "unreal", "godot")
LAYOUTS = ("files", "single")
DEFAULT_RATIOS = [0.5, 0.25, 0.1, 0.05]


def _decreasing(values: list, what: str) -> list:
    if any(b >= a for a, b in zip(values, values[1:])):
        raise ValueError(f"{what} must decrease from LOD1 to the last level, got {values}")
    return values


def _list(value: Any, what: str) -> list:
    if isinstance(value, str):
        value = [v.strip() for v in value.split(",")]
    if not isinstance(value, list) or not value:
        raise ValueError(f"expected a non-empty list of {what}, got {value!r}")
    return value


def _float(value: Any, what: str) -> float:
    """A finite number from TOML (int/float) or the command line (text)."""
    try:
        number = float(value) if isinstance(value, str) else value
    except ValueError:
        number = None
    if isinstance(number, bool) or not isinstance(number, (int, float)) or not math.isfinite(number):
        raise ValueError(f"expected {what}, got {value!r}")
    return float(number)


def check_ratios(value: Any) -> list[float]:
    items = [_float(v, "a ratio in (0, 1]") for v in _list(value, "ratios")]
    if not all(0.0 < v <= 1.0 for v in items):
        raise ValueError(f"a ratio must be in (0, 1], got {value!r}")
    return _decreasing(items, "ratios")


def check_targets(value: Any) -> list[int]:
    items = []
    for v in _list(value, "triangle counts"):
        number = _float(v, "a whole number of triangles >= 1")
        if number != int(number) or number < 1:
            raise ValueError(f"a target must be a whole number of triangles >= 1, got {v!r}")
        items.append(int(number))
    return _decreasing(items, "targets")


def check_coverage(value: Any) -> list[float]:
    items = [_float(v, "a screen coverage in (0, 1]") for v in _list(value, "screen coverages")]
    if not all(0.0 < v <= 1.0 for v in items):
        raise ValueError(f"a screen coverage must be in (0, 1], got {value!r}")
    return _decreasing(items, "screen coverages")


def _choice(options) -> Callable[[Any], str]:
    def check(value: Any) -> str:
        if value not in options:
            raise ValueError(f"expected one of {', '.join(options)}, got {value!r}")
        return value
    return check


def _flag(value: Any) -> bool:
    if not isinstance(value, bool):
        raise ValueError(f"expected true or false, got {value!r}")
    return value


def _uv_sets(value: Any) -> list[str] | None:
    if value is None:
        return None
    if isinstance(value, str):
        value = [v.strip() for v in value.split(",") if v.strip()]
    if not isinstance(value, list) or not value or not all(
            isinstance(v, str) and v.startswith("TEXCOORD_") and v[len("TEXCOORD_"):].isdigit() for v in value):
        raise ValueError(f"expected a list of TEXCOORD_n names, got {value!r}")
    return list(value)


def _error_floor(value: Any) -> float | None:
    """Percent of a mesh's own diagonal, or None (TOML: "none") for no floor."""
    if value is None or (isinstance(value, str) and value.strip().lower() == "none"):
        return None
    number = _float(value, "a percentage > 0, or none")
    if not number > 0:
        raise ValueError(f"expected a percentage > 0, or none, got {value!r}")
    return number


def _max_error(value: Any) -> float | None:
    if value is None:
        return None
    number = _float(value, "a percentage of the diagonal > 0")
    if not number > 0:
        raise ValueError(f"expected a percentage of the diagonal > 0, got {value!r}")
    return number


def _influences(value: Any) -> int | None:
    if value in (None, "none", "uncapped"):
        return None
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 16:
        raise ValueError(f"expected 1..16 or 'none', got {value!r}")
    return value


def _poses(value: Any) -> str:
    if not isinstance(value, str):
        raise ValueError(f"expected a pose spec such as 'anim:16', got {value!r}")
    if value != "auto":
        try:
            pose_spec_terms(value)
        except InputError as exc:
            raise ValueError(str(exc)) from None
    return value


def _crease(value: Any) -> float | None:
    if value is None:
        return None
    number = _float(value, "an angle in degrees in [0, 180]")
    if not 0.0 <= number <= 180.0:
        raise ValueError(f"expected an angle in degrees in [0, 180], got {value!r}")
    return number


def _named_numbers(ok: Callable[[str, float], bool], what: str) -> Callable[[Any], dict | None]:
    def check(value: Any) -> dict | None:
        if value is None:
            return None
        if not isinstance(value, dict) or not value:
            raise ValueError(f"expected a table of {what}, got {value!r}")
        out = {}
        for name, number in value.items():
            if isinstance(number, bool) or not isinstance(number, (int, float)) or not math.isfinite(number) \
                    or not ok(name, float(number)):
                raise ValueError(f"expected {what}, got {name} = {number!r}")
            out[str(name)] = float(number)
        return out
    return check


def _color_mask(value: Any) -> str | None:
    if value is None:
        return None
    if not isinstance(value, str):
        raise ValueError(f"expected a mask such as 'COLOR_0:r=10', got {value!r}")
    try:
        parse_color_mask(value)
    except InputError as exc:
        raise ValueError(str(exc)) from None
    return value


def _names(value: Any) -> list[str] | None:
    if value is None:
        return None
    if isinstance(value, str):
        value = [v for v in value.split(",") if v]
    if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
        raise ValueError(f"expected a list of joint names, got {value!r}")
    return list(value)


# name -> (check, default). Every setting that changes an output is here, and so in the hash.
SETTINGS: dict[str, tuple[Callable[[Any], Any], Any]] = {
    "ratios": (check_ratios, DEFAULT_RATIOS),
    "targets": (lambda v: None if v is None else check_targets(v), None),
    "max_error": (_max_error, None),
    "layout": (_choice(LAYOUTS), "files"),
    "naming": (_choice(NAMINGS), "plain"),
    "screen_coverage": (lambda v: None if v is None else check_coverage(v), None),
    "poses": (_poses, "auto"),
    "method": (_choice(tuple(METHODS)), "skinlod"),
    "max_influences": (_influences, 4),
    "weights_type": (_choice(("float", "u8", "u16")), "float"),
    "normals": (lambda v: "smooth" if _choice(("auto", "smooth", "recompute", "copy"))(v) == "recompute" else v,
                "auto"),  # recompute: the old spelling of smooth
    "ignore_seams": (_flag, False),
    "hard_seams": (_flag, False),
    "hard_creases": (_flag, False),
    "keep_seams": (_uv_sets, None),
    "error_floor": (_error_floor, 10.0),
    "strict": (_flag, False),
    "crease_angle": (_crease, None),
    "free_borders": (_flag, False),
    "attributes": (_choice(("auto", "solved", "interpolate", "copy")), "auto"),
    "attribute_weight": (_named_numbers(lambda n, w: n in ATTRIBUTE_COST_WEIGHTS and w >= 0,
                                        f"ATTR = W with ATTR one of {', '.join(ATTRIBUTE_COST_WEIGHTS)}, W >= 0"),
                         None),
    "no_relax_seams": (_flag, False),
    "refit": (_flag, True),
    "importance": (_named_numbers(lambda _, f: f > 0, "JOINT = FACTOR with FACTOR > 0"), None),
    "importance_color": (_color_mask, None),
    "lock_joints": (_names, None),
    "skinned_only": (_flag, False),
    "no_lod_animations": (_flag, False),
    "evaluate": (_flag, False),
    "validate": (_flag, False),
}


def defaults() -> dict[str, Any]:
    return {name: default for name, (_, default) in SETTINGS.items()}


def apply(settings: dict[str, Any], changes: dict[str, Any]) -> dict[str, Any]:
    """``settings`` with ``changes`` (already checked) laid over; ``ratios`` and ``targets`` exclude each
    other, so a scope that sets one drops the other."""
    out = dict(settings)
    out.update(changes)
    if "targets" in changes and changes["targets"] is not None:
        out["ratios"] = None
    elif "ratios" in changes and changes["ratios"] is not None:
        out["targets"] = None
    return out


def check(name: str, value: Any) -> Any:
    """The checked value of setting ``name``; ValueError for an unknown name or a bad value."""
    if name not in SETTINGS:
        raise ValueError(f"unknown setting (known: {', '.join(SETTINGS)})")
    return SETTINGS[name][0](value)


def consistent(settings: dict[str, Any]) -> str | None:
    """Why a combination of settings cannot run, or None."""
    if settings["ignore_seams"] and (settings["attributes"] == "solved"
                                     or any((settings["attribute_weight"] or {}).values())):
        return "attributes = 'solved' and attribute_weight need the seams (drop ignore_seams)"
    if settings["screen_coverage"] is not None:
        levels = len(settings["targets"] or settings["ratios"] or []) + 1
        if len(settings["screen_coverage"]) not in (levels - 1, levels):
            return (f"screen_coverage needs one value per level ({levels}, the last the cull threshold) "
                    f"or one per level from LOD0 to the next-to-last ({levels - 1}), got "
                    f"{len(settings['screen_coverage'])}")
    return None


# Settings that measure the outputs without changing them: not in the hash, so that adding them to an
# up-to-date asset measures its files instead of making them again.
CHECKS = ("evaluate", "validate")


def settings_hash(settings: dict[str, Any], version: str) -> str:
    """A short stable hash of the settings that make the outputs (all but :data:`CHECKS`) and skinlod's
    version (a new version reruns all)."""
    making = {k: v for k, v in settings.items() if k not in CHECKS}
    text = json.dumps({"skinlod": version, "settings": making}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]

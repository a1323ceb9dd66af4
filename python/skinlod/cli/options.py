"""Option types and shared option groups of the command line, and the parser class every command uses.

Each type parses one option's text or raises argparse's usage error (exit 2) naming what was expected;
:func:`add_simplify_options` is the option group that ``simplify``, ``lod`` and other commands that
decimate share.
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any, Callable

from skinlod.api import METHODS
from skinlod.batch import settings as known
from skinlod.errors import InputError
from skinlod.limits import DEFAULT_MAX_MEMORY, MAX_LEVELS, parse_size
from skinlod.pipeline import ATTRIBUTE_COST_WEIGHTS, parse_color_mask
from skinlod.poses import pose_spec_terms

from .output import one_line


def ratio_value(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not 0.0 < value <= 1.0:
        raise argparse.ArgumentTypeError(f"a ratio must be in (0, 1], got {text}")
    return value


def ratio_list(text: str) -> list[float]:
    items = text.split(",")
    if any(not t.strip() for t in items):
        raise argparse.ArgumentTypeError(f"an empty ratio in {text!r}")
    if len(items) > MAX_LEVELS:
        raise argparse.ArgumentTypeError(f"at most {MAX_LEVELS} levels, got {len(items)}")
    values = [ratio_value(t) for t in items]
    if any(b >= a for a, b in zip(values, values[1:])):
        raise argparse.ArgumentTypeError(f"ratios must decrease from LOD1 to the last level, got {text}")
    return values


def checked_by(check: Callable[[str], object], text: str) -> str:
    """``text`` if ``check`` accepts it; its InputError as argparse's usage error (exit 2) otherwise."""
    try:
        check(text)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def normals_mode(text: str) -> str:
    """--normals: 'recompute' is the old spelling of 'smooth' (the same normals)."""
    return "smooth" if text == "recompute" else text


def one_ratio(text: str) -> float:
    """simplify's --ratio / --ratios: one level, so one ratio."""
    if "," in text:
        raise argparse.ArgumentTypeError(f"simplify writes one level, so one ratio, got {text!r} "
                                         "('skinlod lod' writes a chain)")
    return ratio_value(text)


def one_target(text: str) -> int:
    """simplify's --target / --targets / --target-faces: one level, so one triangle count."""
    if "," in text:
        raise argparse.ArgumentTypeError(f"simplify writes one level, so one triangle count, got {text!r} "
                                         "('skinlod lod' writes a chain)")
    return positive_int(text)


def pose_spec(text: str) -> str:
    """The syntax of a pose spec ('auto' or terms); what depends on the file is checked on reading it."""

    return text if text == "auto" else checked_by(pose_spec_terms, text)


def color_mask(text: str) -> str:
    return checked_by(parse_color_mask, text)


def crease_angle(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 0.0 <= value <= 180.0:
        raise argparse.ArgumentTypeError(f"an angle in degrees in [0, 180], got {text!r}")
    return value


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {text}")
    return value


def influences(text: str) -> int | None:
    if text in ("none", "uncapped"):
        return None
    value = positive_int(text)
    if value > 16:
        raise argparse.ArgumentTypeError("at most 16 influences (or 'none' to lift the cap)")
    return value


def name_values(text: str, ok: Callable[[str, float], bool], expected: str) -> dict[str, float]:
    """``NAME=VALUE,...`` as a dict; argparse's error naming what was ``expected`` for a bad item."""
    out = {}
    for item in text.split(","):
        name, sep, value = item.partition("=")
        try:
            number = float(value)
        except ValueError:
            number = float("nan")
        if not sep or not name or not (math.isfinite(number) and ok(name, number)):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {item!r}")
        out[name] = number
    return out


def importance_option(text: str) -> dict[str, float]:
    return name_values(text, lambda _, factor: factor > 0, "JOINT=FACTOR with FACTOR > 0")


def attribute_weights(text: str) -> dict[str, float]:
    return name_values(text, lambda name, w: name in ATTRIBUTE_COST_WEIGHTS and w >= 0,
                        f"ATTR=W with ATTR one of {', '.join(ATTRIBUTE_COST_WEIGHTS)} and W >= 0")


def attribute_sets(text: str) -> list[str]:
    names = [x.strip() for x in text.split(",") if x.strip()]
    bad = [n for n in names if not (n.startswith("TEXCOORD_") and n[len("TEXCOORD_"):].isdigit())]
    if not names or bad:
        raise argparse.ArgumentTypeError(f"expected TEXCOORD_n names separated by commas, got {text!r}")
    return names


def error_floor(text: str) -> float | None:
    if text.strip().lower() == "none":
        return None
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a percentage > 0 or 'none', got {text!r}")
    return value


def memory_size(text: str) -> int:
    try:
        return parse_size(text)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_allow_path(p: argparse.ArgumentParser) -> None:
    p.add_argument("--allow-path", action="append", type=Path, default=[], metavar="DIR",
                   help="also read buffers and images that the file's URIs name inside DIR (repeatable); by "
                        "default only files inside the input's own folder are read")


def joint_budget_list(text: str) -> list[int | float]:
    """'60,30,15' (joints kept per level) or fractions of the skin's joints such as '0.5,0.25'."""
    out: list[int | float] = []
    for item in text.split(","):
        try:
            value: int | float = int(item)
        except ValueError:
            try:
                value = float(item)
            except ValueError:
                raise argparse.ArgumentTypeError(f"joint budgets must be counts or fractions, got {item!r}") from None
        if (isinstance(value, int) and value < 1) or (isinstance(value, float) and not 0.0 < value <= 1.0):
            raise argparse.ArgumentTypeError(f"a joint budget is a count >= 1 or a fraction in (0, 1], got {item!r}")
        out.append(value)
    return out


def joint_pattern(text: str) -> tuple[int, str]:
    """'[LOD:]PATTERN': joints matching PATTERN (name or glob) are gone from LOD (default 1) on."""
    head, sep, rest = text.partition(":")
    if sep and head.isdigit():
        if int(head) < 1 or not rest:
            raise argparse.ArgumentTypeError(f"expected [LOD:]PATTERN with LOD >= 1, got {text!r}")
        return int(head), rest
    return 1, text


def add_joint_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("bone LOD (fewer joints at coarser levels; each level gets its own skin)")
    g.add_argument("--max-joints", type=joint_budget_list, metavar="N1,N2,...",
                   help="joints kept in LOD1, LOD2, ... (counts, or fractions of the skin's joints such as 0.5; "
                        "one value applies to every level). Leaves go first, cheapest first: the increase of "
                        "the pose-summed error when the joint's vertices are re-solved without it")
    g.add_argument("--remove-joints", type=joint_pattern, nargs="+", metavar="[LOD:]PATTERN",
                   help="joints matching a name or glob (quote it: '*Finger*', '2:*Twist*') are removed from LOD "
                        "(default 1) on, with every joint below them")
    g.add_argument("--keep-joints", nargs="+", metavar="PATTERN",
                   help="joints never removed (attachments, IK targets), with their ancestors")
    g.add_argument("--joint-removal", choices=["solve", "reparent"], default="solve",
                   help="weights of a vertex that loses a joint: re-solved over the remaining joints against "
                        "the example poses (default), or the joint's weight given to its nearest kept ancestor "
                        "(reparent: what engines do)")


def add_simplify_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--max-influences", type=influences, default=4, metavar="N",
                   help="at most N bones per vertex on every level, 1..16 or 'none' (default 4)")
    p.add_argument("--poses", type=pose_spec, default="auto", metavar="SPEC",
                   help="example poses (see below; default auto)")
    p.add_argument("--method", choices=list(METHODS), default="skinlod",
                   help="skinlod (default: Landreneau & Schaefer), or a baseline for comparison")
    p.add_argument("--weights-type", choices=["float", "u8", "u16"], default="float",
                   help="storage of WEIGHTS_n: float, or normalized u8/u16 summing exactly to 1")
    p.add_argument("--normals", type=normals_mode, choices=["auto", "smooth", "copy"], default="auto",
                   help="auto (default): flat-shaded meshes stay faceted, the input's hard edges are kept, "
                        "other normals recomputed smooth; smooth: smooth normals recomputed everywhere, hard edges "
                        "only where --crease-angle says ('recompute' is its old spelling); copy: each corner's "
                        "source normal")
    p.add_argument("--ignore-seams", action="store_true",
                   help="let UV, colour, morph and material seams move (lower geometric error, textures may swim)")
    p.add_argument("--hard-seams", action="store_true",
                   help="UV and colour seams are walls, never crossed or moved (default: priced in the cost)")
    p.add_argument("--hard-creases", action="store_true",
                   help="the input's hard normal edges are walls, never crossed or moved (default: priced in the "
                        "cost; written normals stay hard where the input's are)")
    p.add_argument("--keep-seams", type=attribute_sets, metavar="TEXCOORD_0,...",
                   help="count these UV sets as seams even where no material's texture reads them")
    p.add_argument("--error-floor", type=error_floor, default=10.0, metavar="PCT",
                   help="in files of several meshes, none past a rest-pose Hausdorff distance of PCT %% of its "
                        "own bounding-box diagonal or with faces turned over (default 10; 'none' lifts the floor)")
    p.add_argument("--crease-angle", type=crease_angle, metavar="DEG",
                   help="also keep hard normal edges sharper than DEG degrees as seams")
    p.add_argument("--free-borders", action="store_true", help="let open borders (holes, part edges) erode")
    p.add_argument("--attributes", choices=["auto", "solved", "interpolate", "copy"], default="auto",
                   help="UVs, colours and morph deltas at each new corner. solved: UVs and colours in the "
                        "collapse cost, each corner's least-squares best value; interpolate: the original "
                        "surface's values at the corner, in its own chart; copy: one input vertex's values. "
                        "auto (default): solved, then the UVs fitted to where the original's texture lands "
                        "on the level (with the refit), or interpolate with --ignore-seams")
    p.add_argument("--attribute-weight", type=attribute_weights, metavar="ATTR=W,...",
                   help="weights of attribute error in the collapse cost: TEXCOORD_0, COLOR_0 (a shift of one "
                        "UV / colour unit weighs like moving the surface by W bounding-box diagonals; default "
                        "0.1 with solved attributes, 0 with interpolate/copy), MORPH (every morph target "
                        "counts like W more example poses; default 0) and NORMAL (the price of crossing a "
                        "crease, as TEXCOORD_0's; default 0.001 on creased meshes)")
    p.add_argument("--no-relax-seams", action="store_true",
                   help="stop at the face count where the seam rules stall instead of relaxing them")
    p.add_argument("--no-refit", dest="refit", action="store_false",
                   help="keep each level as the greedy collapses left it (default: every level's rest positions and "
                        "weights are refitted to the original over the example poses, connectivity fixed; vertices "
                        "on texture seams keep their positions)")
    p.add_argument("--importance", type=importance_option, metavar="JOINT=F,...",
                   help="scale the cost around these joints and their children, e.g. head=4,hand_L=2")
    p.add_argument("--importance-color", type=color_mask, metavar="ATTR[:CH][=F]",
                   help="scale the cost by a painted vertex colour: 1 + (F - 1) x the channel's value, e.g. "
                        "COLOR_0:r=10 (channel r/g/b/a, default r; F default 10)")
    p.add_argument("--lock-joints", type=lambda t: [x for x in t.split(",") if x], metavar="J1,J2",
                   help="never move vertices weighted mostly to these joints (or their children)")
    p.add_argument("--skinned-only", action="store_true",
                   help="simplify only the skinned meshes; rigid (unskinned) meshes are copied unchanged")
    p.add_argument("--timings-json", type=Path, metavar="PATH",
                   help="write the seconds of read / poses / decimate / write, the triangles of every level "
                        "and what each mesh reached, as JSON")
    add_allow_path(p)
    p.add_argument("--max-memory", type=memory_size, default=DEFAULT_MAX_MEMORY, metavar="SIZE",
                   help="refuse (exit 1, saying how much it would need) a decimation estimated to need more memory "
                        "than SIZE, e.g. 8G (default 16G: fits a 24 GB machine)")
    p.add_argument("--strict", action="store_true",
                   help="refuse an input with spec violations skinlod cannot repair (default: write it and warn; "
                        "what it can repair, such as stale min/max or non-unit quaternions, is always repaired "
                        "and reported)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar and no printed summary (files such as --report are still written)")
    p.add_argument("-v", "--verbose", action="store_true",
                   help="every note of the run (routine ones too) and what each mesh reached; by default one "
                        "line per mesh at most, one per level and a summary")
    add_joint_options(p)


class Parser(argparse.ArgumentParser):
    """One line on bad usage (exit 2) pointing to --help, not the whole usage block; no abbreviated
    options (``lod --ratio`` must not mean ``--ratios``). The subcommands' parsers are of this class too."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        self.exit(2, f"{one_line(f'{self.prog}: error: {message}')}\n(see '{self.prog} --help')\n")


def _typed(check: Callable[[Any], Any]) -> Callable[[str], Any]:
    def parse(text: str) -> Any:
        try:
            return check(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    return parse


def add_level_options(p: argparse.ArgumentParser) -> None:
    """--ratios | --targets, --max-error, --layout, --naming, --screen-coverage (lod and batch)."""
    budget = p.add_mutually_exclusive_group()
    budget.add_argument("--ratios", "--ratio", type=_typed(known.check_ratios), default=known.DEFAULT_RATIOS,
                        metavar="R1,R2,...", help="triangle ratios of LOD1, LOD2, ... (default 0.5,0.25,0.1,0.05)")
    budget.add_argument("--targets", "--target", type=_typed(known.check_targets), metavar="N1,N2,...",
                        help="triangles of the whole file at LOD1, LOD2, ..., e.g. 20000,5000,1500 (each level "
                             "lands within 2 %%; a target above the input keeps the input)")
    p.add_argument("--max-error", type=_typed(lambda t: known.check("max_error", t)), metavar="E",
                   help="stop a level early (more triangles) where it would be more than E %% of the bounding-box "
                        "diagonal off the original (RMS distance, worst example pose)")
    p.add_argument("--layout", choices=known.LAYOUTS, default="files",
                   help="one file per level (default), or one file where each mesh node lists its levels "
                        "<node>_LOD1, _LOD2, ... in the MSFT_lod extension (level 0 keeps the names)")
    p.add_argument("--naming", choices=known.NAMINGS, default="plain",
                   help="node and mesh names for an engine's importer: unity (_LOD0.._LODn on every level, "
                        "LOD Group), unreal (LOD0 keeps its names, _LOD1.. for the others), godot (_LOD0.._LODn "
                        "and visibility ranges in the node extras), plain (default); see the README")
    p.add_argument("--screen-coverage", type=_typed(known.check_coverage), metavar="C0,C1,...",
                   help="--layout single: MSFT_screencoverage, the screen height fraction below which each level "
                        "hands over to the next, finest first (default: the square root of each next level's "
                        "triangle ratio, halved; the last value culls)")

"""Bounds on the work one call may ask for, so that a hostile or mistaken input ends in one clear error
instead of hours of work or the machine's memory.

==========================  ===========================================================================
limit                       value (why)
==========================  ===========================================================================
``MAX_POSES``               4,096 poses in one pose set (example or test poses): the paper uses tens; 64
                            poses already cost 8x the time of stock QEM (README, speed).
``MAX_LEVELS``              64 levels of detail in one run (each level is a snapshot and an output file).
``MAX_SAMPLES``             1,000,000 surface samples per pose in ``evaluate`` (the default is 2,000).
``MAX_ACCESSOR_COUNT``      2**26 elements in one accessor (67 M; the largest data file has 1.3 M
                            indices); a bufferView-backed accessor is also bounded by its bytes.
``MAX_INPUT_BYTES``         4 GiB for a file (the GLB container cannot say more) or a resource it names.
``MAX_DATA_URI_BYTES``      1 GiB decoded from one ``data:`` URI.
``MAX_JSON_DEPTH``          128 nested JSON arrays / objects (glTF itself needs under 10; deeper documents
                            would exhaust the recursion of copying and writing them).
``DEFAULT_MAX_MEMORY``      16 GiB that the core may need (see :func:`core_memory_bytes`): what fits a
                            24 GB machine next to the Python process; ``--max-memory`` / ``max_memory=``.
==========================  ===========================================================================
"""
from __future__ import annotations

import re
from dataclasses import dataclass

from skinlod.errors import InputError, ResourceLimitError

MAX_POSES = 4096
MAX_LEVELS = 64
MAX_SAMPLES = 1_000_000
MAX_ACCESSOR_COUNT = 2**26
MAX_INPUT_BYTES = 4 * 2**30
MAX_DATA_URI_BYTES = 2**30
MAX_JSON_DEPTH = 128
DEFAULT_MAX_MEMORY = 16 * 2**30

# Bytes per input vertex and pose in the core: 10 doubles of pose quadric plus 3 of posed position
# (pose_quadrics.cc), and per vertex whatever does not grow with the poses (OpenMesh's mesh, the edge
# candidates, the influences, the Python copies). Fitted to bench/speed.py's peak memory: subdiv1 with
# 1 / 16 / 64 poses 130 / 213 / 470 MB (estimate 136 / 226 / 493 MB), subdiv2 16 poses 717 MB (estimate 794).
_BYTES_PER_VERTEX_POSE = 104
_BYTES_PER_VERTEX = 2432
# Per pose and bone: the (P,B,4,4) float64 matrices and the copies made while building them, and
# each of the core's fitters' bone-major copy (12 float64; one fitter per thread and one for joint
# budgets: four on this machine's two threads).
_BYTES_PER_POSE_BONE = 4 * 128 + 4 * 96


def core_memory_bytes(n_vertices: int, n_faces: int, n_poses: int, n_bones: int, attribute_channels: int = 0) -> int:
    """What one ``simplify`` run needs at its peak, estimated before anything is allocated: the pose
    quadrics and posed positions (vertices x poses), the pose matrices (poses x bones), per-vertex state
    and the attribute quadrics (faces x channels)."""
    per_vertex = _BYTES_PER_VERTEX + _BYTES_PER_VERTEX_POSE * n_poses
    attributes = 3 * n_faces * (attribute_channels + 1) * attribute_channels * 8 if attribute_channels else 0
    return int(n_vertices) * per_vertex + int(n_poses) * int(n_bones) * _BYTES_PER_POSE_BONE + attributes


@dataclass
class MemoryNeed:
    what: str    # e.g. "simplifying 214,050 vertices over 16 poses"
    bytes: int


def check_core_memory(vertices, faces, poses, attributes, limit: int | None) -> MemoryNeed:
    """The estimate of :func:`core_memory_bytes` for ``simplify``'s checked arrays (vertices (n,3), faces
    (m,3), poses (P,B,3,4), attributes (m,3,c) or None), before the core allocates anything;
    ResourceLimitError saying how much it would need when that exceeds ``limit`` bytes (None: no limit)."""
    if limit is not None and (isinstance(limit, bool) or not isinstance(limit, (int, float)) or not limit >= 1):
        raise InputError(f"max_memory must be a number of bytes >= 1 (or None), got {limit!r}")
    need = MemoryNeed(f"simplifying {len(vertices):,} vertices over {len(poses):,} poses",
                      core_memory_bytes(len(vertices), len(faces), poses.shape[0], poses.shape[1],
                                        0 if attributes is None else attributes.shape[2]))
    check_memory(need.bytes, limit, need.what)
    return need


def out_of_memory(need: MemoryNeed) -> ResourceLimitError:
    """The error for std::bad_alloc (MemoryError) in the core despite the estimate."""
    return ResourceLimitError(f"{need.what} ran out of memory (estimated need {format_bytes(need.bytes)}; free "
                              "memory or use fewer poses)")


def format_bytes(count: float) -> str:
    """``1.5 GB``-style size (powers of 1024, as memory limits are usually meant)."""
    for unit in ("bytes", "KB", "MB", "GB"):
        if count < 1024 or unit == "GB":
            return f"{count:.0f} {unit}" if unit == "bytes" else f"{count:.1f} {unit}"
        count /= 1024
    return f"{count:.1f} GB"


def check_memory(needed: int, limit: int | None, what: str) -> None:
    """ResourceLimitError saying how much ``what`` would need when that exceeds ``limit`` bytes (None: none)."""
    if limit is not None and needed > limit:
        raise ResourceLimitError(f"{what} would need about {format_bytes(needed)} of memory, more than the limit of "
                                 f"{format_bytes(limit)} (fewer poses or a coarser input, or raise --max-memory)")


def check_count(value: int, limit: int, what: str) -> None:
    """ResourceLimitError when ``value`` exceeds the documented ``limit`` for ``what``."""
    if value > limit:
        raise ResourceLimitError(f"{what}: {value} is more than the limit of {limit:,}")


_SIZE = re.compile(r"^\s*(\d+(?:\.\d+)?)\s*([KMGT]?)(?:i?B)?\s*$", re.IGNORECASE)


def parse_size(text: str) -> int:
    """``"16G"``, ``"512M"``, ``"2.5GB"`` or a number of bytes -> bytes (powers of 1024); InputError if not."""
    match = _SIZE.match(str(text))
    if not match:
        raise InputError(f"expected a size such as 16G or 512M, got {text!r}")
    scale = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}[match.group(2).upper()]
    value = int(float(match.group(1)) * scale)
    if value < 1:
        raise InputError(f"a memory limit must be positive, got {text!r}")
    return value

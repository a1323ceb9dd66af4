"""Example and held-out poses: sets of per-bone skinning matrices ``M_b = global(joint_b) @ inverse_bind_b``.

Sources: animation frames (uniform in time, or the most distinct ones), seeded random joint rotations,
the rest pose, raw arrays; ``held_out_split`` gives test poses that are not example poses,
``probe_frames`` clip frames apart from the uniform examples, and
``parse_pose_spec`` reads the CLI's ``anim:16+random:8`` syntax.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from skinlod.errors import InputError
from skinlod.limits import MAX_POSES, check_count
from skinlod.io.model import AnimationClip, Asset
from skinlod.io.posing import skin_matrices, skin_matrices_with_joint_rotations

# Weight of a clip that has a single key (zero duration) when spreading samples over clips: one frame.
SINGLE_KEY_WEIGHT_S = 1.0 / 30.0
DISTINCT_CANDIDATES_PER_POSE = 8
DISTINCT_MIN_CANDIDATES = 256
DISTINCT_MAX_CANDIDATES = 4096


@dataclass
class PoseSet:
    """P poses of a B-bone skeleton."""

    matrices: np.ndarray  # (P,B,4,4) float64 skinning matrices (last row 0 0 0 1)
    labels: list[str]     # P labels, e.g. "Walk@0.350s", "random#3", "rest"

    def __post_init__(self) -> None:
        self.matrices = np.asarray(self.matrices, dtype=np.float64)
        if self.matrices.ndim != 4 or self.matrices.shape[2:] != (4, 4):
            raise InputError(f"pose matrices must be (P,B,4,4), got {self.matrices.shape}")
        if len(self.labels) != len(self.matrices):
            raise InputError(f"{len(self.labels)} labels for {len(self.matrices)} poses")
        self.labels = list(self.labels)

    def __len__(self) -> int:
        return len(self.matrices)

    @property
    def bone_count(self) -> int:
        return int(self.matrices.shape[1])

    @property
    def affine(self) -> np.ndarray:
        """(P,B,3,4) view without the constant last row (what the C++ core takes)."""
        return self.matrices[:, :, :3, :]


# ---------------------------------------------------------------------------------------------- basic sets

def rest_pose(asset: Asset, skin_index: int) -> PoseSet:
    """The node transforms as stored (for a well-formed file, identity-like bind pose matrices)."""
    return PoseSet(skin_matrices(asset, skin_index, [(None, None)]), ["rest"])


def from_arrays(matrices: np.ndarray, labels: Sequence[str] | None = None) -> PoseSet:
    """Poses from (P,B,4,4) or (P,B,3,4) matrices (finite; affine rows added when absent)."""
    matrices = np.asarray(matrices, dtype=np.float64)
    if matrices.ndim != 4 or matrices.shape[2:] not in ((4, 4), (3, 4)):
        raise InputError(f"pose matrices must be (P,B,4,4) or (P,B,3,4), got {matrices.shape}")
    if not np.all(np.isfinite(matrices)):
        raise InputError("pose matrices contain NaN or infinite values")
    if matrices.shape[2] == 3:
        bottom = np.broadcast_to(np.array([0.0, 0.0, 0.0, 1.0]), matrices.shape[:2] + (1, 4))
        matrices = np.concatenate([matrices, bottom], axis=2)
    labels = list(labels) if labels is not None else [f"pose#{i}" for i in range(len(matrices))]
    return PoseSet(matrices, labels)


def union(*sets: PoseSet) -> PoseSet:
    """All poses of ``sets``, in order (same skeleton size required)."""
    if not sets:
        raise InputError("union of no pose sets")
    counts = {s.bone_count for s in sets}
    if len(counts) > 1:
        raise InputError(f"cannot join pose sets of different skeletons (bone counts {sorted(counts)})")
    return PoseSet(np.concatenate([s.matrices for s in sets]), [label for s in sets for label in s.labels])


def random_poses(asset: Asset, skin_index: int, count: int, max_angle_deg: float = 45.0, seed: int = 0) -> PoseSet:
    """``count`` poses rotating every joint by a seeded random rotation (uniform axis, angle uniform in
    [0, max_angle_deg]) applied in the joint's frame after its rest rotation."""
    _check_count(count)
    if not 0 <= max_angle_deg <= 180:
        raise InputError(f"max_angle_deg must be in [0, 180], got {max_angle_deg}")
    bones = asset.skeletons[_skin(asset, skin_index)].bone_count
    rng = np.random.default_rng(seed)
    axes = rng.normal(size=(count, bones, 3))
    axes /= np.maximum(np.linalg.norm(axes, axis=-1, keepdims=True), 1e-12)
    half = np.radians(rng.uniform(0.0, max_angle_deg, size=(count, bones))) / 2
    rotations = np.concatenate([axes * np.sin(half)[..., None], np.cos(half)[..., None]], axis=-1)
    matrices = skin_matrices_with_joint_rotations(asset, skin_index, rotations)
    return PoseSet(matrices, [f"random#{i}" for i in range(count)])


# ---------------------------------------------------------------------------------------------- animation

def _skin(asset: Asset, skin_index: int) -> int:
    if skin_index not in asset.skeletons:
        raise InputError(f"{asset.path.name}: skin {skin_index} is not used by a skinned mesh "
                         f"(skins: {sorted(asset.skeletons)})")
    return skin_index


def _check_count(count: int) -> None:
    if isinstance(count, (bool, np.bool_)) or not isinstance(count, (int, np.integer)) or count < 0:
        raise InputError(f"pose count must be a non-negative integer, got {count!r}")
    check_count(int(count), MAX_POSES, "pose count")


def _moving_clips(asset: Asset, skin_index: int, clips: Sequence[AnimationClip]) -> list[AnimationClip]:
    """The clips that move skin ``skin_index`` (a transform channel on a joint or one of its ancestors)."""
    skeleton_nodes = set(asset.node_graph.ancestors_closure(asset.skeletons[skin_index].joint_nodes).tolist())
    return [c for c in clips
            if any(ch.path != "weights" and ch.node in skeleton_nodes for ch in c.channels)]


def _clips(asset: Asset, skin_index: int, clips: Sequence[int | str] | None) -> list[AnimationClip]:
    chosen = [asset.animation(c) for c in clips] if clips is not None else list(asset.animations)
    moving = _moving_clips(asset, skin_index, chosen)
    if not moving:
        which = "the chosen clips do not move" if clips is not None and chosen else "no animation moves"
        raise InputError(f"{asset.path.name}: {which} skin {skin_index}; no animation frames to take "
                         "(use random poses)")
    return moving


def allocate(total: int, weights: np.ndarray, caps: np.ndarray | None = None) -> np.ndarray:
    """Split ``total`` into integer shares proportional to ``weights`` (largest remainder), each share
    at most ``caps`` (the excess goes to the uncapped); returns (len(weights),) int64."""
    weights = np.asarray(weights, dtype=np.float64)
    caps = np.full(len(weights), np.iinfo(np.int64).max) if caps is None else np.asarray(caps, dtype=np.int64)
    share = np.zeros(len(weights), dtype=np.int64)
    remaining = total
    open_ = caps > 0
    while remaining > 0 and open_.any():
        w = np.where(open_, weights, 0.0)
        if w.sum() <= 0:
            w = open_.astype(np.float64)
        exact = remaining * w / w.sum()
        add = np.floor(exact).astype(np.int64)
        leftover = remaining - add.sum()
        order = np.argsort(-(exact - add), kind="stable")
        add[order[:leftover]] += 1
        add = np.minimum(add, caps - share)
        share += add
        remaining -= int(add.sum())
        open_ = share < caps
        if add.sum() == 0:
            break
    return share


def _clip_weights(clips: list[AnimationClip]) -> np.ndarray:
    return np.array([max(c.duration, SINGLE_KEY_WEIGHT_S) for c in clips])


def _uniform_times(clips: list[AnimationClip], count: int) -> list[tuple[int, float]]:
    """(clip index, time) pairs: samples shared out by clip duration, at the centres of equal sub-intervals
    of each clip (so a looping clip does not get its first and last frame twice)."""
    caps = np.array([1 if c.duration <= 0 else np.iinfo(np.int64).max for c in clips])
    shares = allocate(count, _clip_weights(clips), caps)
    if shares.sum() < count:  # every clip is a single key: repeat rather than return fewer poses
        shares = allocate(count, np.ones(len(clips)))
    out = []
    for clip, n in zip(clips, shares):
        for i in range(int(n)):
            out.append((clip.index, clip.start + (i + 0.5) / n * clip.duration if clip.duration > 0 else clip.start))
    return out


def _label(asset: Asset, clip_index: int, t: float) -> str:
    return f"{asset.animations[clip_index].name}@{t:.3f}s"


def _frames(asset: Asset, skin_index: int, pairs: list[tuple[int, float]]) -> PoseSet:
    bones = asset.skeletons[skin_index].bone_count
    if not pairs:
        return PoseSet(np.zeros((0, bones, 4, 4)), [])
    return PoseSet(skin_matrices(asset, skin_index, pairs), [_label(asset, c, t) for c, t in pairs])


def pose_features(asset: Asset, skin_index: int, matrices: np.ndarray) -> np.ndarray:
    """(P, B*12) features whose Euclidean distance measures how differently poses move the skeleton:
    each bone's matrix applied to its rest joint position and to three points a quarter of the
    skeleton's size away along x, y, z (so rotations and translations are compared in length units)."""
    skeleton = asset.skeletons[skin_index]
    rest_joint = np.linalg.inv(skeleton.inverse_bind)[:, :3, 3]  # (B,3)
    extent = np.linalg.norm(rest_joint.max(axis=0) - rest_joint.min(axis=0))
    arm = 0.25 * extent if extent > 0 else 1.0
    points = rest_joint[:, None, :] + np.concatenate([np.zeros((1, 3)), arm * np.eye(3)])[None]  # (B,4,3)
    moved = np.einsum("pbij,bkj->pbki", matrices[:, :, :3, :3], points) + matrices[:, :, None, :3, 3]
    return moved.reshape(len(matrices), -1)


def farthest_point_order(features: np.ndarray, count: int) -> np.ndarray:
    """Indices of ``count`` rows of (C,D) ``features`` chosen greedily far from each other, starting
    from the row nearest the mean (a representative pose)."""
    count = min(count, len(features))
    if count == 0:
        return np.zeros(0, dtype=np.int64)
    chosen = [int(np.argmin(np.linalg.norm(features - features.mean(axis=0), axis=1)))]
    distance = np.linalg.norm(features - features[chosen[0]], axis=1)
    for _ in range(count - 1):
        nxt = int(np.argmax(distance))
        chosen.append(nxt)
        distance = np.minimum(distance, np.linalg.norm(features - features[nxt], axis=1))
    return np.asarray(chosen, dtype=np.int64)


def _distinct_times(asset: Asset, skin_index: int, clips: list[AnimationClip], count: int) -> list[tuple[int, float]]:
    candidates_count = int(np.clip(count * DISTINCT_CANDIDATES_PER_POSE, DISTINCT_MIN_CANDIDATES,
                                   DISTINCT_MAX_CANDIDATES))
    candidates = _uniform_times(clips, candidates_count)
    # Single-key clips appear once however many samples they were given.
    candidates = list(dict.fromkeys(candidates))
    matrices = skin_matrices(asset, skin_index, candidates)
    picked = farthest_point_order(pose_features(asset, skin_index, matrices), count)
    if len(picked) < count:  # fewer distinct candidates than asked: repeat the most distinct ones
        picked = np.resize(picked, count)
    return sorted(candidates[i] for i in picked)


def animation_frames(asset: Asset, skin_index: int, count: int, strategy: str = "uniform",
                     clips: Sequence[int | str] | None = None) -> PoseSet:
    """``count`` animation frames of skin ``skin_index``.

    ``strategy="uniform"``: spread in time over all clips together (shares proportional to clip
    durations, each share evenly over its clip). ``"distinct"``: the ``count`` most different frames
    (farthest-point selection over a dense uniform candidate sampling, see :func:`pose_features`).
    ``clips`` restricts to some clips (indices or names). Raises InputError when there is no animation.
    """
    _check_count(count)
    _skin(asset, skin_index)
    chosen = _clips(asset, skin_index, clips)
    if strategy == "uniform":
        pairs = _uniform_times(chosen, count)
    elif strategy == "distinct":
        pairs = _distinct_times(asset, skin_index, chosen, count) if count else []
    else:
        raise InputError(f"strategy must be 'uniform' or 'distinct', not {strategy!r}")
    return _frames(asset, skin_index, pairs)


def _times_between(clips: list[AnimationClip], examples: list[tuple[int, float]],
                   count: int) -> list[tuple[int, float]]:
    """``count`` (clip, time) pairs strictly inside the gaps between a clip's example times (between its
    ends and its example when it has fewer than two), shared out by clip duration, then by gap length:
    never equal to an example time."""
    clips = [c for c in clips if c.duration > 0]
    if not clips or count == 0:
        return []
    shares = allocate(count, np.array([c.duration for c in clips]))
    out = []
    for clip, n in zip(clips, shares):
        if n == 0:
            continue
        knots = np.unique([t for c, t in examples if c == clip.index])
        if len(knots) < 2:  # no two examples to lie between: use the clip's ends as well
            knots = np.unique([clip.start, clip.end, *knots])
        gaps = np.diff(knots)
        # Evenly spaced marks along the clip pick the gaps; each gap then holds its marks evenly inside.
        marks = (np.arange(n) + 0.5) / n * gaps.sum()
        per_gap = np.bincount(np.clip(np.searchsorted(np.cumsum(gaps), marks, side="right"), 0, len(gaps) - 1),
                              minlength=len(gaps))
        for a, length, k in zip(knots[:-1], gaps, per_gap):
            out.extend((clip.index, float(a + (r + 1) / (k + 1) * length)) for r in range(int(k)))
    return out


def held_out_split(asset: Asset, skin_index: int, n_examples: int, n_held_out: int, strategy: str = "uniform",
                   seed: int = 0, max_angle_deg: float = 45.0) -> tuple[PoseSet, PoseSet]:
    """(examples, held_out): animation frames, the held-out ones strictly between example times of the
    same clip (never coinciding). Files without animation get random poses: examples with ``seed``,
    held-out with ``seed + 1``."""
    _check_count(n_examples)
    _check_count(n_held_out)
    _skin(asset, skin_index)
    clips = _moving_clips(asset, skin_index, asset.animations)
    if not clips:
        return (random_poses(asset, skin_index, n_examples, max_angle_deg, seed),
                random_poses(asset, skin_index, n_held_out, max_angle_deg, seed + 1))
    if strategy not in ("uniform", "distinct"):
        raise InputError(f"strategy must be 'uniform' or 'distinct', not {strategy!r}")
    pairs = _example_pairs(asset, skin_index, n_examples, strategy, clips)
    examples = _frames(asset, skin_index, pairs)
    held = _times_between(clips, pairs, n_held_out)
    held_out = _frames(asset, skin_index, held)
    if len(held_out) < n_held_out:  # only single-key clips: top up with random poses
        extra = random_poses(asset, skin_index, n_held_out - len(held_out), max_angle_deg, seed + 1)
        held_out = union(held_out, extra) if len(held_out) else extra
    return examples, held_out


# Where probe_frames puts its frames, in steps after an anim:N frame: irrational, so that no frame of
# held_out_split (at rational fractions of the gaps between examples and clip ends) or of a uniform set
# coincides with one.
PROBE_OFFSET = (5 ** 0.5 - 1) / 4


def probe_frames(asset: Asset, skin_index: int, count: int, n_examples: int = 16) -> PoseSet | None:
    """Up to ``count`` animation frames that are not example poses, for checks that must not be fitted
    to: :data:`PROBE_OFFSET` of a step after the frames ``anim:<n_examples>`` takes (uniform over the
    moving clips), evenly picked among them; never on a frame of ``anim:<n_examples>`` nor on one of
    :func:`held_out_split`. None when no clip moves the skin."""
    _check_count(count)
    _check_count(n_examples)
    _skin(asset, skin_index)
    clips = [c for c in _moving_clips(asset, skin_index, asset.animations) if c.duration > 0]
    if not clips or count == 0 or n_examples == 0:
        return None
    examples = _uniform_times(clips, n_examples)
    per_clip = {c.index: sum(1 for k, _ in examples if k == c.index) for c in clips}
    duration = {c.index: c.duration for c in clips}
    after = [(k, t + PROBE_OFFSET * duration[k] / per_clip[k]) for k, t in examples]
    n = min(count, len(after))
    return _frames(asset, skin_index, [after[int((i + 0.5) * len(after) / n)] for i in range(n)])


def _example_pairs(asset: Asset, skin_index: int, count: int, strategy: str,
                   clips: list[AnimationClip]) -> list[tuple[int, float]]:
    if strategy == "uniform":
        return _uniform_times(clips, count)
    return _distinct_times(asset, skin_index, clips, count) if count else []


# ---------------------------------------------------------------------------------------------- CLI syntax

POSE_SPEC_HELP = ("pose spec: terms joined by '+': 'rest', 'anim:N[:CLIP]' (uniform frames), "
                  "'distinct:N[:CLIP]' (most different frames), 'random:N[:MAX_DEG[:SEED]]'")


def pose_spec_terms(spec: str) -> list[tuple]:
    """The terms of a pose spec, checked without an asset (syntax, counts >= 1, angles in [0, 180]):
    ``("rest",)``, ``("anim" | "distinct", count, clip or None)``, ``("random", count, max_deg, seed or None)``.
    InputError naming the bad term otherwise."""
    if not isinstance(spec, str) or not spec.strip():
        raise InputError(f"empty pose spec; {POSE_SPEC_HELP}")
    terms: list[tuple] = []
    for term in spec.split("+"):
        parts = [p.strip() for p in term.strip().split(":")]
        kind = parts[0].lower()
        try:
            if kind == "rest" and len(parts) == 1:
                terms.append(("rest",))
                continue
            if kind in ("anim", "distinct") and len(parts) in (2, 3) and all(parts):
                clip = (int(parts[2]) if parts[2].isdigit() else parts[2]) if len(parts) == 3 else None
                terms.append((kind, int(parts[1]), clip))
            elif kind == "random" and 2 <= len(parts) <= 4:
                angle = float(parts[2]) if len(parts) > 2 else 45.0
                if not 0.0 <= angle <= 180.0:
                    raise InputError(f"pose spec term {term!r}: MAX_DEG must be in [0, 180], got {parts[2]}")
                seed = int(parts[3]) if len(parts) > 3 else None
                if seed is not None and seed < 0:
                    raise InputError(f"pose spec term {term!r}: SEED must be a non-negative integer")
                terms.append(("random", int(parts[1]), angle, seed))
            else:
                raise ValueError
        except ValueError as exc:
            if isinstance(exc, InputError):
                raise
            raise InputError(f"cannot read pose spec term {term!r}; {POSE_SPEC_HELP}") from None
        if terms[-1][1] < 1:
            raise InputError(f"pose spec term {term!r}: the pose count N must be at least 1")
    check_count(sum(t[1] for t in terms if t[0] != "rest") + sum(t[0] == "rest" for t in terms), MAX_POSES,
                f"pose spec {spec[:60]!r}: poses in all")
    return terms


def parse_pose_spec(spec: str, asset: Asset, skin_index: int, seed: int = 0) -> PoseSet:
    """Poses from a spec such as ``"anim:16"``, ``"distinct:16"``, ``"random:32:45"``,
    ``"anim:16+random:8"``, ``"anim:8:Walk"`` or ``"rest"`` (see ``POSE_SPEC_HELP``). The i-th random
    term without its own seed uses ``seed + i``."""
    sets = []
    random_terms = 0
    for term in pose_spec_terms(spec):
        if term[0] == "rest":
            sets.append(rest_pose(asset, skin_index))
        elif term[0] in ("anim", "distinct"):
            strategy = "uniform" if term[0] == "anim" else "distinct"
            sets.append(animation_frames(asset, skin_index, term[1], strategy,
                                         None if term[2] is None else [term[2]]))
        else:
            _, count, angle, term_seed = term
            sets.append(random_poses(asset, skin_index, count, angle, seed + random_terms if term_seed is None
                                     else term_seed))
            random_terms += 1
    return union(*sets)

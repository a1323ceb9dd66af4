"""Reading glTF animations: samplers and channels into :class:`AnimationClip` data, checked.

Owns the checks a clip must pass before posing can sample it (targets, sampler indices, interpolation,
key times, output shapes, zero-length rotation keys). Sampling itself is :mod:`skinlod.io.posing`.
"""
from __future__ import annotations

import numpy as np

from skinlod.errors import InputError

from ._container import GltfSource
from .accessors import read_float
from .model import AnimationChannel, AnimationClip

_PATH_WIDTH = {"translation": 3, "rotation": 4, "scale": 3}


def read_animation(source: GltfSource, animation_index: int) -> AnimationClip:
    animation = source.gltf["animations"][animation_index]
    name = animation.get("name") or f"animation{animation_index}"
    samplers = animation.get("samplers", [])
    node_count = len(source.gltf.get("nodes", []))
    where = f"{source.path.name}: animation {animation_index} ({name!r})"
    channels: list[AnimationChannel] = []
    cache: dict[int, tuple[np.ndarray, np.ndarray, str]] = {}
    for channel_index, channel in enumerate(animation.get("channels", [])):
        target = channel.get("target") or {}
        node, path = target.get("node"), target.get("path")
        if node is None:
            continue  # targets defined by extensions (e.g. KHR_animation_pointer) do not move nodes here
        if not isinstance(node, int) or not 0 <= node < node_count:
            raise InputError(f"{where} channel {channel_index} targets node {node!r}, which does not exist")
        sampler_index = channel.get("sampler")
        if not isinstance(sampler_index, int) or not 0 <= sampler_index < len(samplers):
            raise InputError(f"{where} channel {channel_index} refers to sampler {sampler_index!r}, "
                             f"but the animation has {len(samplers)}")
        if sampler_index not in cache:
            sampler = samplers[sampler_index]
            what = f"animation {animation_index} ({name!r}) sampler {sampler_index}"
            interpolation = sampler.get("interpolation", "LINEAR")
            if interpolation not in ("LINEAR", "STEP", "CUBICSPLINE"):
                raise InputError(f"{where} sampler {sampler_index}: unknown interpolation {interpolation!r}")
            times = read_float(source, sampler.get("input"), f"{what} input")[:, 0]
            values = read_float(source, sampler.get("output"), f"{what} output")
            if times.size == 0 or not np.all(np.isfinite(times)) or np.any(np.diff(times) < 0):
                raise InputError(f"{where} sampler {sampler_index}: key times must be finite and increasing")
            if not np.all(np.isfinite(values)):
                raise InputError(f"{where} sampler {sampler_index}: output contains NaN or infinite values")
            cache[sampler_index] = (times, values, interpolation)
        times, values, interpolation = cache[sampler_index]
        keys = len(times) * (3 if interpolation == "CUBICSPLINE" else 1)
        if path in _PATH_WIDTH:
            if values.shape != (keys, _PATH_WIDTH[path]):
                raise InputError(f"{where} channel {channel_index}: {path} output has shape {values.shape}, "
                                 f"expected ({keys}, {_PATH_WIDTH[path]})")
            shaped = values
        elif path == "weights":
            if values.size % keys:
                raise InputError(f"{where} channel {channel_index}: weights output size {values.size} is not a "
                                 f"multiple of {keys} keys")
            shaped = values.reshape(keys, -1)
        else:
            continue  # unknown path (extension): nothing to pose
        if path == "rotation":
            keys = shaped.reshape(len(times), 3, 4)[:, 1] if interpolation == "CUBICSPLINE" else shaped
            if np.any(np.linalg.norm(keys, axis=1) < 1e-12):
                raise InputError(f"{where} channel {channel_index}: a rotation key is a zero-length quaternion")
        if interpolation == "CUBICSPLINE":
            shaped = shaped.reshape(len(times), 3, -1)
        channels.append(AnimationChannel(node=node, path=path, interpolation=interpolation, times=times,
                                         values=shaped))
    start = min((c.times[0] for c in channels), default=0.0)
    end = max((c.times[-1] for c in channels), default=0.0)
    key_count = max((len(c.times) for c in channels), default=0)
    return AnimationClip(index=animation_index, name=name, start=float(start), end=float(end),
                         key_count=key_count, channels=channels)

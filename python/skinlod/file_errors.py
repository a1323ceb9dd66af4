"""Held-out error of whole files: every mesh of the original, skinned or rigid, against each level.

    from skinlod.file_errors import evaluate_files
    table = evaluate_files("Fox.glb", ["Fox_LOD1.glb", "Fox_LOD2.glb"])   # or one MSFT_lod file
    table["files"][0]["meshes"]     # per mesh and level: RMS / max per test pose, worst pose
    table["files"][0]["levels"]     # per level, the whole file: all meshes together

Skinned meshes are posed by their skin in each test pose. Rigid (unskinned) parts are posed with the
joint that carries them (:func:`skinlod.io.posing.rigid_pose_matrices`), so a rigid part is measured
where it is drawn, and the whole-file rows compare the assembled character. A mesh's percentages are
of that original mesh's rest bounding-box diagonal; whole-file rows are of the file's (all meshes).
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from skinlod.errors import InputError
from skinlod.evaluate import DEFAULT_SAMPLES, pose_errors, skin, surface_distance
from skinlod.io import Asset, SkinnedMesh, posing, read_gltf
from skinlod.io.lod_scene import local_matrix
from skinlod.poses import PoseSet, held_out_split, parse_pose_spec, random_poses

PERCENT_OF = ("each original mesh's rest bounding-box diagonal (whole-file rows: the file's, over all its "
              "meshes)")
_LEVEL_SUFFIX = re.compile(r"_LOD(\d+)$")


@dataclass
class PosedMesh:
    """A mesh with the bone matrices that pose it in every test pose and at rest."""

    mesh: SkinnedMesh
    kind: str                 # "skinned" or "rigid"
    poses: np.ndarray         # (P,B,4,4)
    rest: np.ndarray          # (B,4,4)
    labels: list[str]

    @property
    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(vertices, faces, joints, weights) that ``poses`` deform: a rigid part is one bone."""
        return _arrays(self.mesh, self.kind)


def test_poses(asset: Asset, skin_index: int, spec: str) -> tuple[PoseSet, str]:
    """(held-out poses, what they are) for a skin: frames between the simplifier's default example
    frames, or random poses with a seed the simplifier never uses by default; or ``spec``."""
    if spec != "auto":
        return parse_pose_spec(spec, asset, skin_index), f"pose spec {spec!r}"
    if asset.animations:
        return (held_out_split(asset, skin_index, 16, 32)[1],
                "32 held-out animation frames (between the 16 example frames the simplifier uses)")
    return random_poses(asset, skin_index, 32, max_angle_deg=45.0, seed=1000), \
        "32 random joint rotations up to 45 degrees (seed 1000, never an example pose)"


def posed_meshes(asset: Asset, spec: str) -> tuple[list[PosedMesh], dict[int, str]]:
    """Every skinned and rigid mesh of ``asset`` with its test poses; and a description per skin."""
    sets: dict[int, tuple[PoseSet, str]] = {k: test_poses(asset, k, spec) for k in sorted(asset.skeletons)}
    out = []
    for mesh in asset.meshes:
        pose_set = sets[mesh.skin_index][0]
        out.append(PosedMesh(mesh, "skinned", pose_set.matrices, posing.bone_matrices(asset, mesh.skin_index),
                             list(pose_set.labels)))
    for mesh in asset.rigid_meshes:
        if not len(mesh.faces):
            continue
        node = int(mesh.node_indices[0])
        rest = posing.rest_world_matrices(asset, [node])
        carrier = posing.attached_joint(asset, node)
        if carrier is None:  # a static part: its rest place is where it is in every pose
            out.append(PosedMesh(mesh, "rigid", rest[None], rest, ["rest"]))
            continue
        pose_set = sets[carrier[0]][0]
        matrices = posing.rigid_pose_matrices(asset, node, pose_set.matrices, *carrier)
        out.append(PosedMesh(mesh, "rigid", matrices[:, None], rest, list(pose_set.labels)))
    return out, {k: v[1] for k, v in sets.items()}


def _level_of(name: str, original_name: str) -> int | None:
    """0 for the original's name, i for ``<name>_LOD<i>`` (an MSFT_lod level), else None."""
    if name == original_name:
        return 0
    match = _LEVEL_SUFFIX.search(name or "")
    return int(match.group(1)) if match and name[:match.start()] == original_name else None


def _bound_to_one_joint(mesh: SkinnedMesh) -> bool:
    """A rigid part's level written skinned to its joint (--layout single, io.lod_scene): one bone, weight 1."""
    return mesh.is_skinned and len(np.unique(mesh.joints[:, 0])) == 1 and bool(np.all(mesh.weights[:, 0] == 1.0))


def _candidates(simplified: Asset, original: PosedMesh) -> list[tuple[int, SkinnedMesh]]:
    pool = simplified.meshes if original.kind == "skinned" else \
        simplified.rigid_meshes + [m for m in simplified.meshes if _bound_to_one_joint(m)]
    found = [(level, m) for m in pool if (level := _level_of(m.name, original.mesh.name)) is not None]
    if not found and len(pool) == 1 and original.kind == "skinned":
        found = [(0, pool[0])]  # one mesh on each side: a renamed mesh is still that mesh
    return sorted(found, key=lambda item: item[0])


def _arrays(mesh: SkinnedMesh, kind: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    if kind == "skinned":
        return mesh.vertices, mesh.faces, mesh.joints, mesh.weights
    n = len(mesh.vertices)
    return mesh.vertices, mesh.faces, np.zeros((n, 1), dtype=np.int64), np.ones((n, 1))


def _as_skinned(original: PosedMesh, original_asset: Asset, simplified: Asset, other: SkinnedMesh, path) -> tuple:
    """(vertices, faces, joints, weights) of ``other`` in the bone order of ``original``'s poses."""
    if original.kind == "rigid" and other.is_skinned:  # back from the joint's bind space to the part's own
        inverse_bind = simplified.skeletons[other.skin_index].inverse_bind[int(other.joints[0, 0])]
        matrix = np.linalg.inv(local_matrix(simplified.gltf["nodes"][original.mesh.node_indices[0]])) @ inverse_bind
        n = len(other.vertices)
        return other.vertices @ matrix[:3, :3].T + matrix[:3, 3], other.faces, np.zeros((n, 1), dtype=np.int64), \
            np.ones((n, 1))
    if original.kind == "rigid":
        return _arrays(other, "rigid")
    names = original_asset.skeletons[original.mesh.skin_index].joint_names
    theirs = simplified.skeletons[other.skin_index].joint_names
    if sorted(theirs) != sorted(names):
        raise InputError(f"{path}: mesh '{other.name}' is skinned to a different skeleton than "
                         f"'{original.mesh.name}' ({len(theirs)} vs {len(names)} joints, or other joint names)")
    index = {n: i for i, n in enumerate(names)}
    remap = np.array([index[n] for n in theirs], dtype=np.int64)
    return other.vertices, other.faces, remap[other.joints], other.weights


def evaluate_files(original_path, simplified_paths, *, poses: str = "auto", samples_per_pose: int = DEFAULT_SAMPLES,
                   seed: int = 0, allowed_roots=()) -> dict:
    """Surface error of each simplified file against the original, per mesh, level and pose.

    Each simplified file must be rigged to the original's skeleton (the same joint names, in any
    order); its meshes are matched to the original's by name (``<name>`` is level 0 of an LOD file,
    ``<name>_LOD<i>`` its level i), rigid meshes to rigid meshes. Returns a JSON-ready dict: per file and
    mesh the per-pose RMS and Hausdorff distances and the worst pose, and per level of each file the
    whole file's error, all in percent (see :data:`PERCENT_OF`); and ``read_files``, every file read (the
    inputs and their resources: what a plot must not overwrite). ``allowed_roots``: see ``read_gltf``.
    """
    if isinstance(simplified_paths, (str, Path)):
        simplified_paths = [simplified_paths]
    original = read_gltf(original_path, allowed_roots=allowed_roots)
    meshes, descriptions = posed_meshes(original, poses)
    table: dict[str, Any] = {
        "original": str(original_path), "poses": poses, "percent_of": PERCENT_OF,
        "pose_sets": {int(k): v for k, v in descriptions.items()},
        "pose_labels": {int(k): list(test_poses(original, k, poses)[0].labels) for k in sorted(original.skeletons)},
        "files": [], "read_files": [str(p) for p in (original.path, *original.source.resources)],
    }
    for path in simplified_paths:
        simplified = read_gltf(path, allowed_roots=allowed_roots)
        table["read_files"] += [str(p) for p in (simplified.path, *simplified.source.resources)]
        entry: dict[str, Any] = {"file": str(path), "meshes": []}
        levels: dict[int, dict[int, tuple]] = {}  # level -> original mesh position -> arrays
        for k, posed in enumerate(meshes):
            for level, other in _candidates(simplified, posed):
                arrays = _as_skinned(posed, original, simplified, other, path)
                levels.setdefault(level, {})[k] = arrays
                errors = pose_errors(posed.arrays, arrays, posed.poses, samples_per_pose=samples_per_pose, seed=seed,
                                     rest_pose=posed.rest)
                worst = int(np.argmax(errors.rms))
                entry["meshes"].append({
                    "name": other.name, "original": posed.mesh.name, "kind": posed.kind, "level": level,
                    "original_faces": int(len(posed.mesh.faces)), "simplified_faces": int(len(other.faces)),
                    "rms_percent": [float(x) for x in errors.rms], "max_percent": [float(x) for x in errors.max],
                    "mean_rms_percent": float(errors.mean_rms), "mean_max_percent": float(errors.mean_max),
                    "worst_pose": posed.labels[worst], "worst_rms_percent": float(errors.rms[worst]),
                    "diagonal": float(errors.diagonal),
                })
        if not entry["meshes"]:
            raise InputError(f"{path}: no mesh matches one of {original_path} "
                             f"({', '.join(m.mesh.name for m in meshes)})")
        if len(meshes) == 1:  # the file is its one mesh: its rows are the whole file's
            entry["levels"] = [{"level": m["level"], "triangles": m["simplified_faces"],
                                **{k: m[k] for k in ("mean_rms_percent", "worst_rms_percent", "mean_max_percent",
                                                     "worst_pose", "rms_percent", "max_percent", "diagonal")},
                                "worst_max_percent": max(m["max_percent"])} for m in entry["meshes"]]
        else:
            entry["levels"] = [_whole_file(meshes, levels, level, samples_per_pose, seed) for level in sorted(levels)]
        table["files"].append(entry)
    return table


def _whole_file(meshes: list[PosedMesh], levels: dict[int, dict[int, tuple]], level: int, samples: int,
                seed: int) -> dict:
    """The file's error at one level: every original mesh posed together against the level's meshes
    (a mesh the level does not list counts with its level-0 copy: an unchanged part)."""
    chosen = {**levels.get(0, {}), **levels[level]}
    row: dict[str, Any] = {"level": level, "triangles": int(sum(len(a[1]) for a in chosen.values()))}
    labels = {tuple(m.labels) for m in meshes if len(m.labels) > 1}
    if len(chosen) < len(meshes) or len(labels) > 1:
        row["note"] = ("not every original mesh has a counterpart" if len(chosen) < len(meshes)
                       else "the skins' test poses differ")
        return row
    pose_labels = list(labels.pop()) if labels else ["rest"]
    count = len(pose_labels)
    originals, levels_posed = [], []
    for k, m in enumerate(meshes):
        arrays = m.arrays
        poses = m.poses if len(m.poses) == count else np.repeat(m.poses[:1], count, axis=0)
        originals.append((skin(arrays[0], arrays[2], arrays[3], poses), arrays[1]))
        other = chosen[k]
        levels_posed.append((skin(other[0], other[2], other[3], poses), other[1]))
        rest = skin(arrays[0], arrays[2], arrays[3], m.rest[None])[0][np.unique(arrays[1])]
        originals[-1] += (rest,)
    rest_points = np.concatenate([o[2] for o in originals])
    diagonal = float(np.linalg.norm(rest_points.max(axis=0) - rest_points.min(axis=0)))
    rms, worst = [], []
    for p in range(count):
        a = _soup([(o[0][p], o[1]) for o in originals])
        b = _soup([(x[0][p], x[1]) for x in levels_posed])
        d = surface_distance(a, b, samples, rng=seed)
        rms.append(100.0 * d["rms"] / diagonal)
        worst.append(100.0 * d["max"] / diagonal)
    at = int(np.argmax(rms))
    row.update({"mean_rms_percent": float(np.mean(rms)), "worst_rms_percent": float(rms[at]),
                "mean_max_percent": float(np.mean(worst)), "worst_max_percent": float(np.max(worst)),
                "worst_pose": pose_labels[at], "rms_percent": rms, "max_percent": worst, "diagonal": diagonal})
    return row


def _soup(parts: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """One (vertices, faces) mesh of several, faces offset into the joined vertices."""
    offsets = np.cumsum([0] + [len(v) for v, _ in parts[:-1]])
    return (np.concatenate([v for v, _ in parts]),
            np.concatenate([np.asarray(f, dtype=np.int64) + o for (_, f), o in zip(parts, offsets)]))

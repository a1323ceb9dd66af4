"""Skinned LODs of Blender objects, in three steps (imports ``bpy``):

1. :meth:`LodJob.read` (main thread): the object, its armature and actions as a skinlod Asset;
2. :meth:`LodJob.simplify` (no ``bpy``, may run in a worker thread): the command line's pipeline,
   :func:`skinlod.pipeline.simplify_asset`, and the held-out error of every level;
3. :meth:`LodJob.write` (main thread): ``<object>_LOD1..n`` objects in a collection.

:func:`generate_lods` runs the three in a row (scripts, tests, the FBX command line); the add-on's
modal operator runs step 2 in a thread so that Blender shows its progress.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import bpy
import numpy as np

from skinlod.errors import InputError
from skinlod.evaluate import pose_errors
from skinlod.io import Asset, MeshGeometry
from skinlod.pipeline import LodRun, joint_importance, simplify_asset
from skinlod.poses import held_out_split, random_poses

from .asset import BlenderMesh, LodSettings, armature_asset, skinned_mesh, vertex_group_importance
from .scene import check_armature_modifier, lod_collection, armature_modifier, read_armature, read_mesh, write_lod

Progress = Callable[[str, int, int], None]
# Held-out poses and surface samples per pose of the error shown after a run: an estimate within 15 %
# (up to 9 % off on Male_Adult_08's finest level) of 32 poses x 10,000 samples (tests/test_blender_addon.py) at a fifth of the time (16 x 5,000 took
# longer than the simplification itself on Male_Adult_08: 4.6 s against 1.7 s, bench/blender.py).
HELD_OUT_POSES = 8
HELD_OUT_SAMPLES = 4000


def unity_name(base: str, level: int) -> str:
    """``<base>_LOD<level>``: the suffix Unity's model importer groups into an LOD Group."""
    return f"{base}_LOD{level}"


@dataclass
class LodJob:
    """One armature-deformed mesh object on its way to an LOD chain."""

    object_name: str
    armature_name: str
    settings: LodSettings
    data: BlenderMesh
    asset: Asset
    bone_names: list[str]
    report: list[str] = field(default_factory=list)
    run: LodRun | None = None
    errors: list[float] = field(default_factory=list)  # held-out mean RMS, % of the rest diagonal, per level
    seconds: dict[str, float] = field(default_factory=dict)
    lod_names: list[str] = field(default_factory=list)

    @classmethod
    def read(cls, obj, settings: LodSettings, scene, progress: Progress | None = None) -> "LodJob":
        t0 = time.perf_counter()
        modifier = armature_modifier(obj)
        if modifier is None:
            raise InputError(f"object {obj.name!r} is not deformed by an armature (no Armature modifier)")
        report = [f"{obj.name}: {note}" for note in check_armature_modifier(obj)]
        armature = modifier.object
        skeleton = read_armature(armature, obj, scene, progress=progress)
        data = read_mesh(obj, skeleton.bone_names)
        mesh = skinned_mesh(data, len(skeleton.bone_names))
        asset = armature_asset(mesh, skeleton, obj.name, data.material_texcoords)
        job = cls(object_name=obj.name, armature_name=armature.name, settings=settings, data=data, asset=asset,
                  bone_names=asset.skeletons[0].joint_names, report=report)
        job.seconds["read"] = time.perf_counter() - t0
        return job

    def simplify(self, progress: Progress | None = None, evaluate: bool = True) -> LodRun:
        """The pipeline on the asset (no ``bpy``: safe in a worker thread), then the held-out errors."""
        s = self.settings
        mesh = self.asset.meshes[0]
        options = {}
        importance = np.ones(len(mesh.vertices))
        if s.importance:
            importance *= joint_importance(self.asset, mesh, s.importance)
        if s.importance_group:
            importance *= vertex_group_importance(self.data, mesh, s.importance_group, s.importance_group_factor)
        if s.importance or s.importance_group:
            options["vertex_importance"] = importance
        t0 = time.perf_counter()
        self.run = simplify_asset(self.asset, list(s.levels), poses=s.pose_spec(bool(self.asset.animations)),
                                  method=s.method, max_influences=s.max_influences, seams=s.seams,
                                  normal_crease_deg=s.crease_angle if s.seams else None, progress=progress,
                                  **options)
        self.seconds["simplify"] = time.perf_counter() - t0
        self.report += self.run.report
        if evaluate:
            t0 = time.perf_counter()
            self.errors = held_out_errors(self.asset, self.run.meshes[0].geometries)
            self.seconds["evaluate"] = time.perf_counter() - t0
        return self.run

    def write(self, scene, collection_name: str | None = None, naming: Callable[[str, int], str] = unity_name
              ) -> list:
        """The LOD objects (level i + 1 of the run is ``naming(object, i + 1)``), in a collection
        ``<object>_LODs`` by default."""
        if self.run is None:
            raise RuntimeError("LodJob.write before LodJob.simplify")
        t0 = time.perf_counter()
        source = bpy.data.objects[self.object_name]
        armature = bpy.data.objects[self.armature_name]
        collection = lod_collection(scene, collection_name or f"{self.object_name}_LODs")
        lods = self.run.meshes[0]
        objects = []
        for i, geometry in enumerate(lods.geometries):
            name = naming(self.object_name, i + 1)
            stale = bpy.data.objects.get(name)
            if stale is not None:  # a previous run's level: replaced, not renamed to .001
                old_mesh = stale.data
                bpy.data.objects.remove(stale)
                if old_mesh is not None and old_mesh.users == 0:
                    bpy.data.meshes.remove(old_mesh)
            objects.append(write_lod(source, armature, self.data, self.asset.meshes[0], geometry, name, collection,
                                     self.bone_names, self.settings.normals, self.settings.crease_angle))
            objects[-1]["skinlod_level"] = i + 1
            if self.errors:
                objects[-1]["skinlod_error_percent"] = float(self.errors[i])
        self.lod_names = [o.name for o in objects]
        self.seconds["write"] = time.perf_counter() - t0
        return objects

    @property
    def triangles(self) -> list[int]:
        return [len(g.faces) for g in self.run.meshes[0].geometries] if self.run else []

    @property
    def targets(self) -> list[int]:
        return list(self.run.meshes[0].targets) if self.run else []


def held_out_poses(asset: Asset, count: int = HELD_OUT_POSES) -> np.ndarray:
    """(P,B,4,4) poses the simplifier did not use: frames between the default example frames, or random
    poses with a seed the simplifier never takes by default (as ``skinlod evaluate`` does)."""
    if asset.animations:
        return held_out_split(asset, 0, 16, count)[1].matrices
    return random_poses(asset, 0, count, max_angle_deg=45.0, seed=1000).matrices


def held_out_errors(asset: Asset, geometries: Sequence[MeshGeometry], count: int = HELD_OUT_POSES,
                    samples: int = HELD_OUT_SAMPLES) -> list[float]:
    """Mean over held-out poses of each level's RMS distance to the original, % of its rest diagonal."""
    poses = held_out_poses(asset, count)
    mesh = asset.meshes[0]
    return [float(pose_errors(mesh, (g.vertices, g.faces, g.joints, g.weights), poses,
                              samples_per_pose=samples).mean_rms) for g in geometries]


def generate_lods(objects: Sequence, settings: LodSettings, scene, progress: Progress | None = None,
                  naming: Callable[[str, int], str] = unity_name, evaluate: bool = True) -> list[LodJob]:
    """LOD chains of every armature-deformed mesh object of ``objects`` (each its own budget)."""
    jobs = [LodJob.read(obj, settings, scene, progress) for obj in objects]
    if not jobs:
        raise InputError("no armature-deformed mesh object selected")
    for job in jobs:
        job.simplify(progress, evaluate=evaluate)
        job.write(scene, naming=naming)
    return jobs

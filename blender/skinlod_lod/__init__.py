"""skinlod in Blender: select armature-deformed meshes, then Object > Generate Skinned LODs (or the
sidebar's skinlod tab). Each selected object gets ``<object>_LOD1..n`` in a collection ``<object>_LODs``,
bound to the same armature; the panel lists the triangles and held-out error of every level.

The work is skinlod's own pipeline on Blender's data (numpy arrays through foreach_get, no file on
disk): per-pose quadrics over the armature's actions and/or random poses, new rest positions and
new skin weights, at most N influences per vertex.
"""
from __future__ import annotations

import threading

import bpy
from bpy.props import BoolProperty, CollectionProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty, \
    StringProperty

from skinlod.blender.asset import LodSettings, parse_importance, parse_levels
from skinlod.blender.lods import LodJob
from skinlod.blender.scene import deformed_meshes
from skinlod.errors import InputError, SkinlodError

# Seconds between the modal operator's looks at the worker thread.
POLL_SECONDS = 0.1


class SKINLOD_PG_level(bpy.types.PropertyGroup):
    """One level of the last run, for the panel."""

    object_name: StringProperty()
    level: IntProperty()
    triangles: IntProperty()
    target: IntProperty()
    error: FloatProperty(description="held-out RMS distance to the original, % of its rest bounding-box diagonal")


class SKINLOD_PG_settings(bpy.types.PropertyGroup):
    target_mode: EnumProperty(name="Levels", items=[
        ("RATIOS", "Ratios", "each level keeps this fraction of the triangles"),
        ("TRIANGLES", "Triangles", "each level keeps about this many triangles")], default="RATIOS")
    ratios: StringProperty(name="Ratios", default="0.5,0.25,0.1",
                           description="triangle ratios of LOD1, LOD2, ..., decreasing, in (0, 1]")
    triangles: StringProperty(name="Triangles", default="2000,1000,500",
                              description="triangle targets of LOD1, LOD2, ..., decreasing")
    max_influences: IntProperty(name="Max influences", default=4, min=1, max=16,
                                description="at most this many bones per vertex on every level")
    poses: EnumProperty(name="Example poses", items=[
        ("ACTIONS", "Actions", "16 frames spread over the armature's actions (random poses without actions)"),
        ("RANDOM", "Random", "16 seeded random poses, every bone turned up to 45 degrees"),
        ("BOTH", "Both", "16 action frames and 8 random poses: for motion the actions do not show")],
        default="ACTIONS")
    importance_bones: StringProperty(name="Bone importance", default="",
                                     description="BONE=FACTOR,...: spend more triangles around these bones "
                                                 "and their children, e.g. head=4,hand.L=2")
    importance_group: StringProperty(name="Importance group", default="",
                                     description="a vertex group painted where detail matters")
    importance_group_factor: FloatProperty(name="Factor", default=4.0, min=0.01, max=100.0,
                                           description="importance where the group's weight is 1")
    keep_seams: BoolProperty(name="Keep UV seams", default=True,
                             description="UV, colour, shape-key and material seams stay (textures do not swim)")
    use_crease: BoolProperty(name="Keep hard edges", default=False,
                             description="also keep normal edges sharper than the angle as seams")
    crease_angle: FloatProperty(name="Angle", default=30.0, min=0.0, max=180.0)
    normals: EnumProperty(name="Normals", items=[
        ("RECOMPUTE", "Recompute", "smooth shading from the new surface, the source's hard edges kept"),
        ("COPY", "Copy", "each corner takes its source corner's normal (custom normals)")], default="RECOMPUTE")
    results: CollectionProperty(type=SKINLOD_PG_level)
    status: StringProperty(default="")

    def lod_settings(self) -> LodSettings:
        levels = parse_levels(self.ratios if self.target_mode == "RATIOS" else self.triangles,
                              triangles=self.target_mode == "TRIANGLES")
        return LodSettings(levels=levels, max_influences=self.max_influences, poses=self.poses,
                           importance=parse_importance(self.importance_bones),
                           importance_group=self.importance_group.strip() or None,
                           importance_group_factor=self.importance_group_factor, seams=self.keep_seams,
                           crease_angle=self.crease_angle if self.use_crease else None,
                           normals=self.normals.lower())


def _record(settings: SKINLOD_PG_settings, jobs: list[LodJob]) -> list[str]:
    settings.results.clear()
    lines = []
    for job in jobs:
        for i, (count, target) in enumerate(zip(job.triangles, job.targets)):
            row = settings.results.add()
            row.object_name, row.level, row.triangles, row.target = job.object_name, i + 1, count, target
            row.error = job.errors[i] if job.errors else -1.0
        errors = ", ".join(f"{e:.3f} %" for e in job.errors)
        lines.append(f"{job.object_name}: {'/'.join(map(str, job.triangles))} triangles, held-out error {errors}")
    return lines


class OBJECT_OT_skinlod_generate(bpy.types.Operator):
    """Make an LOD chain of every selected armature-deformed mesh, bound to the same armature"""

    bl_idname = "object.skinlod_generate_lods"
    bl_label = "Generate Skinned LODs"
    bl_options = {"REGISTER", "UNDO"}

    _thread = None
    _timer = None

    @classmethod
    def poll(cls, context):
        return context.mode == "OBJECT" and bool(deformed_meshes(context.selected_objects))

    def _jobs(self, context, progress=None) -> list[LodJob]:
        settings = context.scene.skinlod_lod.lod_settings()
        objects = deformed_meshes(context.selected_objects)
        return [LodJob.read(obj, settings, context.scene, progress) for obj in objects]

    def _finish(self, context, jobs: list[LodJob]) -> None:
        for job in jobs:
            job.write(context.scene)
        for line in _record(context.scene.skinlod_lod, jobs):
            self.report({"INFO"}, line)
        for job in jobs:
            for note in job.report:
                self.report({"INFO"}, note)

    def execute(self, context):
        """All at once (scripts, background Blender): read, simplify, write."""
        try:
            jobs = self._jobs(context)
            for job in jobs:
                job.simplify()
            self._finish(context, jobs)
        except (InputError, SkinlodError, ValueError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        return {"FINISHED"}

    def invoke(self, context, event):
        """With a window: the simplification runs in a thread while the status bar shows its progress."""
        if context.window is None:
            return self.execute(context)
        try:
            self._jobs_list = self._jobs(context)
        except (InputError, SkinlodError, ValueError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self._progress = ["reading", 0, 1]
        self._failure = None

        def work():
            try:
                for job in self._jobs_list:
                    job.simplify(lambda label, done, total: self._progress.__setitem__(
                        slice(0, 3), [f"{job.object_name} {label}", done, total]))
            except Exception as exc:  # reported on the main thread
                self._failure = exc

        self._thread = threading.Thread(target=work, daemon=True)
        self._thread.start()
        wm = context.window_manager
        self._timer = wm.event_timer_add(POLL_SECONDS, window=context.window)
        wm.progress_begin(0, 100)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        label, done, total = self._progress
        percent = 100.0 * min(done / total, 1.0) if total else 0.0
        context.workspace.status_text_set(f"skinlod: {label} {percent:.0f} %")
        context.window_manager.progress_update(percent)
        if self._thread.is_alive():
            return {"RUNNING_MODAL"}
        context.window_manager.event_timer_remove(self._timer)
        context.window_manager.progress_end()
        context.workspace.status_text_set(None)
        if self._failure is not None:
            self.report({"ERROR"}, f"skinlod: {self._failure}")
            return {"CANCELLED"}
        self._finish(context, self._jobs_list)
        return {"FINISHED"}


class VIEW3D_PT_skinlod(bpy.types.Panel):
    bl_label = "Skinned LODs"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "skinlod"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.skinlod_lod
        layout.prop(settings, "target_mode", expand=True)
        layout.prop(settings, "ratios" if settings.target_mode == "RATIOS" else "triangles", text="")
        layout.prop(settings, "max_influences")
        layout.prop(settings, "poses")
        box = layout.box()
        box.label(text="Importance")
        box.prop(settings, "importance_bones", text="Bones")
        obj = context.active_object
        if obj is not None and obj.type == "MESH":
            box.prop_search(settings, "importance_group", obj, "vertex_groups", text="Group")
        else:
            box.prop(settings, "importance_group", text="Group")
        box.prop(settings, "importance_group_factor")
        box = layout.box()
        box.prop(settings, "keep_seams")
        row = box.row()
        row.prop(settings, "use_crease")
        row.prop(settings, "crease_angle")
        box.prop(settings, "normals")
        layout.operator(OBJECT_OT_skinlod_generate.bl_idname, icon="MOD_DECIM")
        if settings.results:
            box = layout.box()
            box.label(text="Last run: triangles (target), held-out error")
            for row in settings.results:
                error = f"{row.error:.3f} %" if row.error >= 0 else "-"
                box.label(text=f"{row.object_name} LOD{row.level}: {row.triangles} ({row.target}), {error}")


def _menu(self, context):
    self.layout.operator(OBJECT_OT_skinlod_generate.bl_idname, icon="MOD_DECIM")


CLASSES = (SKINLOD_PG_level, SKINLOD_PG_settings, OBJECT_OT_skinlod_generate, VIEW3D_PT_skinlod)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.skinlod_lod = PointerProperty(type=SKINLOD_PG_settings)
    bpy.types.VIEW3D_MT_object.append(_menu)


def unregister():
    bpy.types.VIEW3D_MT_object.remove(_menu)
    del bpy.types.Scene.skinlod_lod
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)

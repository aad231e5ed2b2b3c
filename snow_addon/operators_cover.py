"""Add Snow Cover (``snow.add_cover``): a snow layer on the up-facing, sky-open parts of the
selected objects, and its sub-panel in the Snow tab.

Lengths are Blender length properties: stored in scene units and shown in the scene's unit
system, like a modifier's width (at unit scale 0.01 a depth of "30 cm" is stored as 30).
The settings for the next run live in ``scene.snow_cover``; the operator's redo panel edits a
run after the fact.
"""

from __future__ import annotations

import math

import bpy
from bpy.props import BoolProperty, FloatProperty, IntProperty, PointerProperty

from . import operators, properties
from .blender import cover
from .core import cover as core

_DEFAULTS = core.CoverSettings()


def cover_fields() -> dict:
    """The cover settings as property annotations (one definition for the panel and operator)."""
    length = {"subtype": "DISTANCE", "unit": "LENGTH"}
    return {
        "depth": FloatProperty(
            name="Depth",
            default=_DEFAULTS.depth,
            min=1e-4,
            soft_max=2.0,
            **length,
            description="Snow thickness away from the edges (vertical)",
        ),
        "angle": FloatProperty(
            name="Coverage Angle",
            default=math.radians(_DEFAULTS.angle),
            min=0.0,
            max=math.radians(89.0),
            subtype="ANGLE",
            description="Faces whose normal is within this angle of straight up get snow",
        ),
        "falloff": FloatProperty(
            name="Edge Falloff",
            default=_DEFAULTS.falloff,
            min=0.0,
            soft_max=1.0,
            **length,
            description="Distance from the edge of the cover over which the snow thins to "
            "nothing (0: a sharp edge)",
        ),
        "noise_amplitude": FloatProperty(
            name="Noise",
            default=_DEFAULTS.noise_amplitude,
            min=0.0,
            soft_max=0.5,
            **length,
            description="Seeded drifts added to the depth (plus or minus this)",
        ),
        "noise_scale": FloatProperty(
            name="Noise Scale",
            default=_DEFAULTS.noise_scale,
            min=1e-3,
            soft_max=5.0,
            **length,
            description="Size of the largest drifts",
        ),
        "resolution": FloatProperty(
            name="Resolution",
            default=_DEFAULTS.resolution,
            min=1e-4,
            soft_max=0.5,
            **length,
            description="Edge length of the snow mesh, whatever the density of the input",
        ),
        "seed": IntProperty(
            name="Seed",
            default=_DEFAULTS.seed,
            min=0,
            description="Random seed of the drifts and crystals (same seed, same snow)",
        ),
        "sky_occlusion": BoolProperty(
            name="Sky Occlusion",
            default=_DEFAULTS.sky_occlusion,
            description="No snow where anything in the scene is above (under a table, "
            "under other objects)",
        ),
        "joined": BoolProperty(
            name="Joined",
            default=False,
            description="One cover object for all selected objects instead of one each",
        ),
    }


KEYS = tuple(cover_fields())

SnowCoverSettings = type(
    "SnowCoverSettings",
    (bpy.types.PropertyGroup,),
    {"__doc__": "Settings of the next Add Snow Cover", "__annotations__": cover_fields()},
)


def cover_settings(source) -> core.CoverSettings:
    """core.CoverSettings from anything with the cover_fields (angle radians -> degrees)."""
    return core.CoverSettings(
        depth=source.depth,
        angle=math.degrees(source.angle),
        falloff=source.falloff,
        noise_amplitude=source.noise_amplitude,
        noise_scale=source.noise_scale,
        resolution=source.resolution,
        seed=source.seed,
        sky_occlusion=source.sky_occlusion,
    )


def _inputs(context) -> tuple[list, list]:
    """(objects to cover, "'name' reason" for the selected ones that cannot be)."""
    inputs, skipped = [], []
    for obj in context.selected_objects:
        reason = cover.unusable(obj) or (
            "linked from a library" if obj.library is not None else None
        )
        if reason:
            skipped.append(f"'{obj.name}' {reason}")
        else:
            inputs.append(obj)
    return inputs, skipped


class SNOW_OT_add_cover(bpy.types.Operator):
    """Lay snow on the up-facing parts of the selected objects (new objects with the Snow
    material; the selected objects are not changed, an earlier cover of them is replaced)"""

    bl_idname = "snow.add_cover"
    bl_label = "Add Snow Cover"
    bl_options = {"REGISTER", "UNDO"}
    __annotations__ = cover_fields()

    @classmethod
    def poll(cls, context):
        if context.scene.library is not None:
            cls.poll_message_set("The scene is linked from a library")
            return False
        if context.mode != "OBJECT":
            cls.poll_message_set("Switch to Object Mode: snow covers are built in Object Mode")
            return False
        if not _inputs(context)[0]:
            cls.poll_message_set("Select the objects to cover with snow (meshes, curves, text)")
            return False
        return True

    def invoke(self, context, event):
        settings = context.scene.snow_cover
        for key in KEYS:
            if not self.properties.is_property_set(key, ghost=False):  # remembered: not set
                setattr(self, key, getattr(settings, key))
        return self.execute(context)

    def execute(self, context):
        scene = context.scene
        inputs, unusable = _inputs(context)
        curvature = properties.surface_settings(scene.snow.surface).curvature
        try:
            with operators.progress(context, len(inputs)) as step:
                result = cover.add_covers(
                    scene,
                    context.evaluated_depsgraph_get(),
                    inputs,
                    cover_settings(self),
                    curvature,
                    joined=self.joined,
                    step=step,
                )
        except (ValueError, TypeError) as exc:
            self.report({"ERROR"}, f"No snow cover added: {exc}")
            return {"CANCELLED"}
        skipped = unusable + [reason for _, reason in result.skipped]
        if not result.created:
            self.report({"ERROR"}, "No snow cover added: " + ("; ".join(skipped) or "no input"))
            return {"CANCELLED"}
        for obj in result.created:
            obj.snow.is_snow = True
            properties.copy_surface(scene.snow.surface, obj.snow.surface)
        if scene.snow.sun is not None:
            properties.bind_sun_everywhere(scene.snow.sun)
        properties.bind_cameras(scene)
        made = ", ".join(f"'{o.name}' ({len(o.data.vertices):,} vertices)" for o in result.created)
        replaced = f", replacing {len(result.removed)}" if result.removed else ""
        self.report({"INFO"}, f"Snow cover: {made}{replaced}")
        if skipped:
            self.report({"WARNING"}, "No snow on " + "; ".join(skipped))
        return {"FINISHED"}


class SNOW_PT_cover(bpy.types.Panel):
    """Snow cover for the selected objects"""

    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Snow"
    bl_parent_id = "SNOW_PT_main"
    bl_label = "Snow Cover"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        col = layout.column()
        settings = context.scene.snow_cover
        for key in KEYS:
            col.prop(settings, key)
        inputs, _ = _inputs(context)
        existing = len(cover.covers_of(inputs)) if inputs else 0
        text = f"Replace Snow Cover ({existing})" if existing else SNOW_OT_add_cover.bl_label
        col.operator(SNOW_OT_add_cover.bl_idname, text=text, icon="FREEZE")
        if inputs:
            col.label(text=f"{len(inputs)} object(s) selected", icon="INFO")


CLASSES = (SnowCoverSettings, SNOW_OT_add_cover, SNOW_PT_cover)


def register() -> None:
    """Register the classes (after ui: the panel's parent must exist) and scene.snow_cover."""
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.snow_cover = PointerProperty(type=SnowCoverSettings)


def unregister() -> None:
    del bpy.types.Scene.snow_cover
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)

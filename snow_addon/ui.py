"""The Snow tab of the 3D View sidebar, the preset menu and the Add > Mesh > Snow Surface entry.

Panels draw in every mode; where an action cannot run they grey it out and say why.
"""

from __future__ import annotations

import os

import bpy

from . import menus, operators, presets, properties, socket_panels
from .blender import compositor, cover, drivers, shader
from .blender import scene as snow_scene
from .blender import tracks as blender_tracks
from .blender.materials import object_snow_material
from .core import names, params, snowfield


class _SnowPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Snow"


class _SubPanel(_SnowPanel):
    bl_parent_id = "SNOW_PT_main"


def _begin(layout) -> bpy.types.UILayout:
    """A column with Blender's property-split layout (label left, value right)."""
    layout.use_property_split = True
    layout.use_property_decorate = False
    return layout.column()


def _explain(layout, text: str, icon: str = "INFO") -> None:
    layout.label(text=text, icon=icon)


def _settings_owner(context, surface_only: bool):
    """(settings, object or None): the active snow object's settings, else the scene's."""
    obj = context.active_object
    if obj is not None and (
        obj.snow_illumination.is_snow_surface if surface_only else obj.snow_illumination.is_snow
    ):
        return obj.snow_illumination.surface, obj
    return context.scene.snow_illumination.surface, None


class SNOW_PT_main(_SnowPanel, bpy.types.Panel):
    bl_label = "Snow"
    bl_idname = "SNOW_PT_main"

    def draw_header_preset(self, context):
        menus.draw_help(self.layout)

    def draw(self, context):
        layout = self.layout
        row = layout.row(align=True)
        row.menu(SNOW_MT_presets.__name__, text=SNOW_MT_presets.bl_label, icon="PRESET")
        row.operator("snow.preset_save", text="", icon="ADD")
        row.operator("snow.reset_defaults", text="", icon="LOOP_BACK")
        col = layout.column(align=True)
        col.operator("snow.add_surface", text="Add Snow Surface", icon="FREEZE")
        col.operator("snow.apply", icon="MATERIAL")
        obj = context.active_object
        if obj is None:
            _explain(layout, "No active object")
        elif obj.snow_illumination.is_snow:
            kind = "snow surface" if obj.snow_illumination.is_snow_surface else "snow applied"
            material = object_snow_material(context.active_object)
            _explain(
                layout,
                f"{obj.name}: {kind}, {material.name if material else 'no Snow material'}",
                "FREEZE",
            )
        else:
            _explain(layout, f"{obj.name}: no snow")


class SNOW_PT_surface(_SubPanel, bpy.types.Panel):
    bl_label = "Surface"

    def draw(self, context):
        col = _begin(self.layout)
        settings, obj = _settings_owner(context, surface_only=True)
        if obj is None:
            _explain(col, "Settings for new snow surfaces")
        elif context.mode != "OBJECT":
            _explain(col, "Switch to Object Mode to rebuild the surface")
            col = col.column()
            col.enabled = False
        elif settings.resolution**2 > properties.LIVE_VERTEX_LIMIT:
            _explain(col, "Large: changes wait for Rebuild Surface", "INFO")
        else:
            _explain(col, f"Changes rebuild '{obj.name}'", "FILE_REFRESH")
        thesis = settings.surface_type == "thesis"
        unused = snowfield.TYPE_KEYS if thesis else snowfield.THESIS_KEYS
        for key in properties.TERRAIN_KEYS:
            row = col.row()
            row.active = key not in unused  # greyed: the chosen type does not read it
            row.prop(settings, key)
        if obj is not None and (
            obj.snow_illumination.pending == "SURFACE"
            or settings.resolution**2 > properties.LIVE_VERTEX_LIMIT
        ):
            row = col.row()
            row.alert = obj.snow_illumination.pending == "SURFACE"
            row.operator("snow.rebuild_surface", icon="FILE_REFRESH")
        col.operator("snow.press_tracks", icon="CURVE_PATH")
        if obj is not None:
            _track_notes(col, obj)


def _track_notes(layout, obj) -> None:
    """What a rebuild presses again into the surface, and which curves are gone."""
    curves = [item for press in obj.snow_illumination.tracks for item in press.curves]
    if not curves:
        return
    gone = [item.name for item in curves if blender_tracks.is_gone(item.curve)]
    kept = len(curves) - len(gone)
    if kept:
        many = "curve" if kept == 1 else "curves"
        _explain(layout, f"Tracks along {kept} {many}: kept when rebuilt", "CURVE_PATH")
    for name in gone:
        _explain(layout, f"'{name}' deleted: its track goes at the next rebuild", "ERROR")


class SNOW_PT_curvature(_SubPanel, bpy.types.Panel):
    bl_label = "Curvature"

    def draw(self, context):
        col = _begin(self.layout)
        settings, obj = _settings_owner(context, surface_only=False)
        editable = col.column()
        if obj is None:
            _explain(editable, "Settings for new snow and Apply Snow")
        elif context.mode != "OBJECT":
            _explain(editable, "Switch to Object Mode to recompute")
            editable.enabled = False
        editable.prop(settings, "curvature_method")
        sub = editable.column()
        sub.active = settings.curvature_method == "quadric"
        sub.prop(settings, "neighbours")
        editable.prop(settings, "normalisation")
        editable.prop(
            settings, "percentile" if settings.normalisation == "PERCENTILE" else "reference_radius"
        )
        if obj is not None and not obj.snow_illumination.is_snow_surface:
            editable.prop(settings, "seed", text="Crystal Seed")
        pending = obj is not None and obj.snow_illumination.pending == "CURVATURE"
        if pending:
            _explain(col, f"Not recomputed yet: {len(obj.data.vertices):,} vertices", "ERROR")
        row = col.row()
        row.alert = pending
        row.operator("snow.recompute", icon="FILE_REFRESH")
        stats = snow_scene.curvature_stats(obj) if obj is not None else None
        if stats is not None:
            box = col.box()
            box.label(text="Mean curvature kH (1/m)")
            for key in ("min", "median", "max"):
                box.label(text=f"{key.title()}: {stats[key]:.4g}")
        elif obj is not None:
            _explain(col, "No curvature attribute: recompute", "ERROR")


class SNOW_PT_apply(_SubPanel, bpy.types.Panel):
    """Settings of the next Apply Snow (its redo panel starts from them)"""

    bl_label = "Apply Snow"

    def draw(self, context):
        col = _begin(self.layout)
        settings = context.scene.snow_illumination
        col.prop(settings, "material_mode")
        sub = col.column()
        sub.active = settings.material_mode == "COVERAGE"  # Replace covers every face
        sub.prop(context.scene.snow_cover, "angle")  # one slope limit: cover and coverage
        sub.prop(settings, "coverage_softness")
        sub.prop(settings, "coverage_mask")
        col.prop(settings, "follow_animation")
        col.operator("snow.apply", icon="MATERIAL")


#: Material settings that are not model parameters, drawn after a panel's parameters.
PANEL_EXTRAS = {"Micro relief": ("true_displacement",)}


def _lod_note(layout, material) -> None:
    """Which camera sizes the crystal level of detail, and its pixel (Glitter panel)."""
    scene = drivers.bound_camera_scene(material)
    if scene is None:
        _explain(layout, "Crystal LOD: no camera bound (Apply Snow binds one)", "INFO")
        return
    camera = scene.camera
    if camera is None:
        _explain(layout, f"Crystal LOD: '{scene.name}' has no camera (true size)", "INFO")
        return
    per_metre, constant, _ = (
        shader.group_node(material).inputs[names.SOCKET_PIXEL_FOOTPRINT].default_value
    )
    size = f"{1000 * constant:.3g} mm" if constant else f"{1000 * per_metre:.3g} mm per m"
    _explain(layout, f"Crystal LOD follows '{camera.name}': pixel {size}", "CAMERA_DATA")


def _grain_note(layout, material) -> None:
    """The albedo the grain size and impurities give (Physical panel): a swatch and a number."""
    row = layout.row(align=True)  # the swatch is read only: its property has no setter
    row.prop(material.snow_illumination, "grain_albedo", text="")
    visible = properties.grain_albedo(material)["visible_albedo"]
    row.label(text=f"Albedo {visible:.3f} (radiative transfer)")


#: Read-only notes drawn after a panel's settings.
PANEL_NOTES = {"Glitter": _lod_note, "Physical": _grain_note}


def _shading_panel(panel: str, order: int) -> type:
    """A sub-panel drawing one core.params panel of the material's group node inputs (the
    sockets themselves: keyframes, drivers and the right-click menu work on them)."""

    def draw(self, context):
        col = _begin(self.layout)
        col.use_property_decorate = True  # the keyframe diamonds
        material = object_snow_material(context.active_object)
        if material is None:
            _explain(col, "The active object has no Snow material")
            return
        if order == 0:
            _explain(col, f"Material: {material.name}", "MATERIAL")
        socket_panels.draw_inputs(col, material, panel)
        for key in PANEL_EXTRAS.get(panel, ()):
            col.prop(material.snow_illumination, key)
        if panel in PANEL_NOTES:
            PANEL_NOTES[panel](col, material)

    name = "SNOW_PT_" + "".join(c if c.isalnum() else "_" for c in panel.lower())
    return type(
        name,
        (_SubPanel, bpy.types.Panel),
        {
            "bl_idname": name,
            "bl_label": panel,
            "draw": draw,
            "bl_options": set() if order == 0 else {"DEFAULT_CLOSED"},
            "__doc__": f"Snow shading parameters: {panel}",
        },
    )


SHADING_PANELS = tuple(
    _shading_panel(panel, order)
    for order, panel in enumerate(dict.fromkeys(p.panel for p in params.PARAMS))
)


class SNOW_PT_bloom(_SubPanel, bpy.types.Panel):
    bl_label = "Bloom"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        col = _begin(self.layout)
        scene, settings = context.scene, context.scene.snow_illumination
        col.prop(settings, "bloom_mode")
        sub = col.column()
        sub.active = settings.bloom_mode != "off"
        sub.prop(settings, "bloom_strength")
        weights = sub.column()
        weights.active = settings.bloom_mode == "gaussian"
        weights.prop(settings, "bloom_weights")
        sub.prop(settings, "bloom_size")
        sub.prop(settings, "bloom_threshold")
        current = compositor.bloom_mode(scene)
        if current == "off":
            _explain(col, "No bloom in the compositor yet")
        else:
            _explain(col, f"Compositor bloom: {current} (sliders act at once)", "NODE_COMPOSITING")
        if scene.render.engine == "BLENDER_WORKBENCH":
            _explain(col, "Workbench has no sparkle pass: use Cycles or EEVEE", "INFO")
        label = "Update Bloom" if current != "off" else "Set Up Bloom"
        col.operator("snow.setup_bloom", text=label, icon="NODE_COMPOSITING")


class SNOW_PT_sun(_SubPanel, bpy.types.Panel):
    bl_label = "Sun"

    def draw(self, context):
        col = _begin(self.layout)
        sun = context.scene.snow_illumination.sun
        col.prop(context.scene.snow_illumination, "sun")
        col.operator("snow.sun_from_active", icon="LIGHT_SUN")
        if sun is not None:
            col.prop(sun.data, "energy")
            col.prop(sun.data, "color")
            col.prop(sun.data, "angle")
        material = object_snow_material(context.active_object)
        if material is not None:
            bound = drivers.bound_sun(material)
            text = f"follows '{bound.name}'" if bound else "fixed sun direction (no sun bound)"
            _explain(col, f"{material.name}: {text}", "LIGHT_SUN")


class SNOW_PT_render(_SubPanel, bpy.types.Panel):
    bl_label = "Render"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        col = _begin(self.layout)
        scene = context.scene
        col.prop(scene.render, "engine")
        col.prop(scene.view_settings, "view_transform")
        if scene.view_settings.view_transform == "Standard":
            _explain(col, "Standard clips sunlit snow flat: it is for the thesis figures", "INFO")
        else:
            _explain(col, "AgX keeps the snow's highlights; sparkles clip and bloom", "INFO")
        col.prop(scene.view_settings, "exposure")
        col.operator("snow.meter_exposure", icon="LIGHT_SUN")
        if scene.render.engine == "CYCLES" and hasattr(scene, "cycles"):
            col.prop(scene.cycles, "samples")
            col.prop(scene.cycles, "use_denoising")
            if scene.cycles.use_denoising:
                _explain(col, "Denoising erases single-pixel sparkles", "INFO")


class SNOW_PT_cover(_SubPanel, bpy.types.Panel):
    """Snow cover for the selected objects"""

    bl_label = "Snow Cover"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        col = _begin(self.layout)
        settings = context.scene.snow_cover
        for key in properties.COVER_KEYS:
            row = col.row()
            row.active = key != "wind_direction" or settings.top_type in snowfield.WIND_TYPES
            row.prop(settings, key)
        inputs, _ = operators.cover_targets(context)
        existing = len(cover.covers_of(inputs)) if inputs else 0
        add = operators.SNOW_OT_add_cover
        text = f"Replace Snow Cover ({existing})" if existing else add.bl_label
        col.operator(add.bl_idname, text=text, icon="FREEZE")
        if inputs:
            col.label(text=f"{len(inputs)} object(s) selected", icon="INFO")


_titles: dict[str, tuple[int, str]] = {}


def preset_title(path) -> str:
    """A preset's display name: its ``name`` (cached by modification time), else its file stem."""
    path = os.fspath(path)
    try:
        mtime = os.stat(path).st_mtime_ns
    except OSError:
        return bpy.path.display_name(os.path.basename(path))
    if path not in _titles or _titles[path][0] != mtime:
        try:
            title = presets.load_preset(path)["name"]
        except ValueError:
            title = ""
        _titles[path] = (mtime, title or bpy.path.display_name(os.path.basename(path)))
    return _titles[path][1]


class SNOW_MT_presets(bpy.types.Menu):
    """Built-in and user snow presets (TOML data files)"""

    bl_label = "Snow Presets"

    def draw(self, context):
        layout = self.layout
        for path in presets.builtin_presets().values():
            layout.operator("snow.preset_apply", text=preset_title(path)).filepath = str(path)
        user = presets.user_presets()
        if user:
            layout.separator()
            layout.label(text="User Presets")
        for path in user.values():
            row = layout.row(align=True)
            row.operator("snow.preset_apply", text=preset_title(path)).filepath = str(path)
            row.operator("snow.preset_remove", text="", icon="REMOVE").filepath = str(path)


def draw_add_menu(self, context):
    self.layout.operator("snow.add_surface", text="Snow Surface", icon="FREEZE")


CLASSES = (
    SNOW_MT_presets,
    SNOW_PT_main,
    SNOW_PT_surface,
    SNOW_PT_curvature,
    SNOW_PT_apply,
    *SHADING_PANELS,
    SNOW_PT_bloom,
    SNOW_PT_sun,
    SNOW_PT_render,
    SNOW_PT_cover,
)


def register() -> None:
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.VIEW3D_MT_mesh_add.append(draw_add_menu)


def unregister() -> None:
    bpy.types.VIEW3D_MT_mesh_add.remove(draw_add_menu)
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)

"""The Snow material's parameters drawn as the group node's own input sockets.

``layout.prop(socket, "default_value")`` draws the socket itself, so keyframes (I, the diamond
button), drivers, *Copy Data Path* and the rest of the right-click menu work as on any node
input; the keyframes live on the material's node tree and render without the add-on. The
on/off parameters are checkboxes over their float sockets. Each shows its UI name
(``core.params.Param.name``). *Material Properties* (the ``SNOW_PT_material*`` panels here)
groups the sockets by the node group's interface panels where the group has them, else by the
panels of ``core.params``; the 3D View's Snow tab (ui.py) has its own artist-first grouping.
"""

from __future__ import annotations

import bpy

from . import properties
from .blender import materials, shader
from .core import params

_PARAM_SOCKETS = {p.socket for p in params.PARAMS}


def _group_panels(tree) -> dict[str, list[str]]:
    """{interface panel name: [socket identifiers of model parameters]} in interface order;
    empty when the group has no panels."""
    interface = getattr(tree, "interface", None)
    if interface is None:
        return {}
    groups: dict[str, list[str]] = {}
    for item in interface.items_tree:
        if item.item_type == "PANEL":
            groups.setdefault(item.name, [])
        elif item.in_out == "INPUT" and item.name in _PARAM_SOCKETS:
            parent = getattr(item, "parent", None)
            if parent is not None and parent.name:
                groups.setdefault(parent.name, []).append(item.identifier)
    return {name: ids for name, ids in groups.items() if ids}


def panels(material: bpy.types.Material) -> dict[str, list[bpy.types.NodeSocket]]:
    """{panel title: [input sockets of the group node]} of a Snow material, in display order."""
    node = shader.group_node(material)
    by_id = {s.identifier: s for s in node.inputs}
    grouped = _group_panels(node.node_tree) if node.node_tree else {}
    if grouped:
        return {name: [by_id[i] for i in ids if i in by_id] for name, ids in grouped.items()}
    out: dict[str, list[bpy.types.NodeSocket]] = {}
    for p in params.PARAMS:
        socket = node.inputs.get(p.socket)
        if socket is not None:
            out.setdefault(p.panel, []).append(socket)
    return out


_BY_SOCKET = {p.socket: p for p in params.PARAMS}
#: the panel titles of core.params by their lower case: a group saved with an older spelling
#: ("Micro relief") shows today's
_TITLES = {p.panel.lower(): p.panel for p in params.PARAMS}


def draw_param(layout, material: bpy.types.Material, key: str) -> None:
    """Draw the parameter ``key`` under its UI name: an on/off one (core.params.TOGGLES) as a
    checkbox over its float socket, any other as the socket itself (keyframable)."""
    p = params.BY_KEY[key]
    if key in params.TOGGLES:
        layout.prop(material.snow_illumination, properties.TOGGLE_PREFIX + key)
        return
    socket = shader.group_node(material).inputs.get(p.socket)
    if socket is not None:
        layout.prop(socket, "default_value", text=p.name)


def snow_material_of(context) -> bpy.types.Material | None:
    """The active material when it holds the Snow Illumination group node, else None."""
    material = getattr(context, "material", None)
    return material if materials.is_snow_material(material) else None


class SNOW_PT_material(bpy.types.Panel):
    """Snow Illumination parameters of this material (keyframable node inputs)"""

    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "material"
    bl_label = "Snow Illumination"
    bl_idname = "SNOW_PT_material"

    @classmethod
    def poll(cls, context):
        return snow_material_of(context) is not None

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = True  # the keyframe diamonds
        material = snow_material_of(context)
        for order, (title, sockets) in enumerate(panels(material).items()):
            slug = "".join(c if c.isalnum() else "_" for c in title.lower())
            header, body = layout.panel(f"SNOW_PT_material_{slug}", default_closed=order > 0)
            header.label(text=_TITLES.get(title.lower(), title))
            if body is not None:
                for socket in sockets:
                    draw_param(body, material, _BY_SOCKET[socket.name].key)


CLASSES = (SNOW_PT_material,)

register, unregister = bpy.utils.register_classes_factory(CLASSES)

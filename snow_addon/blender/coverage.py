"""Snow coverage over the user's own materials: Apply Snow in "Coverage" mode mixes the snow
shader over each material of the objects (every slot, any shader) instead of replacing it.

The mix factor is ``slope x names.ATTR_COVERAGE``:

- slope: from the faces' true normal in world space (the Geometry node: smooth shading and bump
  maps do not move snow; snow lies where the geometry faces up), so it is exact for every
  instance of a linked duplicate, under any transform and through any animation: 1 up to
  ``angle - softness / 2`` from straight up, 0 beyond ``angle + softness / 2``, a smoothstep
  of the normal's z between (a soft edge where the user's material shows through thin snow).
  ``angle`` is the snow cover's Coverage Angle (core.cover.CoverSettings.angle: the cover ends
  there, the coverage is half way there), ``softness`` core.fields.COVERAGE_SOFTNESS unless
  Apply Snow's Edge Softness says otherwise; both are inputs of each material's group node;
- the attribute (a point attribute of each mesh, in [0, 1]): how open to the sky the vertex is,
  from the same top-down max-height raster the snow cover uses (core.cover.rasterise_max), times
  an optional user vertex group. Meshes without it get no snow from the mix: a shared material
  only shows snow on the objects snow was applied to.

One shared node group (names.COVERAGE_GROUP_NAME) holds the mix; each material gets one group
node of it and one Snow Illumination node, once (tagged names.COVERAGE_TAG), so applying again
never duplicates anything. Undo restores the materials (Blender's undo); ``unmix`` removes the
mix by hand. Linked duplicates share their mesh, so they share the sky attribute: it is the
per-vertex maximum over the duplicates given (each copy's slope stays its own).
"""

from __future__ import annotations

import math

import bpy
import numpy as np

from ..core import cover as core
from ..core import curvature, fields, names
from . import compat, materials, mesh, shader
from .cover import GEOMETRY_TYPES, is_cover

REVISION = 1  # of the mix inside a material (names.COVERAGE_TAG)
ANGLE = "Angle"  # group inputs (radians)
SOFTNESS = "Softness"
DEFAULT_ANGLE = math.radians(core.CoverSettings().angle)
DEFAULT_SOFTNESS = math.radians(fields.COVERAGE_SOFTNESS)


def ensure_group() -> bpy.types.ShaderNodeTree:
    """The shared coverage group: Surface, Snow (shaders), Angle, Softness -> Shader."""
    group = bpy.data.node_groups.get(names.COVERAGE_GROUP_NAME)
    if group is not None and group.get(names.REV_KEY) == REVISION:
        return group
    if group is None:
        group = bpy.data.node_groups.new(names.COVERAGE_GROUP_NAME, "ShaderNodeTree")
    group.nodes.clear()
    group.interface.clear()
    iface = group.interface
    iface.new_socket("Surface", in_out="INPUT", socket_type="NodeSocketShader")
    iface.new_socket("Snow", in_out="INPUT", socket_type="NodeSocketShader")
    for name, default in ((ANGLE, DEFAULT_ANGLE), (SOFTNESS, DEFAULT_SOFTNESS)):
        item = iface.new_socket(name, in_out="INPUT", socket_type="NodeSocketFloat")
        item.default_value, item.min_value, item.max_value = default, 0.0, math.pi / 2
        item.subtype = "ANGLE"
    iface.new_socket("Shader", in_out="OUTPUT", socket_type="NodeSocketShader")
    _build(group)
    group[names.REV_KEY] = REVISION
    return group


def _build(group: bpy.types.ShaderNodeTree) -> None:
    nodes, links = group.nodes, group.links
    gin, gout = nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput")

    def math_node(op, a, b=None):
        node = nodes.new("ShaderNodeMath")
        node.operation = op
        for socket, value in zip(node.inputs, (a, b), strict=False):
            if isinstance(value, bpy.types.NodeSocket):
                links.new(value, socket)
            elif value is not None:
                socket.default_value = value
        return node.outputs[0]

    half = math_node("MULTIPLY", gin.outputs[SOFTNESS], 0.5)
    bare = math_node("COSINE", math_node("ADD", gin.outputs[ANGLE], half))  # no snow below
    full = math_node("COSINE", math_node("SUBTRACT", gin.outputs[ANGLE], half))  # all snow above
    up = nodes.new("ShaderNodeSeparateXYZ")
    links.new(nodes.new("ShaderNodeNewGeometry").outputs["True Normal"], up.inputs[0])
    ramp = nodes.new("ShaderNodeMapRange")
    ramp.interpolation_type = "SMOOTHSTEP"
    links.new(up.outputs["Z"], ramp.inputs["Value"])
    links.new(bare, ramp.inputs["From Min"])
    links.new(full, ramp.inputs["From Max"])
    sky = nodes.new("ShaderNodeAttribute")
    sky.attribute_type, sky.attribute_name = "GEOMETRY", names.ATTR_COVERAGE
    mix = nodes.new("ShaderNodeMixShader")
    links.new(math_node("MULTIPLY", ramp.outputs["Result"], sky.outputs["Fac"]), mix.inputs[0])
    links.new(gin.outputs["Surface"], mix.inputs[1])
    links.new(gin.outputs["Snow"], mix.inputs[2])
    links.new(mix.outputs["Shader"], gout.inputs["Shader"])


def _output(tree) -> bpy.types.Node | None:
    outs = [n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial"]
    return next((n for n in outs if n.is_active_output), outs[0] if outs else None)


def is_mixed(material: bpy.types.Material | None) -> bool:
    return material is not None and material.get(names.COVERAGE_TAG) is not None


def mix(material: bpy.types.Material, template: bpy.types.Material) -> bool:
    """Mix the snow over ``material`` in place (its surface into the coverage group's Surface,
    a Snow Illumination node with ``template``'s settings into Snow). False when it already is
    or cannot be (linked from a library): nothing changes then."""
    if is_mixed(material) or material.library is not None:
        return False
    tree = compat.node_tree(material)
    out = _output(tree) or tree.nodes.new("ShaderNodeOutputMaterial")
    surface = out.inputs["Surface"]
    source = surface.links[0].from_socket if surface.is_linked else None
    if source is None:  # nothing drawn before: the viewport colour, as Blender shows it
        diffuse = tree.nodes.new("ShaderNodeBsdfDiffuse")
        diffuse.inputs["Color"].default_value = material.diffuse_color
        diffuse.location = out.location.x - 500, out.location.y - 300
        source = diffuse.outputs["BSDF"]
    snow = tree.nodes.new("ShaderNodeGroup")
    snow.node_tree = shader.ensure_group()
    snow.name = snow.label = names.NODE_NAME
    snow.location = out.location.x - 500, out.location.y + 300
    if template is not None and template is not material:
        _copy_inputs(shader.group_node(template), snow)
    node = tree.nodes.new("ShaderNodeGroup")
    node.node_tree = ensure_group()
    node.name = node.label = names.COVERAGE_NODE_NAME
    node.location = out.location.x - 200, out.location.y
    tree.links.new(source, node.inputs["Surface"])
    tree.links.new(snow.outputs["Shader"], node.inputs["Snow"])
    tree.links.new(node.outputs["Shader"], surface)
    material[names.COVERAGE_TAG] = REVISION
    return True


def _copy_inputs(src: bpy.types.Node, dst: bpy.types.Node) -> None:
    for socket in src.inputs:
        if socket.name in dst.inputs and hasattr(socket, "default_value"):
            dst.inputs[socket.name].default_value = socket.default_value


def unmix(material: bpy.types.Material) -> bool:
    """Take the coverage mix out of a material again (its own surface back on the output)."""
    if not is_mixed(material):
        return False
    tree = compat.node_tree(material)
    node = tree.nodes.get(names.COVERAGE_NODE_NAME)
    if node is not None:
        surface = node.inputs["Surface"]
        source = surface.links[0].from_socket if surface.is_linked else None
        targets = [link.to_socket for link in node.outputs["Shader"].links]
        snow = tree.nodes.get(names.NODE_NAME)
        for n in (node, snow):
            if n is not None:
                tree.nodes.remove(n)
        for target in targets if source is not None else ():
            tree.links.new(source, target)
    del material[names.COVERAGE_TAG]
    return True


def user_mask(me: bpy.types.Mesh, name: str) -> np.ndarray:
    """A painted point attribute of ``me`` as (n,) weights in [0, 1] (a colour attribute: its
    mean RGB). Raises ValueError naming the mesh when it has no such point attribute."""
    attr = me.attributes.get(name) if name else None
    if attr is None or attr.domain != "POINT":
        raise ValueError(
            f"mesh '{me.name}' has no point attribute '{name}': paint one (a colour or float "
            "attribute) or clear the Coverage Mask field"
        )
    n = len(me.vertices)
    if attr.data_type in ("FLOAT_COLOR", "BYTE_COLOR"):
        out = np.empty(n * 4, dtype=np.float32)
        attr.data.foreach_get("color", out)
        value = out.reshape(n, 4)[:, :3].mean(axis=1)
    elif attr.data_type in ("FLOAT", "INT", "BOOLEAN", "INT8"):
        out = np.empty(n, dtype=np.float32 if attr.data_type == "FLOAT" else np.int32)
        attr.data.foreach_get("value", out)
        value = out.astype(np.float64)
    else:
        raise ValueError(f"attribute '{name}' of '{me.name}' is a {attr.data_type}: use a float")
    return np.clip(value, 0.0, 1.0)


def _scene_geometry(depsgraph, shapes: dict) -> list:
    """(original object or None for an instance, world vertices, int32 triangles) of every
    visible piece of geometry except snow covers. ``shapes`` ({original object: world (vertices,
    triangles)} of objects already read whose shape is the one shown) are taken as they are,
    not read again."""
    out = []
    for inst in depsgraph.object_instances:
        ob = inst.object
        if ob.type not in GEOMETRY_TYPES or is_cover(ob):
            continue
        if not inst.is_instance and ob.original in shapes:
            out.append((ob.original, *shapes[ob.original]))
            continue
        me = ob.to_mesh()
        try:
            if me is None:  # a curve or text without geometry
                continue
            local = mesh.read_vertices(me)
            tris = mesh.read_triangles(me, np.int32 if len(local) < 2**31 else np.int64)
        finally:
            ob.to_mesh_clear()
        m = np.array(inst.matrix_world, dtype=np.float64)
        if np.linalg.det(m[:3, :3]) < 0.0:
            tris = tris[:, ::-1]
        owner = None if inst.is_instance else ob.original
        out.append((owner, local @ m[:3, :3].T + m[:3, 3], tris))
    return out


def steepest(angle: float, softness: float) -> float:
    """Degrees: the steepest slope the edge of set_edge leaves snow on (below 90)."""
    return min(angle + softness / 2.0, 89.0)


def coverage_masks(objects, depsgraph, mask_name: str = "", slope: float | None = None) -> dict:
    """{mesh: (n,) names.ATTR_COVERAGE values} for the meshes of ``objects``: sky exposure
    (core.cover.sky_exposure of the shape the attribute lives on, mesh.world_geometry, under
    everything else in the view layer and itself; its own faces up to ``slope`` degrees steep
    do not hide it; None: the default edge's steepest) times the user's painted mask
    ``mask_name`` (if given). A mesh shared by linked duplicates gets the per-vertex maximum
    over them. Nothing is written; a ValueError names the object."""
    return curvature.finish(coverage_masks_steps(objects, depsgraph, mask_name, slope))


_READ_SHARE = 0.2  # of coverage_masks_steps's progress: reading the objects' shapes


def coverage_masks_steps(objects, depsgraph, mask_name: str = "", slope: float | None = None):
    """:func:`coverage_masks` in steps: yields the share done after reading each object's shape
    and after each chunk of each sky raster (core.cover.sky_exposure_steps); returns the masks.
    Each mesh is read once: an object's own shape, where it is the one shown, is also its
    shape as an occluder of the others."""
    if slope is None:
        slope = steepest(math.degrees(DEFAULT_ANGLE), math.degrees(DEFAULT_SOFTNESS))
    objects = list(objects)
    world, shown = {}, {}  # per object: its world shape; those that are the shape shown
    for index, obj in enumerate(objects):
        local, tris, note = mesh.object_shape(obj, depsgraph)
        world[obj] = mesh.to_world(obj, local, tris)
        del local, tris
        if note is None:
            shown[obj.original] = world[obj]
        yield _READ_SHARE * (index + 1) / len(objects)
    scene = _scene_geometry(depsgraph, shown)
    yield _READ_SHARE
    masks = {}
    for index, obj in enumerate(objects):
        v, t = world[obj]
        others = [(ov, ot) for owner, ov, ot in scene if owner is not obj.original]
        own = obj.original.data
        steps = core.sky_exposure_steps(v, t, others, slope=slope)
        share = (1.0 - _READ_SHARE) / len(objects)
        try:
            exposure = yield from curvature.scaled(
                steps, _READ_SHARE + index * share, _READ_SHARE + (index + 1) * share
            )
        except ValueError as exc:
            raise ValueError(f"'{obj.name}': {exc}") from None
        if mask_name:
            exposure = exposure * user_mask(own, mask_name)
        previous = masks.get(own)
        masks[own] = exposure if previous is None else np.maximum(previous, exposure)
    return masks


def apply_coverage(
    objects, depsgraph, template: bpy.types.Material, mask_name="", *edge: float
) -> dict:
    """coverage_masks then write_coverage (``edge``: their angle and softness, degrees):
    everything is computed before anything is written, so a ValueError changes nothing."""
    angle, softness = edge or (math.degrees(DEFAULT_ANGLE), math.degrees(DEFAULT_SOFTNESS))
    masks = coverage_masks(objects, depsgraph, mask_name, steepest(angle, softness))
    return write_coverage(objects, masks, template, angle, softness)


#: Degrees: the narrowest edge written (a Map Range from x to x gives 0, no snow at all)
MIN_SOFTNESS = 0.01


def set_edge(material: bpy.types.Material, angle: float, softness: float) -> None:
    """The slope edge of a mixed material: full snow up to ``angle - softness / 2`` degrees
    from straight up, none beyond ``angle + softness / 2`` (written on its group node;
    softness 0 is a sharp edge, MIN_SOFTNESS wide)."""
    node = compat.node_tree(material).nodes.get(names.COVERAGE_NODE_NAME)
    if node is not None and node.bl_idname == "ShaderNodeGroup":
        node.inputs[ANGLE].default_value = math.radians(angle)
        node.inputs[SOFTNESS].default_value = math.radians(max(softness, MIN_SOFTNESS))


def write_coverage(
    objects,
    masks: dict,
    template: bpy.types.Material,
    angle: float = math.degrees(DEFAULT_ANGLE),
    softness: float = math.degrees(DEFAULT_SOFTNESS),
) -> dict:
    """Snow over the objects' own materials: the coverage attribute (``masks``, from
    coverage_masks) on each mesh, every material slot mixed once (an empty slot, or an object
    without materials, gets ``template`` itself: plain snow; a plain snow material stays), the
    slope edge of every mixed one set to ``angle`` and ``softness`` (degrees, set_edge).
    Returns {"mixed": [material names newly mixed], "meshes": count, "shared": [mesh names
    of linked duplicates]}."""
    for me, values in masks.items():
        attr = me.attributes.get(names.ATTR_COVERAGE)
        if attr is not None and (attr.data_type != "FLOAT" or attr.domain != "POINT"):
            me.attributes.remove(attr)
            attr = None
        attr = attr or me.attributes.new(names.ATTR_COVERAGE, "FLOAT", "POINT")
        attr.data.foreach_set("value", values.astype(np.float32))
        me.update()
    mixed = []
    for obj in objects:
        if not obj.material_slots:
            obj.data.materials.append(None)
        for slot in obj.material_slots:
            if slot.material is None:  # nothing of its own to keep: plain snow
                slot.material = template
            plain_snow = materials.is_snow_material(slot.material) and not is_mixed(slot.material)
            if not plain_snow and mix(slot.material, template):
                mixed.append(slot.material.name)
            if is_mixed(slot.material) and slot.material.library is None:
                set_edge(slot.material, angle, softness)
    users = {}
    for obj in objects:
        users.setdefault(obj.original.data, []).append(obj)
    shared = [me.name for me, objs in users.items() if len(objs) > 1]
    return {"mixed": mixed, "meshes": len(masks), "shared": shared}

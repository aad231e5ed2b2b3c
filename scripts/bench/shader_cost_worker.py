"""One render of scripts/bench/shader_cost, in a fresh process that valgrind runs: a bench
scene of scripts/bench/shader with the Snow material whole, or with one part of the model
taken out by editing its node group ("surgery", below) or switched off by its own control
(SWITCHES), or a plain Principled BSDF.

Each surgery leaves Cycles a graph it folds the same way as a material without that part, so
the instructions it saves are that part's cost (tests/test_bench.py renders each against its
twin: no relief = a "Relief Scale" too fine to draw, no lit glints = "Glint Intensity" 0, no
thesis terms = the mesh without its curvature and height attributes, per-object constants =
the same pixels).

    python -m scripts.bench.shader_cost_worker ARGS_JSON      (renders; prints nothing)
"""

from __future__ import annotations

import json
import os
import sys
import tempfile

import bpy
from mathutils import Vector

from scripts.bench import shader as bench_shader
from snow_addon.blender import scene as snow_scene
from snow_addon.blender import shader
from snow_addon.core import names

#: a Glossy BSDF made by nodes.new("ShaderNodeBsdfGlossy") has the second id on 4.x and 5.x
GLOSSY_IDS = ("ShaderNodeBsdfGlossy", "ShaderNodeBsdfAnisotropic")


def _feeding_mix(node) -> bpy.types.ShaderNode:
    """The Mix Shader whose second closure ``node`` is."""
    for link in node.outputs[0].links:
        mix = link.to_node
        if mix.bl_idname == "ShaderNodeMixShader" and link.to_socket == mix.inputs[2]:
            return mix
    raise LookupError(f"{node.name} feeds no Mix Shader's second closure")


def _mix_off(tree, mix) -> None:
    """Fix a Mix Shader's factor at 0 (its first closure): Cycles drops the second and all
    that only fed it."""
    for link in list(mix.inputs[0].links):
        tree.links.remove(link)
    mix.inputs[0].default_value = 0.0


def _constant(tree, output, value) -> None:
    """Replace every link from ``output`` by the constant ``value`` at its targets."""
    for link in list(output.links):
        target = link.to_socket
        tree.links.remove(link)
        target.default_value = value if target.type in ("VECTOR", "RGBA") else value[0]


def no_relief(tree, obj) -> None:
    """The micro relief's diffuse (its normal and varied roughness linked; the physical mode's
    diffuses have a constant roughness) never mixed in."""
    relief = [
        n
        for n in tree.nodes
        if n.bl_idname == "ShaderNodeBsdfDiffuse"
        and n.inputs["Normal"].links
        and n.inputs["Roughness"].links
    ]
    for node in relief:
        _mix_off(tree, _feeding_mix(node))
    if not relief:
        raise LookupError("no relief diffuse in the group")


def no_lit_glints(tree, obj) -> None:
    """The crystals' glossy facets never mixed in."""
    glossy = [n for n in tree.nodes if n.bl_idname in GLOSSY_IDS]
    for node in glossy:
        _mix_off(tree, _feeding_mix(node))
    if not glossy:
        raise LookupError("no glossy facet in the group")


def no_thesis_terms(tree, obj) -> None:
    """Curvature and relative height read as 0 (as where the mesh lacks them): the
    in-scattering, subsurface and local-height terms fold to constants."""
    wanted = (names.ATTR_CURVATURE, names.ATTR_RELATIVE_HEIGHT)
    for node in [n for n in tree.nodes if n.bl_idname == "ShaderNodeAttribute"]:
        if node.attribute_type == "GEOMETRY" and node.attribute_name in wanted:
            _constant(tree, node.outputs["Fac"], (0.0, 0.0, 0.0))


def per_object_constants(tree, obj) -> None:
    """The object's world axes and its relief band written in as constants, as if Cycles
    had them per object (what folding every per-object value could save)."""
    matrix = obj.matrix_world.to_3x3()
    for node in list(tree.nodes):
        if node.bl_idname == "ShaderNodeVectorTransform" and not node.inputs["Vector"].links:
            axis = matrix @ Vector(node.inputs["Vector"].default_value)
            _constant(tree, node.outputs["Vector"], tuple(axis))
        elif node.bl_idname == "ShaderNodeAttribute" and node.attribute_type == "OBJECT":
            band = obj.get(node.attribute_name, obj.data.get(node.attribute_name, ()))
            _constant(tree, node.outputs["Vector"], (*band, 0.0, 0.0, 0.0)[:3])


#: variant -> (the part of the model it prices, its surgery)
SURGERY = {
    "no_relief": ("relief", no_relief),
    "no_lit_glints": ("lit_glints", no_lit_glints),
    "no_thesis_terms": ("thesis_terms", no_thesis_terms),
    "per_object_constants": ("per_object_values", per_object_constants),
}
#: variant -> (the part a user's own control switches off, the parameters that do it): what
#: the part costs a user who turns it off, to set beside its surgery's price
SWITCHES = {
    "relief_off": ("relief", {"relief_strength": 0.0}),
    "lit_glints_off": ("lit_glints", {"glint_intensity": 0.0}),
}
VARIANTS = ("principled", "reference", "snow", *SURGERY, *SWITCHES)


def prepare(scene_name: str, variant: str, size, samples: int) -> bpy.types.Object:
    """The bench scene ``scene_name`` set up for one Cycles render of ``variant``, one thread
    (an instruction count does not depend on it). Returns the snow object."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    obj = bench_shader.SCENES[scene_name](bpy, scene)
    snow_scene.configure_render(scene, "cycles", samples, tuple(size))
    scene.render.threads_mode = "FIXED"
    scene.render.threads = 1
    apply_variant(obj, variant)
    return obj


def apply_variant(obj: bpy.types.Object, variant: str) -> None:
    """Give ``obj`` (with the Snow material) the material of ``variant`` (VARIANTS)."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown variant {variant!r}: one of {', '.join(VARIANTS)}")
    if variant == "principled":
        obj.data.materials[0] = bench_shader._principled(bpy)
    elif variant == "reference":
        obj.data.materials[0] = bench_shader._reference_snow(bpy)
    elif variant in SURGERY:
        SURGERY[variant][1](shader.group_node(obj.active_material).node_tree, obj)
    elif variant in SWITCHES:
        shader.set_params(obj.active_material, SWITCHES[variant][1])


def main(args: dict) -> None:
    prepare(args["scene"], args["variant"], args["size"], args["samples"])
    with tempfile.TemporaryDirectory() as tmp:
        bpy.context.scene.render.filepath = os.path.join(tmp, "cost.png")
        bpy.ops.render.render(write_still=True)


if __name__ == "__main__":
    main(json.loads(sys.argv[1]))

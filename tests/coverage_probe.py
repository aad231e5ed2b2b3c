"""Reading the coverage factor itself from a render: every mixed material's Surface input is
fed black emission and its Snow input white emission, so a pixel's value is the mix factor
(core.ground.coverage_at), with no lighting or noise; and the patch counts of a snow mask."""

from __future__ import annotations

import bpy
import numpy as np
from render_helpers import render
from scipy import ndimage

from snow_addon.blender import compat, materials
from snow_addon.core import names


def factor_image(scene, size=(160, 90), samples=4) -> np.ndarray:
    """(h, w) the coverage factor seen by the scene's camera (top row first): 0 bare, 1 snow.
    Plain snow materials count 1, anything else (no coverage mix) 0."""
    for mat in bpy.data.materials:
        tree = mat.node_tree if compat.material_uses_nodes(mat) else None
        if tree is None:
            continue
        node = tree.nodes.get(names.COVERAGE_NODE_NAME)
        out = next((n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial"), None)
        if out is None:
            continue
        if node is None:
            snow = materials.is_snow_material(mat)
            emit = tree.nodes.new("ShaderNodeEmission")
            emit.inputs["Strength"].default_value = 1.0 if snow else 0.0
            tree.links.new(emit.outputs[0], out.inputs["Surface"])
            continue
        for socket, value in (("Surface", 0.0), ("Snow", 1.0)):
            emit = tree.nodes.new("ShaderNodeEmission")
            emit.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
            emit.inputs["Strength"].default_value = value
            tree.links.new(emit.outputs[0], node.inputs[socket])
    scene.world = None
    return render(scene, size, samples=samples)[::-1, :, 0]


def patches(mask: np.ndarray, speck: int = 20) -> tuple[float, float]:
    """(separate snow patches per 1000 px of the image, share of the snow pixels in patches
    under ``speck`` px), 8-connected."""
    labels, count = ndimage.label(mask, structure=np.ones((3, 3)))
    sizes = np.bincount(labels.ravel())[1:]
    small = float(sizes[sizes < speck].sum()) / max(float(sizes.sum()), 1.0)
    return 1000.0 * count / mask.size, small

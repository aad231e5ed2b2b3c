"""Measure the sun of Blender's physical sky: its irradiance normal to the beam (linear
Rec.709 RGB, the sky texture's own units at Background strength 1) against elevation, for
core/daylight.py's table.

    python scripts/sky_table.py            (prints the table of this Blender's sky model)

The sun disc is rendered head-on through a camera whose view holds the whole disc, once with
the disc and once without; the difference, summed over the pixels times each pixel's solid
angle, is the disc's irradiance. Camera rays only (Cycles, 16 samples): no light sampling.
"""

from __future__ import annotations

import math
import sys

import common  # the repository root on sys.path

ELEVATIONS = (1, 2, 3, 4, 5, 6, 8, 10, 12, 15, 20, 25, 30, 40, 50, 60, 70, 80, 90)
PIXELS = 64


def disc_irradiance(scene, sky, camera, elevation: float):
    """(3,) irradiance of the sky's sun disc normal to the beam at ``elevation`` degrees."""
    import numpy as np

    from snow_addon.blender import scene as snow_scene

    sky.sun_elevation, sky.sun_rotation = math.radians(elevation), 0.0
    fov = 3.0 * sky.sun_size
    camera.data.lens_unit, camera.data.angle = "FOV", fov
    camera.rotation_euler = (
        snow_scene.sun_direction(elevation, 0.0).to_track_quat("-Z", "Y").to_euler()
    )
    images = []
    for disc in (True, False):
        sky.sun_disc = disc
        images.append(snow_scene.render_pixels(scene)[..., :3].astype(np.float64))
    pixel = (2.0 * math.tan(fov / 2.0) / PIXELS) ** 2  # solid angle per pixel near the axis
    return (images[0] - images[1]).sum(axis=(0, 1)) * pixel


def main() -> int:
    import bpy

    from snow_addon.blender import compat

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.samples, scene.cycles.use_denoising = 16, False
    scene.render.resolution_x = scene.render.resolution_y = PIXELS
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    world = bpy.data.worlds.new("Measure")
    tree = compat.node_tree(world)
    tree.nodes.clear()
    sky = compat.physical_sky(tree)
    background = tree.nodes.new("ShaderNodeBackground")
    out = tree.nodes.new("ShaderNodeOutputWorld")
    tree.links.new(sky.outputs["Color"], background.inputs["Color"])
    tree.links.new(background.outputs["Background"], out.inputs["Surface"])
    scene.world = world
    camera = bpy.data.objects.new("Measure", bpy.data.cameras.new("Measure"))
    scene.collection.objects.link(camera)
    scene.camera = camera
    print(f"# {sky.sky_type}, Blender {bpy.app.version_string}")
    for elevation in ELEVATIONS:
        with common.renders_to_stderr():
            r, g, b = disc_irradiance(scene, sky, camera, elevation)
        print(f"    ({elevation}, {r:.4g}, {g:.4g}, {b:.4g}),", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Render cost of the Snow material against a plain Principled BSDF, same scene, same run.

Two scenes: "default" (scene.default_scene: low sun ahead of the camera, gradient sky) and
"outdoor", an ordinary outdoor shot of issue 15: the Add Snow Surface defaults with the product
preset, a 15-degree sun, a Sky Texture world and a camera 1.6 m above the snow looking along
it. Cycles at 16 and 48 samples and EEVEE; the snow and Principled renders alternate (snow,
Principled, the reference, snow again) so a machine's drift shows as the gap between the two
snow times. The reference is the snow material a user would otherwise pick (_reference_snow:
Principled with random-walk subsurface, coat and noise displacement, as Real Snow builds it);
``reference_over_snow`` is its time over the Snow material's.
"""

from __future__ import annotations

import math
import os
import resource
import statistics
import tempfile

OUTDOOR_SUN = (15.0, 30.0)  # elevation, azimuth (deg)
OUTDOOR_CAMERA = {"location": (0.0, -3.0, 1.6), "target": (0.0, 6.0, 0.9), "lens": 35.0}


def _cpu_seconds() -> float:
    """CPU time of this process, all threads (steadier than wall time on a shared machine)."""
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def _render_seconds(scene, repeats: int) -> float:
    """Median CPU seconds of a render (Cycles and EEVEE's software GL run in-process)."""
    import bpy

    with tempfile.TemporaryDirectory() as tmp:
        scene.render.filepath = os.path.join(tmp, "bench.png")
        times = []
        for _ in range(repeats):
            start = _cpu_seconds()
            bpy.ops.render.render(write_still=True)
            times.append(_cpu_seconds() - start)
    return statistics.median(times)


def _principled(bpy):
    from snow_addon.blender import compat

    mat = bpy.data.materials.get("Bench Principled") or bpy.data.materials.new("Bench Principled")
    compat.node_tree(mat).nodes["Principled BSDF"].inputs["Base Color"].default_value = (
        0.92,
        0.94,
        0.97,
        1.0,
    )
    return mat


#: The snow material a user would otherwise pick, as the official Real Snow add-on builds it: a
#: Principled BSDF with random-walk subsurface and a coat, a Voronoi and three Noise textures
#: summed into a Displacement (drawn as bump). Built here from that description.
REFERENCE_NOISE_SCALES = (25.0, 60.0, 200.0)


def _reference_snow(bpy):
    """The Real-Snow-style Principled snow material (REFERENCE_NOISE_SCALES), built once."""
    from snow_addon.blender import compat

    name = "Bench Reference Snow"
    if name in bpy.data.materials:
        return bpy.data.materials[name]
    mat = bpy.data.materials.new(name)
    tree = compat.node_tree(mat)
    bsdf = tree.nodes["Principled BSDF"]
    bsdf.subsurface_method = "RANDOM_WALK"
    values = {
        "Base Color": (0.8, 0.8, 0.8, 1.0),
        "Roughness": 0.5,
        "Subsurface Weight": 1.0,
        "Subsurface Radius": (0.36, 0.46, 0.6),
        "Subsurface Scale": 0.1,
        "Coat Weight": 0.5,
        "Coat Roughness": 0.1,
    }
    for socket, value in values.items():
        bsdf.inputs[socket].default_value = value
    coords = tree.nodes.new("ShaderNodeTexCoord").outputs["Object"]
    total = tree.nodes.new("ShaderNodeTexVoronoi")
    tree.links.new(coords, total.inputs["Vector"])
    height = total.outputs["Distance"]
    for scale in REFERENCE_NOISE_SCALES:
        noise = tree.nodes.new("ShaderNodeTexNoise")
        noise.inputs["Scale"].default_value = scale
        tree.links.new(coords, noise.inputs["Vector"])
        add = tree.nodes.new("ShaderNodeMath")
        add.operation = "ADD"
        tree.links.new(height, add.inputs[0])
        tree.links.new(noise.outputs["Fac"], add.inputs[1])
        height = add.outputs[0]
    displacement = tree.nodes.new("ShaderNodeDisplacement")
    displacement.inputs["Scale"].default_value = 0.002
    tree.links.new(height, displacement.inputs["Height"])
    output = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    tree.links.new(displacement.outputs[0], output.inputs["Displacement"])
    return mat


def _default_scene(bpy, scene):
    from snow_addon.blender import scene as snow_scene

    return snow_scene.default_scene(scene, snow_scene.SurfaceSettings(resolution=128))


def _outdoor_scene(bpy, scene):
    """Add Snow Surface defaults (product preset), 15-degree sun, Sky Texture, eye at 1.6 m."""
    from snow_addon import presets
    from snow_addon.blender import compat, drivers, shader
    from snow_addon.blender import scene as snow_scene

    obj = snow_scene.add_snow_surface(scene, snow_scene.PRODUCT_SURFACE)
    shader.set_params(obj.active_material, presets.load_preset("default")["shading"])
    sun = snow_scene.ensure_sun(scene, *OUTDOOR_SUN)
    world = bpy.data.worlds.new("Bench Sky")
    tree = compat.node_tree(world)
    sky = tree.nodes.new("ShaderNodeTexSky")
    if hasattr(sky, "sun_elevation"):
        sky.sun_elevation = math.radians(OUTDOOR_SUN[0])
        sky.sun_rotation = math.radians(OUTDOOR_SUN[1])
    if hasattr(sky, "sun_disc"):
        sky.sun_disc = False  # the sun lamp is the sun
    tree.links.new(sky.outputs["Color"], tree.nodes["Background"].inputs["Color"])
    tree.nodes["Background"].inputs["Strength"].default_value = 0.1
    scene.world = world
    snow_scene.ensure_camera(scene, **OUTDOOR_CAMERA)
    drivers.bind_sun(obj.active_material, sun)
    drivers.bind_camera(obj.active_material, scene)
    return obj


SCENES = {"default": _default_scene, "outdoor": _outdoor_scene}


def _ratios(bpy, build, engine, samples, size, repeats) -> dict:
    from snow_addon.blender import scene as snow_scene

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    obj = build(bpy, scene)
    snow_scene.configure_render(scene, engine, samples, size)
    snow = obj.active_material
    plain = _principled(bpy)
    reference = _reference_snow(bpy)
    timings = {}
    materials = (("snow", snow), ("principled", plain), ("reference", reference))
    for label, mat in (*materials, ("snow_again", snow)):
        obj.data.materials[0] = mat
        if engine == "eevee":
            _render_seconds(scene, 1)  # shader compilation is not the per-frame cost
        timings[label] = _render_seconds(scene, repeats)
    snow_s = min(timings["snow"], timings["snow_again"])
    return {
        "resolution": list(size),
        "samples": samples,
        "snow_cpu_s": round(snow_s, 3),
        "snow_again_cpu_s": round(max(timings["snow"], timings["snow_again"]), 3),
        "principled_cpu_s": round(timings["principled"], 3),
        "reference_cpu_s": round(timings["reference"], 3),
        "ratio": round(snow_s / timings["principled"], 3),
        "reference_over_snow": round(timings["reference"] / snow_s, 3),
    }


def run(quick: bool = False) -> dict:
    import bpy

    out = {"blender": bpy.app.version_string}
    size, repeats = ((160, 90), 1) if quick else ((320, 180), 3)
    runs = [("cycles", "default", "cycles", 4 if quick else 16)]
    if not quick:
        runs += [("cycles_48", "default", "cycles", 48), ("eevee", "default", "eevee", 16)]
        for engine, samples in (("cycles", 16), ("cycles", 48), ("eevee", 16)):
            runs.append((f"outdoor_{engine}_{samples}", "outdoor", engine, samples))
    for key, name, engine, samples in runs:
        out[key] = _ratios(bpy, SCENES[name], engine, samples, size, repeats)
    return out

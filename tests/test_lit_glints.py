"""Lit glints: sparkles are the lights' reflections in ice facets (issue 15).

Every look but the Thesis preset lights its glints with a specular closure, so Cycles shadows
them, colours and scales them with each lamp, and the snow returns no more light than its
albedo. Renders are tiny Cycles CPU frames (orthographic, black world unless said).
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from mathutils import Vector  # noqa: E402
from render_helpers import camera, flat_grid, render, render_eevee  # noqa: E402

from snow_addon import presets  # noqa: E402
from snow_addon.blender import compat, drivers, shader  # noqa: E402
from snow_addon.core import params  # noqa: E402

#: Glitter that makes many single-pixel sparkles at 4 cm pixels: grains of 5 mm (facets of
#: 9 mm, a few per cell of the pixel's level: core.sparkle), facets flat to 10 degrees (many
#: mirror a light) and a gain that makes each sparkle far brighter than the snow beside it.
SPARKLY = {
    "grain_radius": 5e-3,
    "glint_angle": math.radians(10.0),
    "glint_intensity": 30.0,
    "relief_strength": 0.0,
    "prism_share": 0.0,
    "k_ss": 0.0,
}
#: Every built-in preset but Thesis (whose glints are the thesis's unlit stylisation).
LIT_PRESETS = sorted(name for name in presets.builtin_presets() if name != "thesis")


def _direction(elevation, azimuth):
    e, a = math.radians(elevation), math.radians(azimuth)
    return np.array((math.cos(e) * math.sin(a), math.cos(e) * math.cos(a), math.sin(e)))


def _world(scene, strength=0.0, colour=(1.0, 1.0, 1.0)):
    scene.world = bpy.data.worlds.new("W")
    background = compat.node_tree(scene.world).nodes["Background"]
    background.inputs["Strength"].default_value = strength
    background.inputs["Color"].default_value = (*colour, 1.0)


def _lamp(scene, kind, direction=None, location=(0.0, 0.0, 0.0), energy=1.0, colour=(1, 1, 1)):
    """A lamp; a sun points from ``direction``, a spot at ``location`` towards ``direction``."""
    lamp = bpy.data.objects.new(kind, bpy.data.lights.new(kind, kind))
    lamp.data.energy, lamp.data.color = energy, colour
    if kind == "SUN":
        lamp.data.angle = math.radians(0.53)
    lamp.location = location
    lamp.rotation_euler = Vector(direction).to_track_quat("Z", "Y").to_euler()
    scene.collection.objects.link(lamp)
    return lamp


def _snow_plane(scene, settings, size=4.0, sun=(0.0, -0.9, 0.44)):
    obj = flat_grid(scene, n=4, size=size)
    mat = shader.ensure_material()
    obj.data.materials.append(mat)
    shader.set_params(mat, settings)
    sun = np.asarray(sun, dtype=float)
    shader.group_node(mat).inputs["Sun Direction"].default_value = tuple(sun / np.linalg.norm(sun))
    return obj, mat


def _box(scene, size=0.6):
    """A black box on the plane that casts a shadow but is not seen by the camera."""
    bpy.ops.mesh.primitive_cube_add(size=size, location=(0.0, 0.0, size / 2))
    box = bpy.context.active_object
    box.visible_camera = False
    black = bpy.data.materials.new("Black")
    compat.node_tree(black).nodes["Principled BSDF"].inputs["Base Color"].default_value = (
        0.0,
        0.0,
        0.0,
        1.0,
    )
    compat.node_tree(black).nodes["Principled BSDF"].inputs["Roughness"].default_value = 1.0
    box.data.materials.append(black)  # facets in the shadow would mirror a lit wall
    return box


def _glints(scene, mat, size=(96, 96)):
    """(The image with glints minus the image without, the image without): sparkle light and
    the snow body, same seed."""
    with_glints = render(scene, size=size)[..., :3]
    gain = shader.get_params(mat)["glint_intensity"]
    shader.set_params(mat, {"glint_intensity": 0.0})
    body = render(scene, size=size)[..., :3]
    shader.set_params(mat, {"glint_intensity": gain})
    return with_glints - body, body


def _sparkles(glint, body):
    """Pixels whose glint light is more than twice the snow body's there and half the median
    body's in the light (facets in a shadow still mirror the lit snow around, a little)."""
    lum, base = glint.sum(axis=-1), body.sum(axis=-1)
    return lum > np.maximum(2.0 * base, 0.5 * np.median(base[base > 0]))


def _shadow_ratio(glint, body):
    """Sparkles per pixel (per m^2: orthographic) where the light is blocked, over those in
    the light; and the count in the light."""
    lit = body.sum(axis=-1)
    sunny = lit > 0.5 * np.median(lit[lit > 0])
    dark = lit < 1e-4 * lit.max()
    sparkles = _sparkles(glint, body)
    assert dark.sum() > 300 and sunny.sum() > 1000  # both regions are large
    return sparkles[dark].mean() / sparkles[sunny].mean(), int(sparkles[sunny].sum())


def _sun_glints(blank, energy=1.0, colour=(1.0, 1.0, 1.0), values=SPARKLY, box=False):
    """A 4 m snow plane with ``values`` under a sun 25 degrees up from -y, black world, seen
    from above (orthographic, 4 m); ``box``: a black box casting its shadow towards +y.
    Returns (material, sun lamp)."""
    sun = _direction(25.0, 180.0)
    _world(blank)
    _, mat = _snow_plane(blank, values, sun=sun)
    lamp = _lamp(blank, "SUN", sun, energy=energy, colour=colour)
    if box:
        _box(blank)
    camera(blank, (0.0, 0.0, 1.0), ortho_scale=4.0)
    return mat, lamp


def test_no_sparkles_in_a_boxs_cast_shadow(blank):
    mat, _ = _sun_glints(blank, box=True)
    ratio, count = _shadow_ratio(*_glints(blank, mat))
    print(f"sun: {count} sparkles in the sun, shadow/sun {ratio:.4f}")
    assert count >= 50  # the sunny snow sparkles
    assert ratio <= 0.01


def test_thesis_glints_do_sparkle_in_the_shadow(blank):
    """The same scene with the Thesis glints: the shadow test above can fail."""
    thesis = {
        **SPARKLY,
        **{"thesis_glints": 1.0, "half_vector_rule": 1.0, "glint_intensity": 60},
        **{"crystal_density": 5000.0, "crystal_lod": 0.0},  # the thesis's crystals
    }
    mat, _ = _sun_glints(blank, values=thesis, box=True)
    ratio, count = _shadow_ratio(*_glints(blank, mat))
    print(f"thesis: {count} sparkles in the sun, shadow/sun {ratio:.4f}")
    assert ratio > 0.5


def test_a_spot_lamp_alone_makes_glints_and_its_shadow_removes_them(blank):
    _world(blank)
    _, mat = _snow_plane(blank, SPARKLY, sun=(0.0, 0.0, -1.0))  # "Sun Direction" below: unused
    spot = _lamp(blank, "SPOT", (0.0, -0.5, 1.0), location=(0.0, -1.2, 2.4), energy=300.0)
    spot.data.spot_size, spot.data.spot_blend = math.radians(120.0), 0.0
    _box(blank)
    camera(blank, (0.0, 0.0, 1.0), ortho_scale=4.0)
    ratio, count = _shadow_ratio(*_glints(blank, mat))
    print(f"spot: {count} sparkles in the light, shadow/light {ratio:.4f}")
    assert count >= 50
    assert ratio <= 0.01


def test_glint_energy_follows_the_sun_strength(blank):
    mat, lamp = _sun_glints(blank)
    glint, body = _glints(blank, mat, size=(48, 48))
    lamp.data.energy = 4.0
    glint4, _ = _glints(blank, mat, size=(48, 48))
    sparkles = _sparkles(glint, body)
    assert sparkles.sum() >= 10
    ratio = glint4[sparkles].sum() / glint[sparkles].sum()
    assert ratio == pytest.approx(4.0, rel=0.05)


def test_a_red_sun_makes_red_glints(blank):
    mat, _ = _sun_glints(blank, colour=(1.0, 0.0, 0.0))
    glint, body = _glints(blank, mat, size=(48, 48))
    sparkles = _sparkles(glint, body)
    assert sparkles.sum() >= 10
    red, green, blue = glint[sparkles].sum(axis=0)
    assert red > 0 and green <= 1e-3 * red and blue <= 1e-3 * red


@pytest.mark.parametrize("preset", ["default", "calibrated", "low_sun_glitter"])
def test_night_is_black(blank, preset):
    """World and lamps off: nothing shines (the Thesis glints would)."""
    _world(blank, 0.0)
    _snow_plane(blank, presets.load_preset(preset)["shading"])
    camera(blank, _direction(30.0, 0.0), ortho_scale=4.0)
    assert render(blank, size=(32, 32), samples=4)[..., :3].max() <= 1e-6


def _preset_values(name, mode):
    return {**params.defaults(), **presets.load_preset(name)["shading"], "physical_mode": mode}


@pytest.mark.parametrize("mode", [0.0, 1.0])
@pytest.mark.parametrize("preset", LIT_PRESETS)
def test_white_furnace(blank, preset, mode):
    """A sphere in a uniform white world: no pixel's mean brighter than the albedo."""
    # Sun BRF off: with no sun its factor would reshape the sky by the socket's Sun Direction
    # (+-5 % on a sphere, energy kept: tests/test_snow_brf.py measures the skylight)
    values = {**_preset_values(preset, mode), "sun_brf": 0.0}
    bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=16, radius=1.0)
    bpy.ops.object.shade_smooth()
    mat = shader.ensure_material()
    bpy.context.object.data.materials.append(mat)
    shader.set_params(mat, values)
    _world(blank, 1.0)
    camera(blank, (0.0, -1.0, 0.0), distance=5.0, ortho_scale=1.4)  # the sphere fills the frame
    rgb = render(blank, size=(16, 16), samples=16)[..., :3].reshape(-1, 3)
    mean, error = rgb.mean(axis=0), rgb.std(axis=0) / math.sqrt(len(rgb))
    albedo = np.asarray(values["snow_albedo" if mode else "base_color"])
    print(f"furnace {preset} mode {mode}: {mean.round(3)} albedo {albedo}")
    assert np.all(mean <= albedo + 3 * error + 1e-3)


#: Gauss-Legendre nodes and weights of cos(view zenith) on [0, 1], and view azimuths from the
#: sun's (0 = towards the sun) with trapezoid weights over [0, pi] (the set-up is mirror
#: symmetric about the sun's plane).
MU = (0.5 - 0.5 * math.sqrt(0.6), 0.5, 0.5 + 0.5 * math.sqrt(0.6))
MU_WEIGHTS = (5.0 / 18.0, 8.0 / 18.0, 5.0 / 18.0)
AZIMUTHS = (0.0, 45.0, 90.0, 135.0, 180.0)


def _hemisphere_reflectance(blank, values, sun_zenith=30.0):
    """(1 / pi) integral of the reflectance factor pi L / (E cos SZA) cos(view) over the views:
    a flat plane under a sun of irradiance 1, black world, orthographic views."""
    sun = _direction(90.0 - sun_zenith, 0.0)
    _world(blank)
    _, mat = _snow_plane(blank, values, size=40.0, sun=sun)
    _lamp(blank, "SUN", sun, energy=1.0)
    cam = camera(blank, (0.0, 0.0, 1.0), distance=10.0, ortho_scale=2.0)
    drivers.bind_camera(mat, blank)
    total = 0.0
    d_phi = math.pi / (len(AZIMUTHS) - 1)
    for mu, w_mu in zip(MU, MU_WEIGHTS, strict=True):
        for i, azimuth in enumerate(AZIMUTHS):
            v = _direction(math.degrees(math.asin(mu)), azimuth)
            cam.location = Vector(10.0 * v)
            cam.rotation_euler = Vector(-v).to_track_quat("-Z", "Y").to_euler()
            radiance = render(blank, size=(24, 24), samples=4)[..., :3].mean()
            w_phi = d_phi * (0.5 if i in (0, len(AZIMUTHS) - 1) else 1.0)
            total += 2.0 * w_mu * w_phi * radiance * mu  # both halves of the azimuth circle
    return total / math.cos(math.radians(sun_zenith))


def test_hemisphere_reflectance_of_a_lambertian_plane_is_its_albedo(blank):
    """The quadrature itself: a white Lambertian (no glints, no micro-occlusion) reads 1."""
    flat = {"base_color": (1.0, 1.0, 1.0), "rough_diffuse": 0.0, "roughness_noise": 0.0}
    values = {**flat, "glint_intensity": 0.0, "relief_strength": 0.0, "crystal_share": 0.0}
    reflectance = _hemisphere_reflectance(blank, values)
    print(f"hemisphere white lambertian: {reflectance:.3f}")
    assert reflectance == pytest.approx(1.0, abs=0.01)


@pytest.mark.parametrize("mode", [0.0, 1.0])
@pytest.mark.parametrize("preset", LIT_PRESETS)
def test_hemisphere_reflectance_is_at_most_one(blank, preset, mode):
    """The issue's flat-plane set-up (sun zenith 30): the emission glints read 1.148."""
    reflectance = _hemisphere_reflectance(blank, _preset_values(preset, mode))
    print(f"hemisphere {preset} mode {mode}: {reflectance:.3f}")
    assert reflectance <= 1.0


def _glossy_car(scene, location):
    """A polished metal ball: a bright specular highlight of the sun, and no snow AOV."""
    bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=16, radius=0.35, location=location)
    bpy.ops.object.shade_smooth()
    car = bpy.context.active_object
    paint = bpy.data.materials.new("Car Paint")
    bsdf = compat.node_tree(paint).nodes["Principled BSDF"]
    bsdf.inputs["Metallic"].default_value = 1.0
    bsdf.inputs["Roughness"].default_value = 0.3
    car.data.materials.append(paint)
    return car


def _silhouette(scene, obj, image):
    """The pixels of ``image`` where the camera sees ``obj`` (1 sample, filter width 1)."""
    obj.visible_camera = False
    hidden = render(scene, size=image.shape[1::-1])[..., :3]
    obj.visible_camera = True
    return np.abs(hidden - image).sum(-1) > 1e-4


def _compositor_output(scene, make):
    """Render with ``make(tree, render_layers)`` linked to the compositor's output."""
    tree = compat.compositor_tree(scene)
    rl = next(n for n in tree.nodes if n.bl_idname == "CompositorNodeRLayers")
    tree.links.new(make(tree, rl), compat.compositor_output_socket(tree))
    return render(scene, size=(96, 96))[..., :3]


def test_bloom_comes_from_the_lit_glints_of_the_snow_only(blank):
    """Bloom = the reference bloom of Glint Mask x glossy light x glossy colour: lit sparkles
    bloom, a glossy ball and a bright emissive plane in the same frame give it nothing."""
    from snow_addon.blender import compositor
    from snow_addon.core import bloom

    mat, _ = _sun_glints(blank)
    car = _glossy_car(blank, (1.2, 1.2, 0.35))
    bpy.ops.mesh.primitive_plane_add(size=0.5, location=(-1.2, -1.2, 0.05))
    lamp_mat = bpy.data.materials.new("Lamp")  # a green light panel (white sparkles: no prisms)
    panel = compat.node_tree(lamp_mat).nodes["Principled BSDF"]
    panel.inputs["Base Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    panel.inputs["Emission Color"].default_value = (0.0, 1.0, 0.0, 1.0)
    panel.inputs["Emission Strength"].default_value = 50.0
    panel = bpy.context.active_object
    panel.data.materials.append(lamp_mat)
    blank.cycles.filter_width = 1.0
    compositor.setup_bloom(blank, size_scale=6.0, threshold=0.0)
    settings = compositor.bloom_params(blank)
    bloomed = render(blank, size=(96, 96))[..., :3]
    compositor.remove_bloom(blank)
    plain = render(blank, size=(96, 96))[..., :3]
    seen, lamp = (_silhouette(blank, obj, plain) for obj in (car, panel))

    def glossy(tree, rl, masked=True):
        light = compat.new_compositor_mix(tree, "MULTIPLY")
        tree.links.new(compat.render_pass_output(rl, "GlossDir"), light.a)
        tree.links.new(compat.render_pass_output(rl, "GlossCol"), light.b)
        if not masked:
            return light.result
        mask = compat.new_compositor_mix(tree, "MULTIPLY")
        tree.links.new(light.result, mask.a)
        tree.links.new(rl.outputs[compositor.GLINT_LIT_AOV], mask.b)
        return mask.result

    source = _compositor_output(blank, glossy)
    everything = _compositor_output(blank, lambda tree, rl: glossy(tree, rl, masked=False))
    assert seen.sum() >= 50 and everything[seen].max() > 1.0  # a bright glossy highlight
    assert source[seen].max() == 0.0  # ... that is not snow
    assert lamp.sum() >= 20 and plain[lamp].max() > 40.0 and source[lamp].max() == 0.0
    sparkles = _sparkles(*_glints(blank, mat))
    assert source.sum(-1)[sparkles].min() > 0.0  # every lit sparkle is in the bloom's source
    added = bloomed - plain
    expected = bloom.bloom(source, 96, **settings)
    assert expected.max() > 0.1
    assert np.abs(added - expected).max() < 0.02 * expected.max()


@pytest.mark.skipif(not os.environ.get("SNOW_TEST_EEVEE"), reason="EEVEE renders take ~1 min")
def test_eevee_shadows_and_colours_the_glints(blank):
    mat, _ = _sun_glints(blank, colour=(1.0, 0.2, 0.2), box=True)
    with_glints = render_eevee(blank, (96, 96))
    shader.set_params(mat, {"glint_intensity": 0.0})
    body = render_eevee(blank, (96, 96))
    glint = with_glints - body
    ratio, count = _shadow_ratio(glint, body)
    print(f"eevee: {count} sparkles in the sun, shadow/sun {ratio:.4f}")
    assert count >= 50 and ratio <= 0.01
    red, green, blue = glint[_sparkles(glint, body)].sum(axis=0)
    assert green < 0.3 * red and blue < 0.3 * red  # the lamp's colour (0.2 of red)

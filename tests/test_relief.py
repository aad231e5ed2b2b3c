"""The shader's micro relief carries the snow texture the mesh leaves to it (issue 19).

Truth: the measured texture spectrum of core.snowfield (Fassnacht et al. 2009 exponents) for
the band's RMS height, and for the rendered relief the fBm's own sums: octave i has
amplitude r^i (r = 2^-H), so the octaves a pixel resolves keep the share
sum_{i<=D} r^2i / sum_{i<=N} r^2i of the band's variance and the variogram rises as lag^2H.
"""

from __future__ import annotations

import numpy as np
import pytest

from snow_addon.core import roughness, snowfield


def test_the_relief_fit_follows_the_measured_texture():
    a, b = snowfield.relief_fit()
    for w in np.geomspace(*snowfield.RELIEF_FIT_RANGE, 9):
        assert a * w**b == pytest.approx(snowfield.relief_rms(w), rel=0.06), w
    # the band of a surface is the relief_rms of its handover wavelength
    s = snowfield.FieldSettings(kind="wind_packed")
    band = snowfield.shader_band(s)
    assert band.rms == pytest.approx(snowfield.relief_rms(band.wavelength_max))
    # longer bands hold more of the texture, and never more than all of it
    full = snowfield.DEFAULTS["fresh"][2] / snowfield.rr_per_rms()
    assert snowfield.relief_rms(0.05) < snowfield.relief_rms(0.2) < full


bpy = pytest.importorskip("bpy")

from render_helpers import camera, flat_grid, render  # noqa: E402

from snow_addon.blender import scene as snow_scene  # noqa: E402
from snow_addon.blender import shader  # noqa: E402
from snow_addon.core import names  # noqa: E402

SIZE, PIXELS = 4.0, 384  # a 4 m patch, 1.04 cm pixels


def _relief_map(scene, band=None, scale=1.0, values=None, footprint=SIZE / PIXELS, size=SIZE):
    """The relief height (m) of a flat ``size`` m patch seen from above, through debug term
    "relief"; ``footprint``: the pixel width (m) the shader is told. The material stays on the
    patch, its debug term set."""
    obj = flat_grid(scene, n=2, size=size / scale)
    obj.scale = (scale, scale, scale)
    if band is not None:
        obj.data[names.RELIEF_BAND_KEY] = band
    mat = shader.ensure_material()
    obj.data.materials.append(mat)
    shader.set_params(mat, values or {})
    node = shader.group_node(mat)
    node.inputs[names.SOCKET_PIXEL_FOOTPRINT].default_value = (0.0, footprint, 0.0)
    camera(scene, (0.0, 0.0, 1.0), distance=5.0, ortho_scale=size)
    scene.render.filter_size = 0.01
    shader.set_debug(mat, "relief")
    img = render(scene, size=(PIXELS, PIXELS), samples=1)[..., 0]
    return (img - 0.5) / shader.RELIEF_DEBUG_PER_M


def _resolved_rms(rms, longest, footprint=SIZE / PIXELS):
    """RMS of the band's fBm keeping the octaves wider than shader.RELIEF_PIXELS and the
    crossover."""
    r2 = snowfield.RELIEF_ROUGHNESS**2
    seen = np.log2(longest / max(shader.RELIEF_PIXELS * footprint, snowfield.CROSSOVER))
    octaves = np.log2(longest / snowfield.TEXTURE_INNER)
    return rms * np.sqrt((1 - r2 ** (seen + 1)) / (1 - r2 ** (octaves + 1)))


def test_the_rendered_relief_has_the_bands_height_and_fractal_slope(blank):
    longest, rms = 0.25, 0.002
    h = _relief_map(blank, band=(longest, rms))
    assert np.std(h) == pytest.approx(_resolved_rms(rms, longest), rel=0.12)
    dx = SIZE / PIXELS
    lags = np.array([4.0, 5.0, 6.0, 8.0, 10.0]) * dx  # between the finest and longest wave
    gamma = roughness.variogram(h[:192, :192], dx, 0.0, lags)
    slope = np.polyfit(np.log(lags), np.log(gamma), 1)[0]
    assert slope == pytest.approx(2 * snowfield.HURST_LARGE, abs=0.25)


def test_relief_strength_scales_it_and_no_band_takes_relief_scale_and_the_fit(blank):
    h = _relief_map(blank, values={"relief_scale": 4.0, "relief_strength": 2.0})
    a, b = snowfield.relief_fit()
    longest = 1.0 / 4.0
    assert np.std(h) == pytest.approx(2.0 * _resolved_rms(a * longest**b, longest), rel=0.12)


def test_a_scaled_surface_scales_its_band(blank):
    """The band is in object units: a surface scaled 2x has twice the waves and heights."""
    near = _relief_map(blank, band=(0.125, 0.001), scale=2.0)
    assert np.std(near) == pytest.approx(_resolved_rms(0.002, 0.25), rel=0.12)


def test_a_snow_surface_hands_its_band_to_the_shader(blank):
    typed = snow_scene.SurfaceSettings(surface_type="melt", resolution=64, size=4.0)
    obj = snow_scene.add_snow_surface(blank, typed)
    band = snowfield.shader_band(snow_scene.field_settings(typed))
    assert tuple(obj.data[names.RELIEF_BAND_KEY]) == pytest.approx((band.wavelength_max, band.rms))
    assert band.wavelength_max == pytest.approx(snowfield.HANDOVER * 4.0 / 63)
    snow_scene.rebuild_surface(obj, snow_scene.SurfaceSettings(surface_type="thesis"))
    assert names.RELIEF_BAND_KEY not in obj.data  # the thesis field: the material's relief


def test_the_shading_normal_is_the_normal_of_the_relief_height(blank):
    """Round trip: the relief's shading normal (debug "normal") is the normal of its own
    height map (debug "relief"), n = (-dh/dx, -dh/dy, 1) normalised, differenced in numpy
    (1 m patch, 2 mm pixels; the shader told 1 cm pixels, so its finest wave is 4 cm: the
    central difference keeps 99 % of that wave's slope)."""
    size = 1.0
    h = _relief_map(blank, band=(0.25, 0.002), footprint=0.01, size=size)
    shader.set_debug(bpy.data.materials[shader.MATERIAL_NAME], "normal")
    n = render(blank, size=(PIXELS, PIXELS), samples=1)[..., :3] * 2.0 - 1.0
    # the image's axes in the world: columns along the camera's x, rows (bottom first) its y
    axes = np.array(blank.camera.matrix_world.to_3x3()).T[:2]
    along = n @ axes.T  # the normal's components along the image's columns and rows
    d_row, d_col = np.gradient(h, size / PIXELS)
    expected = np.stack([-d_col, -d_row, np.ones_like(h)], axis=-1)
    expected /= np.linalg.norm(expected, axis=-1, keepdims=True)
    inner = (slice(2, -2), slice(2, -2))  # np.gradient's one-sided edges left out
    for axis in (0, 1):
        got, want = along[inner][..., axis].ravel(), expected[inner][..., axis].ravel()
        assert np.std(want) > 0.02  # a relief that tilts the normal at all
        assert np.corrcoef(got, want)[0, 1] > 0.97
        assert np.polyfit(want, got, 1)[0] == pytest.approx(1.0, abs=0.08)
    assert np.linalg.norm(n, axis=-1) == pytest.approx(1.0, abs=0.01)

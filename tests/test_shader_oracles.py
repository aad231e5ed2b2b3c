"""The shader's terms against truths the renderer did not produce: the probe mesh's known k at
each pixel's position (not k read back from the shader), and the share of sparkling crystals
of facing vectors uniform on the hemisphere (an analytic solid angle)."""

from __future__ import annotations

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from render_helpers import camera, flat_grid, render  # noqa: E402

from snow_addon.blender import shader  # noqa: E402
from snow_addon.core import model, params  # noqa: E402

SIZE = 32
SCALE = 1.8  # ortho scale: the image spans [-0.9, 0.9]^2 of the 2 x 2 m probe


def _known_k_probe(scene, n=17):
    """A grid whose vertex k is x + 0.1 y (no vertex is clipped: |x + 0.1 y| <= 1.1 only at
    the corners, outside the image), so k is linear and exact across every triangle."""
    axis = np.linspace(-1.0, 1.0, n)
    xx, yy = np.meshgrid(axis, axis)
    obj = flat_grid(scene, n=n, k=np.clip(xx + 0.1 * yy, -1.0, 1.0).ravel())
    mat = shader.ensure_material()
    obj.data.materials.append(mat)
    cam = camera(scene, (0.0, 0.0, 1.0), ortho_scale=SCALE)
    scene.cycles.filter_width = 0.01  # the one sample per pixel lands on its centre
    centres = (np.arange(SIZE) + 0.5) / SIZE * SCALE - SCALE / 2
    u, v = np.meshgrid(centres, centres)  # camera-plane coordinates; image row 0 is v < 0
    m = np.array(cam.matrix_basis)  # where each pixel's ray meets z = 0 (straight down)
    x = m[0, 0] * u + m[0, 1] * v + m[0, 3]
    y = m[1, 0] * u + m[1, 1] * v + m[1, 3]
    return mat, np.clip(x + 0.1 * y, -1.0, 1.0)


def _term(scene, mat, term):
    shader.set_debug(mat, term)
    return render(scene, size=(SIZE, SIZE))[..., :3]


def test_k_in_the_shader_is_the_meshs_k(blank):
    """The debug k, (k + 1) / 2, against the probe's k at each pixel centre: within 1e-4
    (measured 4e-7), where a sign flip or a rescale of snow_curvature moves it by 0.1 or more
    (|k| >= 0.2 on most of the image)."""
    mat, k = _known_k_probe(blank)
    got = _term(blank, mat, "k")[..., 0] * 2.0 - 1.0
    assert np.abs(k).max() > 0.8 and (np.abs(k) > 0.2).mean() > 0.7
    assert np.abs(got - k).max() < 1e-4


@pytest.mark.parametrize("settings", [{}, {"mu": 0.3, "sigma": 0.02, "epsilon": -0.1}])
def test_in_scattering_of_the_known_k(blank, settings):
    mat, k = _known_k_probe(blank)
    shader.set_params(mat, settings)
    full = {**params.defaults(), **settings}
    want = model.in_scattering(
        k, full["mu"], full["sigma"], full["epsilon"], full["floor"], full["relative_suppression"]
    )
    got = _term(blank, mat, "in_scattering")
    assert np.abs(got - want[..., None]).max() < 1e-3


def test_subsurface_of_the_known_k(blank):
    """The sun 160 degrees from V (behind the snow): I_ss = K_ss sin(80 deg)^12 |k| = 1.66 |k|
    on k < 0, 0 on k >= 0."""
    mat, k = _known_k_probe(blank)
    sun = np.array((0.0, math.sin(math.radians(160.0)), math.cos(math.radians(160.0))))
    shader.group_node(mat).inputs["Sun Direction"].default_value = sun
    got = _term(blank, mat, "subsurface")[..., 0]
    want = 2.0 * math.sin(math.radians(80.0)) ** 12 * np.where(k < 0, -k, 0.0)
    assert want.max() > 1.0
    assert np.abs(got - want).max() < 1e-3


def test_share_of_sparkling_crystals_is_the_cones_solid_angle(blank):
    """Facing vectors uniform on the hemisphere: the mean thesis-rule weight over crystals is
    (1 - cos c) / 2 (the ramp's mean over a cone of solid angle 2 pi (1 - cos c)), 0.0302 for
    c = 20 degrees. 64 x 64 pixels, one crystal each (cells of 1.8 cm, pixels of 5 cm): the
    standard error of the mean is about 7 %, the tolerance 25 %; a facing vector uniform on
    the sphere (half of them below the surface) halves the share, a cosine-weighted one
    doubles it (near the normal), one tied to the normal gives 0."""
    obj = flat_grid(blank, n=4, size=4.0)
    mat = shader.ensure_material()
    obj.data.materials.append(mat)
    view = np.array((0.0, -0.5, 0.866))  # 60 degrees above the surface: the cone clears it
    camera(blank, view, ortho_scale=3.0)
    shader.group_node(mat).inputs["Sun Direction"].default_value = (0.0, 0.9, 0.436)
    cone = math.radians(20.0)
    shader.set_params(
        mat,
        {
            "glint_angle": cone,
            "crystal_density": 3000.0,
            "crystal_share": 1.0,
            "relief_strength": 0.0,
            "crystal_lod": 0.0,
            "thesis_glints": 1.0,  # the crystals and cone of Stylized Sparkles
        },
    )
    shader.set_debug(mat, "crystal")
    mask = render(blank, size=(64, 64))[..., 0]
    want = (1.0 - math.cos(cone)) / 2.0
    assert mask.mean() == pytest.approx(want, rel=0.25)


def test_physical_snow_without_facets_is_lambertian_to_half_a_percent(blank):
    """test_physical's flat-snow check to half a percent: with no facet that can sparkle
    ("Crystal Share" 0, core.sparkle) the physical snow is Burley's, which keeps the albedo:
    radiance = albedo E cos / pi (measured 16 samples: the sun is a near-delta light)."""
    import test_physical as tp

    albedo = (0.9, 0.6, 0.3)
    flat = {"snow_albedo": albedo, "crystal_share": 0.0, "prism_share": 0.0}
    _, _v, light = tp._scene(blank, flat)
    got = render(blank, size=(16, 16), samples=16)[..., :3].reshape(-1, 3).mean(axis=0)
    assert got == pytest.approx(np.array(albedo) * light[2] / math.pi, rel=5e-3)

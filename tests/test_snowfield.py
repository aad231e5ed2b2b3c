"""core.roughness against analytic fields, core.snowfield's types against published snow
roughness, and the mesh / shader handover (no Blender needed).

Published ranges (cited in core.snowfield and core.roughness):
- Fassnacht, Williams and Corrao 2009 (Ecological Complexity 6, 221-229): RR about 2 mm in the
  accumulation season, about 4 mm in melt; profile D 1.60-1.77 below 1 cm, 1.53-1.56 above;
  rougher along the wind where dunes are.
- Lacroix et al. 2008 (J. Glaciol. 54, 753-762): RMS 0.5-9.2 mm of the 4-50 cm wavelengths.
- Sun cups quasi-periodic at 20-80 cm, 2-50 cm deep (Post and LaChapelle 1971; Herzfeld et al.
  2003; Rhodes et al. 1987); sastrugi ridges along the wind with the steep edge facing it
  (AMS Glossary; Kochanski et al. 2019), several cm to 1 m high (Gray and Male 2004); snow
  ripples with steeper lee faces (Cornish 1914).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats as scipy_stats
from stages import run_stages

from snow_addon.core import roughness, snowfield, terrain

WIND = 30.0  # degrees: off the grid axes, so the anisotropy is not a grid artefact


def fbm(n, dx, hurst, seed):
    """Isotropic fBm with profile Hurst exponent ``hurst`` (2-D power k^-(2 + 2H))."""
    k = 2 * np.pi * np.hypot(*np.meshgrid(np.fft.fftfreq(n, dx), np.fft.fftfreq(n, dx)))
    amp = np.zeros_like(k)
    amp[k > 0] = k[k > 0] ** -(1 + hurst)
    white = np.random.default_rng(seed).standard_normal((n, n))
    return np.fft.ifft2(np.fft.fft2(white) * amp).real


def wave(n, dx, wavelength, amplitude=1.0, harmonic=0.0):
    """Rows of cos(2 pi x / L) + harmonic cos(4 pi x / L), constant along y."""
    x = np.arange(n) * dx * 2 * np.pi / wavelength
    return np.tile(amplitude * (np.cos(x) + harmonic * np.cos(2 * x)), (n, 1))


def seam_ratio(h):
    """RMS second difference across the wrap seam over the largest one of an interior row."""
    inner = h[2:-1] - 2 * h[1:-2] + h[:-3]
    seam = h[1] - 2 * h[0] + h[-2]
    return np.sqrt(np.mean(seam**2)) / np.sqrt(np.mean(inner**2, axis=1)).max()


def snow_only(settings):
    """A type's snow components (texture and forms; without the ground's swell)."""
    parts = snowfield.components(settings)
    return sum(v for name, v in parts.items() if name != "ground")


@pytest.fixture(scope="module")
def fields():
    """Default 8 m fields of the four synthesised types, wind at WIND degrees."""
    out = {}
    for kind in ("fresh", "wind_packed", "sastrugi", "melt"):
        s = snowfield.FieldSettings(kind=kind, wind_direction=WIND)
        out[kind] = (snow_only(s), snowfield.spacing(s))
    return out


# -- core.roughness on analytic fields ------------------------------------------------------


def test_sinusoid_rms_variogram_and_correlation_length():
    n, dx, lam, amp = 256, 0.01, 0.32, 0.01
    h = wave(n, dx, lam, amp)
    assert roughness.rms_height(h) == pytest.approx(amp / np.sqrt(2), rel=0.01)
    lags = np.array([0.05, 0.1, 0.16])
    truth = amp**2 / 2 * (1 - np.cos(2 * np.pi * lags / lam))
    np.testing.assert_allclose(roughness.variogram(h, dx, 0.0, lags), truth, rtol=0.03)
    # autocorrelation cos(2 pi r / L) reaches 1/e at r = L acos(1/e) / (2 pi)
    truth_length = lam * np.arccos(np.exp(-1)) / (2 * np.pi)
    assert roughness.correlation_length(h, dx, 0.0) == pytest.approx(truth_length, rel=0.02)
    assert roughness.correlation_length(h, dx, 90.0) == np.inf  # constant along the crests


def test_random_roughness_of_a_tilted_sinusoid_ignores_the_tilt():
    n, dx = 201, 0.01  # 2 m, two 1 m windows per row
    ripples = wave(n, dx, 0.25, 0.004)
    h = ripples + ripples.T + 0.3 * np.arange(n)[None, :] * dx
    # rows and columns each see one sinusoid; four whole periods per window: the least-squares
    # line takes out the tilt and a sliver of the wave
    assert roughness.random_roughness(h, dx) == pytest.approx(0.004 / np.sqrt(2), rel=0.04)


@pytest.mark.parametrize("hurst", [0.3, 0.8])
def test_fractal_dimension_of_fbm(hurst):
    h = fbm(512, 0.01, hurst, seed=1)
    for direction in (0.0, 45.0):
        d = roughness.fractal_dimension(h, 0.01, direction, 0.03, 0.3)
        assert d == pytest.approx(2 - hurst, abs=0.06)  # the two exponents are 0.5 apart


def test_crest_sharpness_of_a_two_harmonic_wave():
    # h = cos x + a cos 2x: |h''| = 1 + 4a at the crests, 1 - 4a in the troughs
    dx = 0.32 / 64
    assert roughness.crest_sharpness(wave(128, dx, 0.32), dx) == pytest.approx(1.0, abs=0.02)
    a = 0.1
    sharp = roughness.crest_sharpness(wave(128, dx, 0.32, harmonic=a), dx)
    assert sharp == pytest.approx((1 + 4 * a) / (1 - 4 * a), rel=0.02)


def test_slope_asymmetry_against_scipy_skewness():
    n, lam = 256, 0.64
    dx = lam / 128
    x = np.arange(n) * dx * 2 * np.pi / lam
    h = np.tile(np.sin(x) + 0.25 * np.sin(2 * x), (n, 1))
    truth = scipy_stats.skew(np.cos(x) + 0.5 * np.cos(2 * x))  # the analytic slope's skewness
    assert roughness.slope_asymmetry(h, dx, 0.0) == pytest.approx(truth, abs=0.02)
    assert roughness.slope_asymmetry(h, dx, 180.0) == pytest.approx(-truth, abs=0.02)


def test_band_rms_keeps_only_its_band():
    n, dx = 256, 0.01  # 2.56 m: wavelengths of 0.16 m and 1.28 m fit whole
    h = wave(n, dx, 0.16, 0.003) + wave(n, dx, 1.28, 0.05)
    assert roughness.band_rms(h, dx, 0.04, 0.5) == pytest.approx(0.003 / np.sqrt(2), rel=0.01)


# -- surface types ----------------------------------------------------------------------------


def test_thesis_type_is_terrain_bit_for_bit():
    s = snowfield.FieldSettings(kind="thesis", resolution=48, size=8.0, seed=3)
    opts = {"amplitude": 0.3, "smooth_passes": 4, "drift_amplitude": 0.2}
    v, t = snowfield.height_field(s, **opts)
    v0, t0 = terrain.height_field(48, 8.0, seed=3, **opts)
    assert np.array_equal(v, v0) and np.array_equal(t, t0)


@pytest.mark.parametrize("kind", ["fresh", "wind_packed", "sastrugi", "melt"])
def test_types_are_seeded_bit_reproducible_and_tileable(kind):
    s = snowfield.FieldSettings(kind=kind, resolution=96, size=3.0, wind_direction=WIND)
    h = snowfield.height_grid(s)
    assert np.array_equal(h, snowfield.height_grid(s))
    other = snowfield.height_grid(
        snowfield.FieldSettings(kind=kind, resolution=96, size=3.0, wind_direction=WIND, seed=1)
    )
    assert np.abs(h - other).max() > 0.2 * (h.max() - h.min())
    # the last row/column is the first: copies ``size`` apart share their edge vertices
    assert np.array_equal(h[0], h[-1]) and np.array_equal(h[:, 0], h[:, -1])
    # and the surface runs on smoothly: second differences across the seam are no larger than
    # along the roughest interior row (a cut-off tile's are set by unrelated edges: the control)
    assert seam_ratio(h) < 1.05
    thesis = snowfield.height_grid(snowfield.FieldSettings(kind="thesis", resolution=96))
    assert seam_ratio(thesis) > 1.5
    v, tri = snowfield.height_field(s)
    assert v.shape == (96 * 96, 3) and np.array_equal(tri, terrain.grid_triangles(96))


@pytest.mark.parametrize("kind", ["fresh", "wind_packed", "sastrugi", "melt"])
def test_types_work_at_the_smallest_resolutions_and_refuse_below(kind):
    """A coarse tile is still a tile of the type (finite, seamless, not flat) down to
    MIN_RESOLUTION; below it ValueError says the minimum."""
    for r in range(snowfield.MIN_RESOLUTION, 9):
        s = snowfield.FieldSettings(kind=kind, resolution=r, wind_direction=WIND)
        v, tri = snowfield.height_field(s)
        h = v[:, 2].reshape(r, r)
        assert v.shape == (r * r, 3) and np.array_equal(tri, terrain.grid_triangles(r))
        assert np.all(np.isfinite(h)) and np.ptp(h) > 1e-3, r
        assert np.array_equal(h[0], h[-1]) and np.array_equal(h[:, 0], h[:, -1])
    with pytest.raises(ValueError, match=f"at least {snowfield.MIN_RESOLUTION} vertices"):
        snowfield.height_field(snowfield.FieldSettings(kind=kind, resolution=2))
    v, _ = snowfield.height_field(snowfield.FieldSettings(kind="thesis", resolution=2))
    assert v.shape == (4, 3)  # the Thesis field's minimum is terrain's, 2


def test_types_differ(fields):
    shapes = {k: roughness.statistics(h, dx, WIND) for k, (h, dx) in fields.items()}
    for a in shapes:
        for b in shapes:
            if a < b:
                sa, sb = shapes[a], shapes[b]
                differences = [
                    abs(np.log(sa["rms"] / sb["rms"])),
                    abs(
                        np.log(sa["corr_along"] / sa["corr_across"])
                        - np.log(sb["corr_along"] / sb["corr_across"])
                    ),
                    abs(sa["crest_sharpness"] - sb["crest_sharpness"]),
                    abs(sa["slope_asymmetry"] - sb["slope_asymmetry"]),
                ]
                assert max(differences) > 0.5, (a, b, differences)


def test_fresh_powder_in_the_published_ranges():
    """RR about 2 mm; D 1.60-1.77 below 1 cm and 1.53-1.56 above (Fassnacht et al. 2009)."""
    coarse = snowfield.FieldSettings(kind="fresh", resolution=513, size=2.0, relief=0.0)
    h, dx = snowfield.components(coarse)["texture"], snowfield.spacing(coarse)
    assert 1.5e-3 < roughness.random_roughness(h, dx) < 2.5e-3
    assert 1.50 < roughness.fractal_dimension(h, dx, 0.0, 0.02, 0.2) < 1.60
    # below 1 cm the mesh hands the finest scales to the shader: the spectrum both carry
    n, dx = 1024, 0.25 / 1024
    k = 2 * np.pi * np.hypot(*np.meshgrid(np.fft.fftfreq(n, dx), np.fft.fftfreq(n, dx)))
    h = snowfield._synthesise(snowfield.texture_power(k), 0.002, np.random.default_rng(0))
    assert 1.60 < roughness.fractal_dimension(h, dx, 0.0, 0.001, 0.01) < 1.80


def test_fresh_powder_is_isotropic(fields):
    h, dx = fields["fresh"]  # no wind shaped it
    lengths = [roughness.correlation_length(h, dx, a) for a in (WIND, WIND + 60, WIND + 90)]
    assert max(lengths) / min(lengths) < 1.3


def test_fresh_powder_rounds_off_with_age():
    s = snowfield.FieldSettings(kind="fresh", resolution=257, size=0.05, relief=0.0)
    young = snowfield.components(s)["texture"]
    old = snowfield.components(snowfield.FieldSettings(**{**s.__dict__, "age": 30.0}))["texture"]
    dx = snowfield.spacing(s)
    # a Gaussian cut-off at 0.2 mm x 31 / (2 pi) keeps exp(-(k s)^2 / 2) < 0.1 of the amplitude
    # at 1.5-2.5 mm wavelengths (the same white noise: only the filter differs)
    ratio = roughness.band_rms(old, dx, 0.0015, 0.0025) / roughness.band_rms(
        young, dx, 0.0015, 0.0025
    )
    assert ratio < 0.3


def test_wind_packed_in_the_published_ranges(fields):
    h, dx = fields["wind_packed"]
    st = roughness.statistics(h, dx, WIND)
    assert st["corr_across"] > 2 * st["corr_along"]  # crests across the wind
    lag = np.array([0.1])
    along = roughness.variogram(h, dx, WIND, lag)[0]
    across = roughness.variogram(h, dx, WIND + 90, lag)[0]
    assert along > 2 * across  # rougher along the wind where dunes are (Fassnacht 2009)
    assert st["slope_asymmetry"] < -0.2  # steep lee faces (Cornish 1914)
    assert 0.5e-3 < roughness.band_rms(h, dx, 0.04, 0.5) < 9.2e-3  # Lacroix et al. 2008


def test_sastrugi_in_the_published_ranges(fields):
    h, dx = fields["sastrugi"]
    st = roughness.statistics(h, dx, WIND)
    assert st["corr_along"] > 2 * st["corr_across"]  # ridges along the wind
    assert st["crest_sharpness"] > 2.0  # sharp crests, rounded troughs
    assert st["slope_asymmetry"] > 0.15  # the steep edge faces the wind
    height = np.percentile(h, 98) - np.percentile(h, 2)
    assert 0.03 < height < 1.0  # several cm, up to 1 m


def test_melt_in_the_published_ranges(fields):
    h, dx = fields["melt"]
    assert roughness.crest_sharpness(h, dx) > 2.0  # sharp ridges between smooth hollows
    assert 0.02 < np.percentile(h, 98) - np.percentile(h, 2) < 0.5  # 2-50 cm deep
    # quasi-periodic at 20-80 cm: the mean spacing of the hollows (local minima of the cups)
    cups = snowfield.components(snowfield.FieldSettings(kind="melt", wind_direction=WIND))
    c = cups["forms"]
    lower = np.ones_like(c, dtype=bool)
    for dy in (-1, 0, 1):
        for dx_ in (-1, 0, 1):
            if dy or dx_:
                lower &= c < np.roll(np.roll(c, dy, 0), dx_, 1)
    spacing = np.sqrt(8.0**2 / lower.sum())
    assert 0.2 < spacing < 0.8
    crust = snowfield.FieldSettings(kind="melt", resolution=1025, size=4.0, relief=0.0)
    c, cdx = snowfield.components(crust)["texture"], snowfield.spacing(crust)
    assert 3e-3 < roughness.random_roughness(c, cdx) < 5e-3  # doubled in melt


def test_wind_direction_turns_the_bedforms():
    a = snow_only(snowfield.FieldSettings(kind="sastrugi", resolution=129, size=4.0))
    b = snow_only(
        snowfield.FieldSettings(kind="sastrugi", resolution=129, size=4.0, wind_direction=90.0)
    )
    dx = 4.0 / 128
    assert roughness.correlation_length(a, dx, 0.0) > 2 * roughness.correlation_length(a, dx, 90)
    assert roughness.correlation_length(b, dx, 90.0) > 2 * roughness.correlation_length(b, dx, 0)


def test_bad_settings_are_named():
    with pytest.raises(ValueError, match="unknown snow surface type"):
        snowfield.resolved(snowfield.FieldSettings(kind="slush"))
    with pytest.raises(ValueError, match="Sastrugi"):
        snowfield.resolved(snowfield.FieldSettings(kind="sastrugi", relief=-0.1))


# -- scale handover ---------------------------------------------------------------------------


def test_mesh_and_shader_shares_add_to_the_texture():
    s = snowfield.FieldSettings(kind="fresh")
    band = snowfield.shader_band(s)
    mesh = snowfield.mesh_texture_rms(s.texture_rr or 0.002, snowfield.spacing(s))
    full = 0.002 / snowfield.rr_per_rms()
    assert mesh**2 + band.rms**2 == pytest.approx(full**2, rel=1e-6)
    assert band.wavelength_max == pytest.approx(snowfield.HANDOVER * snowfield.spacing(s))


def _combined_variogram_ratio(mesh_share, shader_share):
    """gamma(mesh field, linearly interpolated between its vertices, + shader relief) over the
    target spectrum's exact gamma, at lags around the mesh spacing (1 m patch, 1 mm pixels)."""
    n, step = 1024, 8
    df = 1.0 / n
    dx = step * df
    k = 2 * np.pi * np.fft.fftfreq(n, df)
    kx, ky = np.meshgrid(k, k)
    kk = np.hypot(kx, ky)
    power = snowfield.texture_power(kk)
    power[0, 0] = 0
    power /= power.mean()
    rng = np.random.default_rng(3)

    def synth(p):
        return np.fft.ifft2(np.fft.fft2(rng.standard_normal((n, n))) * np.sqrt(p)).real

    vertices = synth(power * mesh_share(kk, dx))[::step, ::step]
    t = np.arange(n) / step
    mesh = snowfield._periodic_sample(vertices, *np.meshgrid(t, t))
    surface = mesh + synth(power * shader_share(kk, dx))
    lags = np.array([0.25, 0.5, 1, 1.5, 2, 3, 4, 6, 8]) * dx
    truth = np.array([np.mean(power * (1 - np.cos(kx * r))) for r in lags])
    return roughness.variogram(surface[:512, :512], df, 0.0, lags) / truth


def test_combined_variogram_has_no_step_at_the_mesh_spacing():
    ratio = _combined_variogram_ratio(
        snowfield.mesh_weight, lambda k, dx: 1 - snowfield.mesh_weight(k, dx)
    )
    assert np.all(np.abs(ratio - 1) < 0.06), ratio
    # controls: the same check sees a gap (mesh only), a dip (hard cut at the mesh's Nyquist
    # wavelength, linear interpolation losing power below it) and double counting
    gap = _combined_variogram_ratio(snowfield.mesh_weight, lambda k, dx: 0 * k)
    assert gap.min() < 0.3
    cut = _combined_variogram_ratio(
        lambda k, dx: 1.0 * (k < np.pi / dx), lambda k, dx: 1.0 * (k >= np.pi / dx)
    )
    assert cut.min() < 0.85
    double = _combined_variogram_ratio(snowfield.mesh_weight, lambda k, dx: 1 + 0 * k)
    assert double.max() > 1.5


def test_sample_heights_repeats_the_tile_and_hits_its_vertices():
    s = snowfield.FieldSettings(kind="wind_packed", resolution=33, size=2.0, wind_direction=WIND)
    v, _ = snowfield.height_field(s)
    np.testing.assert_allclose(snowfield.sample_heights(s, v[:, :2]), v[:, 2], atol=1e-12)
    xy = np.random.default_rng(0).uniform(-1, 1, (50, 2))
    far = snowfield.sample_heights(s, xy + [2.0 * 3, -2.0])
    np.testing.assert_allclose(snowfield.sample_heights(s, xy), far, atol=1e-12)
    with pytest.raises(ValueError, match="does not tile"):
        snowfield.sample_heights(snowfield.FieldSettings(kind="thesis"), xy)


# -- in Blender: Add Snow Surface and the sidebar ---------------------------------------------


def test_surface_types_through_the_sidebar_with_undo(addon):
    import bpy

    from snow_addon.blender import mesh

    bpy.ops.ed.undo_push(message="start")
    added = bpy.ops.snow.add_surface("EXEC_DEFAULT", True, surface_type="thesis", resolution=24)
    assert added == {"FINISHED"}
    obj = bpy.context.active_object
    thesis = mesh.read_vertices(obj.data)[:, 2]
    settings = obj.snow_illumination.surface
    settings.surface_type = "sastrugi"  # the sidebar: changes rebuild the surface in place
    bpy.ops.ed.undo_push(message="sastrugi")
    wind = np.degrees(settings.wind_direction)  # the default's, 30 degrees
    want = snowfield.height_grid(
        snowfield.FieldSettings(
            kind="sastrugi", resolution=24, size=settings.size, wind_direction=wind
        )
    )
    z = mesh.read_vertices(bpy.context.active_object.data)[:, 2]
    np.testing.assert_allclose(z, want.ravel(), atol=1e-6)  # float32 vertices
    settings = bpy.context.active_object.snow_illumination.surface
    settings.wind_direction = np.radians(90.0)
    bpy.ops.ed.undo_push(message="wind")
    turned = mesh.read_vertices(bpy.context.active_object.data)[:, 2]
    assert np.abs(turned - z).max() > 0.01
    bpy.ops.ed.undo()
    np.testing.assert_allclose(mesh.read_vertices(bpy.context.active_object.data)[:, 2], z)
    bpy.ops.ed.undo()
    np.testing.assert_allclose(mesh.read_vertices(bpy.context.active_object.data)[:, 2], thesis)
    assert bpy.context.active_object.snow_illumination.surface.surface_type == "thesis"


def test_add_snow_surface_takes_a_type_and_the_default_is_the_product_surface(addon):
    import bpy

    from snow_addon.blender import mesh
    from snow_addon.blender import scene as snow_scene

    assert bpy.ops.snow.add_surface(surface_type="melt", resolution=16) == {"FINISHED"}
    obj = bpy.context.active_object
    want = snowfield.height_grid(snowfield.FieldSettings(kind="melt", resolution=16))
    np.testing.assert_allclose(mesh.read_vertices(obj.data)[:, 2], want.ravel(), atol=1e-6)
    assert bpy.ops.snow.add_surface(resolution=16) == {"FINISHED"}  # the sidebar's defaults
    product = snow_scene.PRODUCT_SURFACE
    got = bpy.context.active_object.snow_illumination.surface
    assert (got.surface_type, got.wind_direction) == (
        product.surface_type,
        pytest.approx(np.radians(product.wind_direction)),
    )
    want = snowfield.height_grid(
        snowfield.FieldSettings(kind="wind_packed", resolution=16, wind_direction=30.0)
    )
    z = mesh.read_vertices(bpy.context.active_object.data)[:, 2]
    np.testing.assert_allclose(z, want.ravel(), atol=1e-6)


def test_a_tileable_type_below_its_minimum_resolution_takes_the_minimum(addon, capsys):
    """The slider goes down to 2 (the Thesis field's minimum); a tileable type's is 3: Add Snow
    Surface and the sidebar clamp to it as a slider clamps, instead of failing."""
    import bpy

    from snow_addon.blender import mesh

    smallest = snowfield.MIN_RESOLUTION
    assert bpy.ops.snow.add_surface(surface_type="melt", resolution=2) == {"FINISHED"}
    obj = bpy.context.active_object
    assert obj.snow_illumination.surface.resolution == smallest
    want = snowfield.height_grid(snowfield.FieldSettings(kind="melt", resolution=smallest))
    np.testing.assert_allclose(mesh.read_vertices(obj.data)[:, 2], want.ravel(), atol=1e-6)
    settings = obj.snow_illumination.surface
    settings.surface_type, settings.resolution = "thesis", 2  # the Thesis field takes 2
    assert len(obj.data.vertices) == 4
    settings.surface_type = "sastrugi"  # switching type raises it to the type's minimum
    assert settings.resolution == smallest and len(obj.data.vertices) == smallest**2
    settings.resolution = 2  # dragged below: stays at the minimum, rebuilt, no error
    assert settings.resolution == smallest and len(obj.data.vertices) == smallest**2
    assert "not updated" not in capsys.readouterr().out
    scene_settings = bpy.context.scene.snow_illumination.surface  # for new surfaces: the same
    scene_settings.resolution = 2
    assert scene_settings.resolution == smallest


def complex_filter(white, amplitude):
    """The full complex transforms: the reference for snowfield._filtered."""
    return np.fft.ifft2(np.fft.fft2(white) * amplitude).real


@pytest.mark.parametrize("shape", [(7, 7), (8, 8), (63, 64), (64, 63)])
def test_the_half_spectrum_filter_equals_the_full_complex_transforms(shape):
    rng = np.random.default_rng(shape)
    white = rng.standard_normal(shape)
    ky, kx = np.meshgrid(np.fft.fftfreq(shape[0]), np.fft.fftfreq(shape[1]), indexing="ij")
    for amplitude in (
        np.abs(3.0 * ky + kx) + (ky + 2.0 * kx) ** 2,  # even in k but at an even grid's Nyquist
        rng.uniform(0.0, 2.0, shape),  # neither
    ):
        new, ref = snowfield._filtered(white, amplitude), complex_filter(white, amplitude)
        np.testing.assert_allclose(new, ref, rtol=0, atol=1e-12 * np.abs(ref).max())


@pytest.mark.parametrize("kind", snowfield.TILEABLE)
def test_every_types_spectra_are_even_so_the_half_spectrum_is_exact(kind, monkeypatch):
    settings = snowfield.FieldSettings(kind=kind, resolution=65, size=4.0, wind_direction=WIND)
    fast = snowfield.components(settings)
    monkeypatch.setattr(snowfield, "_filtered", complex_filter)
    slow = snowfield.components(settings)
    assert fast.keys() == slow.keys()
    for name, field in slow.items():
        np.testing.assert_allclose(fast[name], field, rtol=0, atol=1e-12 * np.abs(field).max())


@pytest.mark.parametrize("kind", snowfield.TYPES)
def test_the_height_field_in_stages_is_the_height_field(kind):
    settings = snowfield.FieldSettings(kind=kind, resolution=33, size=2.0, wind_direction=WIND)
    shares, (v, t) = run_stages(snowfield.height_field_steps(settings))
    whole_v, whole_t = snowfield.height_field(settings)
    np.testing.assert_array_equal(v, whole_v)
    np.testing.assert_array_equal(t, whole_t)
    assert shares == sorted(shares) and all(0.0 < s < 1.0 for s in shares)
    assert (len(shares) == 0) == (kind == "thesis")  # the texture, the forms, the vertices

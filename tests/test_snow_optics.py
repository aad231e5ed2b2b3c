"""core.snow_optics against published values and an independent Monte Carlo radiative transfer.

The Monte Carlo below is the truth the asymptotic formulas are judged by: photons in a
semi-infinite medium, free paths drawn from exp(-tau), directions from a tabulated phase
function, absorption as a weight omega^n after n scatterings (so one run serves several
absorptions) and the BRF by the local estimate (at each collision the share scattered straight
to the eye, attenuated on its way out). It is itself checked against Chandrasekhar's exact
H-function BRF of isotropic scattering.
"""

from __future__ import annotations

import numpy as np
import pytest

from snow_addon.core import physical
from snow_addon.core import snow_optics as so

# -- Monte Carlo ---------------------------------------------------------------------------------


def _sampler(phase):
    """(theta grid, its normalised CDF, int p dOmega / (4 pi), <cos theta>) of ``phase``."""
    theta = np.linspace(0.0, np.pi, 4001)
    weight = phase(np.cos(theta)) * np.sin(theta)

    def cumulative(f):
        return np.concatenate(([0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(theta))))

    cdf = cumulative(weight)
    mean_cos = cumulative(weight * np.cos(theta))[-1] / cdf[-1]
    return theta, cdf / cdf[-1], cdf[-1] / 2.0, mean_cos


def _turn(d, cos_t, rng):
    """Directions d (n, 3) turned by angles of cosine cos_t, uniform azimuth."""
    sin_t = np.sqrt(1.0 - cos_t * cos_t)
    azimuth = rng.random(len(d)) * 2.0 * np.pi
    helper = np.where(np.abs(d[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    e1 = np.cross(d, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(d, e1)
    side = np.cos(azimuth)[:, None] * e1 + np.sin(azimuth)[:, None] * e2
    return cos_t[:, None] * d + sin_t[:, None] * side


def monte_carlo(phase, mu0, views, betas, photons=10000, steps=1500, seed=1):
    """(BRF (n_beta, n_view), plane albedo (n_beta,), <cos theta>) of a semi-infinite medium
    with phase function ``phase`` (normalised here) lit at cos zenith ``mu0``, travelling +x.
    ``views``: unit vectors towards the eye (z up); ``betas``: absorption per extinction."""
    rng = np.random.default_rng(seed)
    theta, cdf, norm, mean_cos = _sampler(phase)
    views = np.asarray(views, dtype=np.float64)
    omega = 1.0 - np.asarray(betas, dtype=np.float64)
    d = np.tile((np.sqrt(1.0 - mu0 * mu0), 0.0, -mu0), (photons, 1))
    z = -rng.exponential(size=photons) * mu0  # height of the first collision (< 0: inside)
    brf, albedo = np.zeros((len(omega), len(views))), np.zeros(len(omega))
    for n in range(1, steps + 1):
        to_eye = phase(d @ views.T) / norm * np.exp(z[:, None] / views[:, 2]) / (4 * views[:, 2])
        brf += omega[:, None] ** n * to_eye.sum(axis=0)
        d = _turn(d, np.cos(np.interp(rng.random(len(z)), cdf, theta)), rng)
        z = z + d[:, 2] * rng.exponential(size=len(z))
        out = z > 0.0
        albedo += omega**n * out.sum()
        z, d = z[~out], d[~out]
        if not len(z):
            break
    return brf / photons, albedo / photons, mean_cos


def _view(vza_deg, phi_deg):
    """Towards the eye; phi 0 forward (the light travels +x)."""
    v, p = np.radians(vza_deg), np.radians(phi_deg)
    return np.sin(v) * np.cos(p), np.sin(v) * np.sin(p), np.cos(v)


def _chandrasekhar_h(mu, omega, nodes=100, iterations=3000):
    """H function of isotropic scattering by iteration of H = 1 / (1 - w/2 mu int H/(mu+mu'))."""
    x, w = np.polynomial.legendre.leggauss(nodes)
    x, w = 0.5 * (x + 1.0), 0.5 * w
    h = np.ones(nodes)
    for _ in range(iterations):
        h = 1.0 / (1.0 - 0.5 * omega * x * (w * h / (x[:, None] + x)).sum(axis=1))
    mu = np.asarray(mu, dtype=np.float64)
    return 1.0 / (1.0 - 0.5 * omega * mu * (w * h / (mu[..., None] + x)).sum(axis=-1))


@pytest.mark.slow
def test_the_monte_carlo_reproduces_chandrasekhar_for_isotropic_scattering():
    mu0, beta = 0.5, 0.003
    views = [_view(0, 0), _view(60, 0)]
    got, _, _ = monte_carlo(lambda c: np.ones_like(c), mu0, views, [beta], seed=3)
    omega = 1.0 - beta
    mu = np.array((1.0, 0.5))
    exact = omega * _chandrasekhar_h(mu0, omega) * _chandrasekhar_h(mu, omega) / (4 * (mu0 + mu))
    np.testing.assert_allclose(got[0], exact, rtol=0.02)  # noise about 1 % at 10^4 photons
    assert _chandrasekhar_h(1.0, 1.0) == pytest.approx(2.9078, abs=0.003)  # Chandrasekhar 1960


@pytest.fixture(scope="module")
def snow_mc():
    """Kokhanovsky and Breon's phase function p(theta) (its diffraction peak, the rest of the
    normalisation, is forward and leaves the transport unchanged: similarity), sun at 60 deg."""
    geometries = ((0, 0), (60, 90), (60, 0), (60, 180))
    betas = (0.002, 0.005)
    brf, albedo, mean_cos = monte_carlo(
        so.phase_kb12, 0.5, [_view(*g) for g in geometries], betas, seed=5
    )
    return geometries, betas, brf, albedo, mean_cos


@pytest.mark.slow
def test_art_plane_albedo_matches_the_monte_carlo(snow_mc):
    _, betas, _, albedo, mean_cos = snow_mc
    art = so.plane_albedo(0.5, so.art_y(np.array(betas), mean_cos))
    # ART: exp(-y u(mu0)) is asymptotically exact as beta -> 0; measured within 0.2 %
    np.testing.assert_allclose(albedo, art, rtol=0.01)


@pytest.mark.slow
def test_art_brf_matches_the_monte_carlo_at_nadir_and_sideways(snow_mc):
    geometries, betas, brf, _, mean_cos = snow_mc
    y = so.art_y(np.array(betas), mean_cos)[:, None]
    art = so.brf_angles(60.0, [g[0] for g in geometries], [g[1] for g in geometries], y)
    # nadir and side views: Kokhanovsky and Breon within 3 % (measured 0.7 % and 2 % low)
    np.testing.assert_allclose(brf[:, :2], art[:, :2], rtol=0.03)
    # principal plane: both scatter forward more than back. The closed form's R0 misses the
    # near-forward multiple scattering (diffraction peak + one real scattering, whose shape is
    # the phase function's): measured forward 1.19 x and backward 0.85-0.86 x the ART
    forward, backward = brf[:, 2] / art[:, 2], brf[:, 3] / art[:, 3]
    assert np.all((brf[:, 2] > brf[:, 0]) & (brf[:, 0] > brf[:, 3]))
    assert np.all(art[:, 2] > art[:, 3])
    assert np.all((forward > 1.0) & (forward < 1.3) & (backward > 0.75) & (backward < 1.0))


# -- published values -------------------------------------------------------------------------


def test_snowoptics_albedo_check():
    """Picard's snowoptics (tests/test_albedo.py): 800 nm, SZA 45, SSA 20 m^2/kg, 10 % diffuse
    light -> 0.8905460508683 (B = 1.6, g = 0.845, Warren and Brandt 2008)."""
    y = so.art_y(so.absorption_probability(800.0, so.radius_from_ssa(20.0)))
    blue_sky = 0.9 * so.plane_albedo(np.cos(np.radians(45.0)), y) + 0.1 * so.spherical_albedo(y)
    assert blue_sky == pytest.approx(0.8905460508683, abs=1e-9)


def test_fine_snow_albedo_is_warren_and_wiscombe():
    """r = 0.1 mm: 0.997, 0.986, 0.967 at 450, 550, 650 nm (Mie theory, Warren and Wiscombe
    1980; core.physical.SNOW_ALBEDO_POINTS)."""
    lam = np.array([p[0] for p in physical.SNOW_ALBEDO_POINTS])
    want = np.array([p[1] for p in physical.SNOW_ALBEDO_POINTS])
    got = so.spherical_albedo(so.spectral_y(0.1e-3, wavelength_nm=lam))
    np.testing.assert_allclose(got, want, atol=0.003)


def test_issue_16_anisotropy_table():
    """Radiative-transfer snow of issue 16 (550 nm, 100 um grains): ratios to nadir."""
    y = so.spectral_y(0.1e-3, wavelength_nm=np.array([550.0]))[0]
    assert so.sun_brf_ratio(70, 70, 0, y) == pytest.approx(1.5, abs=0.05)
    assert so.sun_brf_ratio(70, 70, 180, y) == pytest.approx(1.1, abs=0.03)
    assert so.sun_brf_ratio(30, 70, 0, y) == pytest.approx(0.88, abs=0.02)
    fall = 1.0 - so.brf_angles(70, 0, 0, y) / so.brf_angles(30, 0, 0, y)
    assert fall == pytest.approx(0.16, abs=0.02)


def _hemisphere(fn, n=200):
    """pi^-1 int fn(mu, phi) mu dmu dphi over the upper hemisphere (midpoint rule)."""
    mu = (np.arange(n) + 0.5) / n
    phi = (np.arange(2 * n) + 0.5) / (2 * n) * 2 * np.pi
    m, p = np.meshgrid(mu, phi, indexing="ij")
    return float((fn(m, p) * m).mean() * 2.0)


@pytest.mark.parametrize("sza", [0, 30, 50, 70])
def test_brf_conserves_energy_and_integrates_to_the_plane_albedo(sza):
    mu0 = np.cos(np.radians(sza))

    def flux(y):
        return _hemisphere(lambda m, p: so.brf(mu0, m, so.scattering_cosine(mu0, m, p), y))

    assert flux(0.0) == pytest.approx(1.0, abs=0.015)  # R0: non-absorbing snow reflects all
    for y in (0.05, 0.2):
        assert flux(y) == pytest.approx(float(so.plane_albedo(mu0, y)), rel=0.02)
    # the shader's factor on a white-sky albedo diffuse returns the sun's plane albedo
    factor = _hemisphere(lambda m, p: so.anisotropy(mu0, m, so.scattering_cosine(mu0, m, p), 0.2))
    want = so.plane_albedo(mu0, 0.2) / so.spherical_albedo(0.2)
    assert factor == pytest.approx(float(want), rel=0.02)


# -- impurities, grain size, slabs ------------------------------------------------------------


def test_albedo_falls_with_grain_size_and_impurities():
    sizes = [so.visible_albedo(r) for r in (0.05e-3, 0.2e-3, 0.5e-3, 1.5e-3)]
    assert np.all(np.diff(sizes) < -0.005)
    assert so.visible_albedo(0.2e-3, soot_ppm=0.1) < so.visible_albedo(0.2e-3) - 0.01
    dusty = so.albedo_rgb(0.2e-3, dust_ppm=100.0)
    assert dusty[2] < dusty[1] < dusty[0]  # dust absorbs blue most: snow turns brown


def test_soot_mass_absorption():
    """beta from 100 ppb of black carbon in 0.1 mm snow at 550 nm by hand: 2 / SSA c MAC."""
    ssa = 3.0 / (917.0 * 0.1e-3)
    clean = so.absorption_probability(550.0, 0.1e-3)
    dirty = so.absorption_probability(550.0, 0.1e-3, soot_ppm=0.1)
    assert dirty - clean == pytest.approx(2.0 / ssa * 1e-7 * 7500.0, rel=1e-12)


def test_slab_limits():
    tau = np.array((5.0, 20.0, 100.0))
    r, t = so.slab_diffuse(tau, 0.0)
    np.testing.assert_allclose(t, 1.0 / (1.0 + 0.75 * (1.0 - so.ASYMMETRY) * tau), rtol=1e-6)
    np.testing.assert_allclose(r + t, 1.0, atol=1e-6)  # no absorption: nothing is lost
    r, t = so.slab_diffuse(1e5, 1e-4)
    assert t < 1e-12 and r == pytest.approx(float(so.spherical_albedo(so.art_y(1e-4))), rel=1e-9)
    r, t = so.slab_diffuse(tau, 1e-4)
    assert np.all(r + t < 1.0) and np.all(np.diff(t) < 0.0)


def test_thin_slab_transmits_blue():
    t = so.slab_transmittance_rgb(np.array((0.003, 0.01, 0.1)), 0.2e-3)
    assert np.all(np.diff(t[:, 1]) < 0.0)  # thicker, darker
    assert t[0, 1] > 0.4 and t[2, 1] < 0.06
    assert t[2, 2] > t[2, 1] > t[2, 0]  # deep light is blue (ice absorbs red)


# -- colour -----------------------------------------------------------------------------------


def test_srgb_matrix_maps_d65_to_white():
    """The defining property of IEC 61966-2-1: the D65 white point -> (1, 1, 1)."""
    rgb = physical.XYZ_TO_SRGB @ so.xyz_from_xy(*so.D65_XY)
    np.testing.assert_allclose(rgb, 1.0, atol=5e-4)
    white = so.white_xyz()  # the tabulated illuminant through the observer
    np.testing.assert_allclose(white[:2] / white.sum(), so.D65_XY, atol=0.001)


def test_flat_spectrum_is_grey_and_luminance_weights():
    np.testing.assert_allclose(so.spectrum_rgb(np.full(so._GRID.shape, 0.8)), 0.8, rtol=1e-12)
    assert so.LUMINANCE.sum() == pytest.approx(1.0, abs=1e-4)
    assert np.linalg.inv(physical.XYZ_TO_SRGB)[1] == pytest.approx(so.LUMINANCE, abs=1e-3)


def test_shader_reference_round_trips():
    ref = so.shader_reference(0.3e-3, soot_ppm=0.05)
    np.testing.assert_allclose(np.exp(-np.array(ref["y_rgb"])), ref["albedo_rgb"], rtol=1e-12)
    assert ref["ssa"] == pytest.approx(3.0 / (917.0 * 0.3e-3))
    assert 0.8 < ref["visible_albedo"] < 1.0


def test_bad_input_says_what_to_do():
    with pytest.raises(ValueError, match="390-1000 nm"):
        so.ice_absorption_index(1200.0)
    with pytest.raises(ValueError, match="soot, dust"):
        so.impurity_mac(500.0, "ash")
    with pytest.raises(ValueError, match="grain radius must be > 0"):
        so.shader_reference(0.0)
    with pytest.raises(ValueError, match="impurities must be >= 0 ppm"):
        so.albedo_rgb(0.1e-3, soot_ppm=-0.1)


@pytest.mark.parametrize("snow", [(0.1e-3, 0.0, 0.0), (0.8e-3, 0.3, 200.0)])
def test_three_channel_brf_is_the_spectral_one(snow):
    """The shader's cheap form R0 A_c^(u0 u / R0) with the RGB albedo A equals the BRF
    integrated over the spectrum (per wavelength, then to sRGB) within 0.2 %."""
    y = so.spectral_y(*snow)
    cheap_y = so.channel_y(so.albedo_rgb(*snow))[:, None]
    for sza, vza, phi in ((70, 70, 0), (30, 0, 0), (70, 70, 180), (50, 60, 90)):
        spectral = so.spectrum_rgb(so.brf_angles(sza, vza, phi, y))
        cheap = so.brf_angles(sza, vza, phi, cheap_y).ravel()
        np.testing.assert_allclose(cheap, spectral, rtol=0.002)

"""core.snow_optics's constants and formulas at chosen geometries, by hand from the published
equations (issue 34)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from snow_addon.core import snow_optics as so

#: Kokhanovsky and Breon (2012), IEEE GRSL 9, 928, eq. 3-4: the BRF of non-absorbing snow
#: R0 = (a + b (mu0 + mu) + c mu0 mu + p(theta)) / (4 (mu0 + mu)) and the phase function
#: p(theta) = 11.1 exp(-0.087 theta) + 1.1 exp(-0.014 theta), theta in degrees
A, B, C = 1.247, 1.186, 5.157


def _phase(theta_deg):
    return 11.1 * math.exp(-0.087 * theta_deg) + 1.1 * math.exp(-0.014 * theta_deg)


@pytest.mark.parametrize("theta_deg", [0.0, 60.0, 90.0, 180.0])
def test_the_phase_function_at_known_angles(theta_deg):
    """p(0) = 11.1 + 1.1 = 12.2; p(90) = 11.1 e^-7.83 + 1.1 e^-1.26 = 0.0044 + 0.3121."""
    got = so.phase_kb12(math.cos(math.radians(theta_deg)))
    assert got == pytest.approx(_phase(theta_deg), rel=1e-12)
    assert so.phase_kb12(1.0) == pytest.approx(12.2, rel=1e-12)


def test_r0_with_the_sun_behind_the_camera_at_nadir():
    """Sun and camera both at the zenith (mu0 = mu = 1, backscattering: theta = 180 degrees):
    R0 = (1.247 + 2 * 1.186 + 5.157 + p(180)) / 8 = (8.776 + 0.0882) / 8 = 1.1080."""
    want = (A + 2 * B + C + _phase(180.0)) / 8.0
    assert so.brf_nonabsorbing(1.0, 1.0, -1.0) == pytest.approx(want, rel=1e-12)
    assert want == pytest.approx(1.1080, abs=1e-4)


def test_r0_at_an_oblique_sun_and_view():
    """mu0 = 0.5 (sun 60 degrees), mu = 0.8, side view (phi = 90 degrees): cos theta =
    -mu0 mu = -0.4; R0 = (a + 1.3 b + 0.4 c + p(acos -0.4)) / 5.2."""
    mu0, mu = 0.5, 0.8
    cos_theta = float(so.scattering_cosine(mu0, mu, math.pi / 2))
    assert cos_theta == pytest.approx(-0.4, abs=1e-15)
    want = (A + 1.3 * B + 0.4 * C + _phase(math.degrees(math.acos(-0.4)))) / 5.2
    assert so.brf_nonabsorbing(mu0, mu, cos_theta) == pytest.approx(want, rel=1e-12)


def test_the_absorbing_brf_by_hand():
    """R = R0 exp(-y u(mu0) u(mu) / R0), u(mu) = 3/7 (1 + 2 mu) (Kokhanovsky and Zege 2004):
    u(1) = 9/7, u(0.5) = 6/7."""
    assert so.escape_function(0.5) == pytest.approx(6.0 / 7.0, rel=1e-15)
    assert so.escape_function(1.0) == pytest.approx(9.0 / 7.0, rel=1e-15)
    r0 = (A + 1.5 * B + 0.5 * C + _phase(180.0)) / 6.0  # mu0 = 1, mu = 0.5, backscatter
    want = r0 * math.exp(-0.1 * (9 / 7) * (6 / 7) / r0)
    assert so.brf(1.0, 0.5, -1.0, 0.1) == pytest.approx(want, rel=1e-12)


def test_y_and_the_albedos_by_hand():
    """y = 4 sqrt(beta / (3 (1 - g))): beta = 3 (1 - 0.845) / 16 = 0.0290625 gives y = 1; the
    spherical albedo is then e^-1, the plane albedo at mu0 = 0.5 e^-6/7."""
    beta = 3.0 * (1.0 - 0.845) / 16.0
    assert so.art_y(beta) == pytest.approx(1.0, rel=1e-12)
    assert so.spherical_albedo(1.0) == pytest.approx(math.exp(-1.0), rel=1e-15)
    assert so.plane_albedo(0.5, 1.0) == pytest.approx(math.exp(-6.0 / 7.0), rel=1e-15)


def test_ice_absorption_and_grain_surface_by_hand():
    """alpha = 4 pi chi / lambda: at 550 nm chi = 2.289e-9 (Warren and Brandt 2008), alpha =
    0.0523 /m. SSA of 0.1 mm grains: 3 / (917 kg/m^3 * 1e-4 m) = 32.7 m^2/kg (ice Ih at 0 C:
    916.7 kg/m^3, Petrenko and Whitworth 1999, table 11.1)."""
    assert so.ice_absorption(550.0) == pytest.approx(4 * math.pi * 2.289e-9 / 550e-9, rel=1e-12)
    assert so.ssa_from_radius(1e-4) == pytest.approx(3.0 / (916.7 * 1e-4), rel=5e-4)
    assert so.radius_from_ssa(so.ssa_from_radius(3e-4)) == pytest.approx(3e-4, rel=1e-15)


def test_the_grain_absorption_uses_picards_enhancement():
    """beta = 2 B alpha / (rho_ice SSA) with B = 1.6, the absorption enhancement of snow grains
    (Libois et al. 2013, The Cryosphere 7, 1803; the value of Picard's snowoptics): grains of
    0.2 mm at 600 nm (chi = 5.730e-9) by hand."""
    ssa = 3.0 / (917.0 * 0.2e-3)
    alpha = 4 * math.pi * 5.730e-9 / 600e-9
    want = 2.0 * 1.6 * alpha / (917.0 * ssa)
    assert so.absorption_probability(600.0, 0.2e-3) == pytest.approx(want, rel=1e-12)


@pytest.mark.parametrize(
    ("kind", "lam", "want"),
    [
        ("soot", 550.0, 7.5e3),  # Bond and Bergstrom 2006: 7.5 m^2/g at 550 nm
        ("soot", 1100.0, 7.5e3 / 2.0),  # absorption Angstrom exponent 1
        ("dust", 400.0, 110.0),  # Caponi et al. 2017, Sahara PM2.5: 0.11 m^2/g at 400 nm
        ("dust", 800.0, 110.0 * 2.0**-4.1),  # exponent 4.1
    ],
)
def test_impurity_mass_absorption_at_the_published_points(kind, lam, want):
    assert so.impurity_mac(lam, kind) == pytest.approx(want, rel=1e-12)


def test_the_slab_by_hand():
    """tau = rho SSA h / 2: 300 kg/m^3, 0.1 mm grains, 1 cm: 300 * 32.715 * 0.01 / 2 = 49.07.
    A non-absorbing slab transmits 1 / (1 + 3/4 (1 - g) tau) (Kokhanovsky 2004, 2.2)."""
    tau = so.slab_optical_thickness(0.01, 1e-4)
    assert tau == pytest.approx(300.0 * 3.0 / (917.0 * 1e-4) * 0.01 / 2.0, rel=1e-12)
    r, t = so.slab_diffuse(np.array([4.0]), 1e-14)
    assert t[0] == pytest.approx(1.0 / (1.0 + 0.75 * 0.155 * 4.0), rel=1e-5)


def test_snow_is_clean_unless_told():
    """Without soot or dust given, the albedo is that of clean snow (both 0 ppm)."""
    clean = so.albedo_rgb(0.2e-3, soot_ppm=0.0, dust_ppm=0.0)
    np.testing.assert_array_equal(so.albedo_rgb(0.2e-3), clean)
    assert so.visible_albedo(0.2e-3) == so.visible_albedo(0.2e-3, 0.0, 0.0)

"""core.physical's constants and microfacet terms against hand-derived values and published
numbers (issue 34): each expectation is derived in its docstring or cited, never read from the
code."""

from __future__ import annotations

import math

import numpy as np
import pytest

from snow_addon.core import physical

Z = np.array([0.0, 0.0, 1.0])


def _unit(elevation_deg, azimuth_deg=0.0):
    e, a = math.radians(elevation_deg), math.radians(azimuth_deg)
    return np.array((math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)))


# -- Smith masking-shadowing (Walter et al. 2007, eq. 34; Heitz 2014, eq. 72) -------------------


@pytest.mark.parametrize(
    ("theta_deg", "alpha", "want"),
    [
        (60.0, 0.5, (math.sqrt(1.75) - 1.0) / 2.0),
        (45.0, 1.0, (math.sqrt(2.0) - 1.0) / 2.0),
        (0.0, 0.7, 0.0),
    ],
)
def test_smith_lambda_at_known_angles(theta_deg, alpha, want):
    """GGX Lambda(theta) = (-1 + sqrt(1 + 1 / a^2)) / 2, a = 1 / (alpha tan theta) (Walter et
    al. 2007). At 60 degrees tan^2 = 3; alpha 0.5: 1 / a^2 = 0.25 * 3 = 0.75, Lambda =
    (sqrt 1.75 - 1) / 2 = 0.16144. At 45 degrees, alpha 1: (sqrt 2 - 1) / 2 = 0.20711. At
    normal incidence nothing is masked: 0."""
    got = physical.smith_lambda(math.cos(math.radians(theta_deg)), alpha)
    assert got == pytest.approx(want, rel=1e-12, abs=1e-12)


def test_smith_g1_is_walters_closed_form():
    """G1 = 1 / (1 + Lambda) = 2 / (1 + sqrt(1 + alpha^2 tan^2 theta)) (Walter et al. 2007, eq.
    34), and the height-correlated G2 with the light at normal incidence (Lambda(l) = 0) is G1
    of the view."""
    theta = np.radians([10.0, 40.0, 70.0, 85.0])
    for alpha in (0.1, 0.4, 0.9):
        g1 = 2.0 / (1.0 + np.sqrt(1.0 + alpha**2 * np.tan(theta) ** 2))
        lam = physical.smith_lambda(np.cos(theta), alpha)
        np.testing.assert_allclose(1.0 / (1.0 + lam), g1, rtol=1e-12)
        np.testing.assert_allclose(physical.smith_g2(np.cos(theta), 1.0, alpha), g1, rtol=1e-12)


def test_smith_g2_of_two_known_angles():
    """Height-correlated G2 = 1 / (1 + Lambda(v) + Lambda(l)) (Heitz 2014, eq. 99): view at
    60 degrees, light at 45, alpha 1: Lambda = (sqrt 4 - 1) / 2 = 1/2 and (sqrt 2 - 1) / 2,
    G2 = 1 / (1 + 0.5 + 0.20711) = 0.58579 (= 2 - sqrt 2)."""
    got = physical.smith_g2(math.cos(math.radians(60.0)), math.cos(math.radians(45.0)), 1.0)
    assert got == pytest.approx(2.0 - math.sqrt(2.0), rel=1e-12)


# -- distributions ------------------------------------------------------------------------------


def test_ggx_and_beckmann_at_thirty_degrees():
    """At theta_h = 30 degrees (cos^2 = 3/4, tan^2 = 1/3), alpha = 0.25 (roughness 0.5):
    GGX D = alpha^2 / (pi (1 + (alpha^2 - 1) cos^2)^2) = 0.0625 / (pi 0.296875^2) = 0.225726;
    Beckmann D = exp(-tan^2 / alpha^2) / (pi alpha^2 cos^4) = exp(-16/3) / (pi 0.0625 0.5625)
    = 0.0048279 / 0.110447 = 0.043713."""
    c = math.cos(math.radians(30.0))
    assert physical.ggx_d(c, 0.25) == pytest.approx(0.0625 / (math.pi * 0.296875**2), rel=1e-12)
    want = math.exp(-16.0 / 3.0) / (math.pi * 0.0625 * 0.5625)
    assert physical.beckmann_d(c, 0.25) == pytest.approx(want, rel=1e-12)
    assert want == pytest.approx(0.043713, rel=1e-4)


# -- the specular lobe's normalisation 1 / (4 cos_v cos_l) -----------------------------------------


def test_specular_radiance_off_normal_by_hand():
    """Sun overhead (L = N, cos_l = 1), view 60 degrees from the normal (cos_v = 1/2): the half
    vector is 30 degrees from N and from V. Radiance = BRDF E cos_l with the Cook-Torrance
    BRDF F D G2 / (4 cos_v cos_l) (Walter et al. 2007, eq. 20): F(cos 30, n = 1.31) D(30 deg)
    G2 E / (4 * 1/2), with G2 = 1 / (1 + Lambda(60 deg)) (Lambda(l) = 0). Fresnel by Born and
    Wolf's s and p amplitudes; roughness 0.5, alpha 0.25, E = 3."""
    view = _unit(30.0)  # elevation 30 = 60 degrees from the normal
    n, alpha, e = 1.31, 0.25, 3.0
    ti = math.radians(30.0)
    tt = math.asin(math.sin(ti) / n)
    f = (
        (math.sin(ti - tt) / math.sin(ti + tt)) ** 2 + (math.tan(ti - tt) / math.tan(ti + tt)) ** 2
    ) / 2
    d = alpha**2 / (math.pi * (1.0 + (alpha**2 - 1.0) * 0.75) ** 2)
    g2 = 1.0 / (1.0 + (math.sqrt(1.0 + alpha**2 * 3.0) - 1.0) / 2.0)
    want = f * d * g2 * e / (4.0 * 0.5 * 1.0)
    got = physical.specular_radiance(Z, view, Z, 0.5, n=n, irradiance=e)
    assert got == pytest.approx(want, rel=1e-12)


def test_the_specular_brdf_is_reciprocal():
    """Helmholtz reciprocity: the BRDF radiance / (E cos_l) is the same with view and light
    exchanged. A lobe normalised by 1 / (4 cos_l^2) or 1 / (4 cos_v^2) instead of
    1 / (4 cos_v cos_l) breaks it as soon as cos_v != cos_l."""
    rng = np.random.default_rng(5)
    v = np.array([_unit(e, a) for e, a in rng.uniform((10, 0), (85, 360), (50, 2))])
    light = np.array([_unit(e, a) for e, a in rng.uniform((10, 0), (85, 360), (50, 2))])
    forward = physical.specular_radiance(Z, v, light, 0.6) / light[:, 2]
    backward = physical.specular_radiance(Z, light, v, 0.6) / v[:, 2]
    np.testing.assert_allclose(forward, backward, rtol=1e-12)
    assert np.all(forward > 0.0)


# -- prisms --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("apex_deg", "n", "want"),
    [
        (60.0, 1.31, 1.0 / math.sqrt(1.0 - 1.31**2 / 4.0)),
        (90.0, 1.31, 2.0 * 0.5**0.5 / math.sqrt(1.0 - 1.31**2 / 2.0)),
    ],
)
def test_deviation_slope_by_hand_and_by_snell(apex_deg, n, want):
    """D_min(n) = 2 asin(n sin(A/2)) - A, so dD/dn = 2 sin(A/2) / sqrt(1 - n^2 sin^2(A/2)):
    A = 60 (sin 30 = 1/2): 1 / sqrt(1 - n^2 / 4) = 1.32340; A = 90 (sin^2 45 = 1/2):
    sqrt 2 / sqrt(1 - n^2 / 2) = 3.75360 (rad per unit index). The same slope from Snell's law
    at both faces: a central difference of the deviation at the symmetric incidence
    (at the minimum dD/dtheta = 0, so the partial and total derivatives agree)."""
    apex = math.radians(apex_deg)
    assert physical.deviation_slope(n, apex) == pytest.approx(want, rel=1e-12)
    theta = math.asin(n * math.sin(apex / 2.0))
    h = 1e-6
    ti, to = math.asin(math.sin(theta) / (n + h)), math.asin(math.sin(theta) / (n - h))
    up = theta + math.asin((n + h) * math.sin(apex - ti)) - apex
    down = theta + math.asin((n - h) * math.sin(apex - to)) - apex
    assert (up - down) / (2 * h) == pytest.approx(want, rel=1e-6)


def test_the_wedges_are_the_angles_between_hexagonal_faces():
    """A prism's apex is 180 degrees minus the angle between its faces' outward normals. The
    side faces of a hexagonal column have normals every 60 degrees: alternate faces (0 and 120
    degrees) make a 60-degree prism (the 22-degree halo); a side face and a basal face
    (normals 90 degrees apart) make a 90-degree prism (the 46-degree halo; Tape 1994)."""
    side = [np.array((math.cos(a), math.sin(a), 0.0)) for a in np.radians([0.0, 120.0])]
    apex_60 = math.pi - math.acos(float(side[0] @ side[1]))
    apex_90 = math.pi - math.acos(float(side[0] @ Z))
    assert physical.WEDGES["60"] == pytest.approx(apex_60, rel=1e-12)
    assert physical.WEDGES["90"] == pytest.approx(apex_90, rel=1e-12)


def test_the_suns_radius_is_its_mean_angular_radius():
    """asin(R_sun / 1 AU) = asin(6.957e8 m / 1.495978707e11 m) = 0.2665 degrees (IAU 2015
    nominal solar radius; IAU 2012 astronomical unit); the code's 0.53 / 2 degrees is within
    0.6 % of it."""
    want = math.asin(6.957e8 / 1.495978707e11)
    assert physical.SUN_RADIUS == pytest.approx(want, rel=6e-3)


def test_the_ior_of_the_facets_is_ice_at_the_sodium_line():
    """ICE_IOR is the Warren and Brandt (2008) index at 590 nm, 1.3097, to two decimals."""
    assert physical.ICE_IOR == round(1.3097, 2)
    assert physical.fresnel_f0(physical.ICE_IOR) == pytest.approx((0.31 / 2.31) ** 2, rel=1e-12)


# -- colour --------------------------------------------------------------------------------------


def _wyman_lobe(lam, mean, below, above):
    t = (lam - mean) / np.where(lam < mean, below, above)
    return np.exp(-0.5 * t * t)


def test_the_cie_fit_is_wyman_sloan_shirley_equation_2():
    """The multi-lobe fit of the CIE 1931 observer, transcribed from Wyman, Sloan and Shirley
    (2013), JCGT 2(2), section 2.1 (x: three lobes, y and z: two), every nanometre."""
    lam = np.arange(360.0, 831.0)
    g = _wyman_lobe
    x = 1.056 * g(lam, 599.8, 37.9, 31.0) + 0.362 * g(lam, 442.0, 16.0, 26.7)
    x -= 0.065 * g(lam, 501.1, 20.4, 26.2)
    y = 0.821 * g(lam, 568.8, 46.9, 40.5) + 0.286 * g(lam, 530.9, 16.3, 31.1)
    z = 1.217 * g(lam, 437.0, 11.8, 36.0) + 0.681 * g(lam, 459.0, 26.0, 13.8)
    np.testing.assert_allclose(physical.cie_xyz(lam), np.column_stack((x, y, z)), atol=1e-15)


def test_the_srgb_matrix_is_the_primaries_under_the_d65_tristimulus_white():
    """XYZ -> linear sRGB from the Rec. 709 primaries (0.64, 0.33), (0.30, 0.60), (0.15, 0.06)
    (IEC 61966-2-1) scaled so RGB (1, 1, 1) is D65's XYZ (0.95047, 1, 1.08883), the 2-degree
    tristimulus white of ASTM E308: the code's seven decimals are those values rounded, so no
    entry is off by more than half a unit of the seventh decimal."""
    xyz = lambda x, y: np.array((x / y, 1.0, (1.0 - x - y) / y))  # noqa: E731
    p = np.column_stack([xyz(0.64, 0.33), xyz(0.30, 0.60), xyz(0.15, 0.06)])
    m = np.linalg.inv(p * np.linalg.solve(p, np.array((0.95047, 1.0, 1.08883))))
    assert np.abs(physical.XYZ_TO_SRGB - m).max() <= 5e-8


def test_planck_uses_the_codata_second_radiation_constant():
    """c2 = 1.438776877e-2 m K (CODATA 2018, printed to ten digits: h c / k of the exact SI
    values h = 6.62607015e-34 J s, c = 299792458 m/s, k = 1.380649e-23 J/K, truncated). The
    spectral shape lambda^-5 / (exp(c2 / lambda T) - 1), compared as ratios to 550 nm (the
    units are relative)."""
    c2 = 1.438776877e-2
    assert 0.0 <= 6.62607015e-34 * 299792458.0 / 1.380649e-23 - c2 < 1e-11
    lam = np.array([390.0, 450.0, 650.0, 780.0]) * 1e-9
    for t in (3000.0, 6504.0):
        want = lam**-5 / np.expm1(c2 / (lam * t))
        want /= 550e-9**-5 / math.expm1(c2 / (550e-9 * t))
        got = physical.blackbody(lam * 1e9, t) / physical.blackbody(550.0, t)
        np.testing.assert_allclose(got, want, rtol=1e-12)


def test_the_white_is_d65s_correlated_colour_temperature():
    """D65's nominal 6500 K on the old second radiation constant (1.4380e-2 m K), restated on
    the 1968 value 1.4388e-2: 6500 * 1.4388 / 1.4380 = 6503.6 K, 6504 K (CIE 15:2004, 3.1)."""
    assert physical.WHITE_TEMPERATURE == round(6500.0 * 1.4388 / 1.4380)


def test_the_default_sun_is_one_watt_per_square_metre():
    """Without ``irradiance`` the lobe is that of a sun of 1 W/m^2: N = V = L gives
    F0 / (4 pi alpha^2) (D = 1 / (pi alpha^2), G2 = 1, cos_v = 1)."""
    f0 = (0.31 / 2.31) ** 2
    want = f0 / (4.0 * math.pi * 0.25**2)
    assert physical.specular_radiance(Z, Z, Z, 0.5) == pytest.approx(want, rel=1e-12)


def test_one_wavelength_outside_the_table_is_refused():
    """The table covers 390-780 nm: an array with a single value beyond it raises."""
    with pytest.raises(ValueError, match="390-780"):
        physical.ice_index(np.array([500.0, 600.0, 781.0]))

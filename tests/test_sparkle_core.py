"""core.sparkle against independent truths: the Poisson law, the smooth GGX lobe, geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from snow_addon.core import physical, sparkle

#: u on a fine midpoint grid of [0, 1): the counts' distribution is read off exactly
U = (np.arange(1_000_000) + 0.5) / 1_000_000


def test_facet_edge_of_a_grain():
    """r = 0.2 mm: a_f = pi r^2 = 1.2566e-7 m^2, d_f = sqrt(a_f) = 0.35449 mm."""
    assert float(sparkle.facet_edge(0.2e-3)) == pytest.approx(0.35449e-3, rel=1e-4)


@pytest.mark.parametrize("mean", [0.003, 0.2, 0.6, 0.95])
def test_small_counts_follow_the_poisson_law(mean):
    """Below NORMAL_FROM the count is the Poisson inverse CDF for K <= 2 (scipy's pmf) and
    gathers the rest at 3, so P(K >= 3) is the Poisson tail."""
    k = sparkle.poisson_count(mean, U)
    for j in range(3):
        assert (k == j).mean() == pytest.approx(stats.poisson.pmf(j, mean), abs=2e-6)
    assert (k >= 3).mean() == pytest.approx(stats.poisson.sf(2, mean), abs=2e-6)
    assert k.max() <= 3


@pytest.mark.parametrize("mean", [4.0, 30.0, 300.0])
def test_large_counts_have_the_poisson_mean_and_variance(mean):
    """Above NORMAL_FROM: mean within 1 % (the clamp at 0 adds 0.7 % at 4), variance within
    6 % (the logistic deviate has unit variance: sqrt 3 / pi scales ln(u / (1 - u)))."""
    k = sparkle.poisson_count(mean, U)
    assert k.mean() == pytest.approx(mean, rel=0.01)
    assert k.var() == pytest.approx(mean, rel=0.06)


def test_logistic_deviate_is_symmetric_with_unit_variance():
    """Var of the logistic law of scale s is s^2 pi^2 / 3: s = sqrt 3 / pi gives 1."""
    z = sparkle.logistic_normal(U)
    assert abs(z.mean()) < 1e-9
    assert z.var() == pytest.approx(1.0, rel=1e-3)


def test_cells_are_about_a_pixel():
    """Level floor(l) or floor(l) + 1 of l = log2(w / d_f) - 1/2: cell edges d_f 2^s between
    w / sqrt 8 and w sqrt 2, and never below the facet."""
    edge = 0.3e-3
    width = np.geomspace(2 * edge, 200 * edge, 500)
    for coin in (0.0, 0.999):
        cell = edge * np.exp2(sparkle.chosen_level(width, edge, coin))
        assert np.all(cell >= width / math.sqrt(8.0) - 1e-12)
        assert np.all(cell <= width * math.sqrt(2.0) + 1e-12)
    assert float(sparkle.level(0.1 * edge, edge)) == 0.0


@pytest.mark.parametrize("level", [0, 3, 9])  # counts of mean ~1e-4, 0.01 and 24
@pytest.mark.parametrize(
    ("view", "light"), [((0.0, -0.5, 0.866), (0.3, 0.7, 0.648)), ((0.0, 0.0, 1.0), (0.0, 0.8, 0.6))]
)
def test_mean_sparkle_light_is_the_smooth_ggx_lobe(level, view, light):
    """Over many cells, K facets covering c of the cell, each at its facet radiance, average to
    F(V.H) D(H.N) G2 E / (4 N.V) (core.physical.specular_radiance) at every level: the
    sparkles converge to the smooth lobe with distance, and no level adds or loses light."""
    normal = np.array((0.0, 0.0, 1.0))
    view, light = np.array(view) / np.linalg.norm(view), np.array(light) / np.linalg.norm(light)
    half = (view + light) / np.linalg.norm(view + light)
    roughness, glint_angle, cuts = 0.9, math.radians(0.5), 1.2
    alpha, alpha_f = roughness**2, float(sparkle.sun_sparkle_alpha(glint_angle))
    p = sparkle.mirror_probability(half[2], view[2], light[2], alpha, alpha_f)
    mean = sparkle.facets_per_cell(level, cuts) * p
    count = sparkle.poisson_count(mean, U)
    share = sparkle.coverage(count, level, cuts, view @ half, view[2])
    light_out = (share * sparkle.facet_radiance(view @ half, alpha_f)).mean()
    smooth = float(physical.specular_radiance(normal, view, light, roughness))
    assert light_out == pytest.approx(smooth, rel=0.025)


def test_a_sparkle_of_settled_snow_at_two_metres():
    """A 0.2 mm grain's facet (0.126 mm^2) in a 1 mm^2 pixel mirrors a 30 degree side sun at
    V.H = cos 40 degrees: F(0.766) = 0.0219 (ice, n = 1.31, Fresnel's equations), 4 pi
    alpha_f^2 = 3.45e-4 for a 0.25 degree facet (alpha_f = 0.00524), so the pixel's radiance
    is 0.1257 x 0.0219 / (3.45e-4 x 0.766) = 10.4 E, against snow of albedo 0.94 lit at 60
    degrees from its normal: 0.94 x 0.5 / pi = 0.150 E: 69 x the snow."""
    alpha_f = float(sparkle.sun_sparkle_alpha(math.radians(0.25)))
    assert alpha_f == pytest.approx(0.00524, rel=0.01)
    share = float(sparkle.coverage(1, 0, 1.0, 1.0, 1.0)) * (sparkle.facet_edge(0.2e-3) / 1e-3) ** 2
    pixel = share * float(sparkle.facet_radiance(math.cos(math.radians(40.0)), alpha_f))
    assert pixel == pytest.approx(10.4, rel=0.01)
    assert pixel / (0.94 * 0.5 / math.pi) > 10.0

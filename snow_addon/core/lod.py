"""Crystal level of detail: crystals never smaller than a set number of pixels on screen.

A crystal far smaller than a pixel is found by a point sample only now and then: the sparkles
of a distant slope flicker with the sampling seed and thin out (scripts/bench/glints.py
measured 20.7 bright pixels/m^2 at 2 m and 0.01 at 16 m for 4 mm crystals). Level ``s``
merges 2 x 2 x 2 lattice cells into one crystal of 2^s times the edge, 4^s times the area on
the surface, and widens its glint cone so that 4^s times the share of crystals sparkles: the
sparkles per m^2 and their mean energy stay those of the true crystals; only their size on
screen is kept at about ``pixels`` pixels. Far enough, the sparkles become the smooth lobe.

- empirical mode: cone half-angle theta_s = 2^s theta_0, glint radiance times
  (1 - cos theta_0) / (1 - cos theta_s) (the mean of the thesis's linear ramp over facing
  vectors uniform on the hemisphere is (1 - cos theta) / 2);
- physical mode: facet lobe alpha_c,s = 2^s alpha_c,0 (a normalised Beckmann lobe: its peak
  falls as it widens) and the facets' own GGX alpha_s^2 = alpha^2 + alpha_c,0^2 - alpha_c,s^2,
  so the mean over crystals (the convolution of the two, whose alpha^2 add) stays the smooth
  lobe. The widening stops at alpha_c,s <= 0.3 alpha (physical; the alpha^2 sum is exact only
  for a narrow lobe: the mean lobe's peak is then within 1 % at alpha 0.81, 4.5 % at 0.49 and
  6.5 % at 0.25, by quadrature: tests/test_lod_pins.py) and at theta_s <= 30 deg and below
  the horizon (empirical: a cone reaching below the horizon holds fewer facing vectors; at
  85 deg from the normal a 16 deg cone lost 24 % of the glints).

Between levels, each crystal of the coarser level is either merged or split, by its own random
number against the fraction of the level: no blend, no flicker, and the switch moves one crystal
at a time as the camera moves. The numpy formulas here are the reference of the shader's nodes.
"""

from __future__ import annotations

import numpy as np

from . import physical

CONE_MAX = np.radians(30.0)  # widest glint cone a merged crystal may get (empirical mode)
FACET_SHARE_MAX = 0.3  # widest facet lobe, in units of the facets' alpha (see lobe error)
#: Smallest |N.V| of the footprint stretch (shader and here): at grazing views the footprint
#: grows as 1 / sqrt|N.V| up to sqrt 10 (about 84 degrees), not without bound
COS_VIEW_MIN = 0.1


def footprint(distance, cos_view, per_metre, constant=0.0) -> np.ndarray:
    """Width (m) a pixel covers on the surface: ``per_metre`` m per m of view distance (a
    perspective camera) plus ``constant`` m (an orthographic one), over sqrt |N.V| (the
    geometric mean of the two axes of the stretched footprint, |N.V| >= COS_VIEW_MIN)."""
    width = np.asarray(per_metre) * np.asarray(distance) + constant
    return width / np.sqrt(np.maximum(np.abs(cos_view), COS_VIEW_MIN))


def top_level(glint_angle, facet_roughness, physical_mode=0.0) -> np.ndarray:
    """Highest level (an integer >= 0) that keeps the cone or the facet lobe within bounds;
    a physical-mode blend mixes the two bounds before the floor."""
    alpha = np.asarray(facet_roughness, dtype=np.float64) ** 2
    alpha_c = physical.facet_alpha(glint_angle)
    phys = np.log2(np.maximum(FACET_SHARE_MAX * alpha / alpha_c, 1.0))
    emp = np.log2(np.maximum(CONE_MAX / np.asarray(glint_angle, dtype=np.float64), 1.0))
    return np.floor(emp + (phys - emp) * np.asarray(physical_mode))


def horizon_ratio(glint_angle, axis_elevation) -> np.ndarray:
    """Bound on 2^l that keeps an empirical cone above the horizon: sin(e) / (2 theta_0), ``e``
    the elevation (rad) of its axis (V or H) over the surface plane. floor(l) + 1 levels then
    give a half-angle of at most sin e <= e (one level of margin, no arcsine per pixel)."""
    return np.sin(np.asarray(axis_elevation, dtype=np.float64)) / (2.0 * np.asarray(glint_angle))


def level(width, density, pixels, top, horizon=np.inf) -> np.ndarray:
    """Continuous level log2(2 pixels width / cell edge) in [0, top], cell edge density^-1/2
    (m): crystals of floor and floor + 1 are at least ``pixels`` pixels (up to four times that)
    unless the top level or ``horizon`` (horizon_ratio, empirical mode) stops them. ``pixels``
    0 turns the level of detail off (always 0)."""
    ratio = 2.0 * np.asarray(pixels) * np.asarray(width) * np.sqrt(np.asarray(density))
    return np.clip(np.log2(np.maximum(np.minimum(ratio, horizon), 1.0)), 0.0, top)


def chosen_level(continuous, coarse_random) -> np.ndarray:
    """The level a crystal takes: floor(l) + 1 where the random number of its cell at that
    coarser level is below the fraction of l, else floor(l)."""
    base = np.floor(continuous)
    return base + (np.asarray(coarse_random) < continuous - base)


def cone(glint_angle, level) -> np.ndarray:
    """Glint cone half-angle (rad) of a crystal of ``level`` (empirical mode and prisms)."""
    return np.asarray(glint_angle) * np.exp2(level)


def cone_scale(glint_angle, level) -> np.ndarray:
    """Radiance factor (1 - cos theta_0) / (1 - cos theta_s) that keeps the mean glint energy."""
    theta0 = np.asarray(glint_angle, dtype=np.float64)
    return (1.0 - np.cos(theta0)) / (1.0 - np.cos(cone(theta0, level)))


def facet_alphas(glint_angle, facet_roughness, level) -> tuple[np.ndarray, np.ndarray]:
    """(GGX alpha of the facet tilts, Beckmann alpha of each facet's lobe) at ``level``."""
    alpha = np.asarray(facet_roughness, dtype=np.float64) ** 2
    alpha_c0 = physical.facet_alpha(glint_angle)
    alpha_c = alpha_c0 * np.exp2(level)
    return np.sqrt(np.maximum(alpha**2 + alpha_c0**2 - alpha_c**2, 0.0)), alpha_c

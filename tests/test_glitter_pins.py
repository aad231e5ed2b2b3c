"""core.glitter's prism colours against the HSV -> RGB conversion of Python's colorsys (issue
34; kept apart from the sparkle model's tests, which issue 30 reworks)."""

from __future__ import annotations

import colorsys

import numpy as np
import pytest

from snow_addon.core import glitter


@pytest.mark.parametrize("saturation", [0.0, 0.3, 0.8, 1.0])
def test_prism_colours_are_hsv_at_value_one(saturation):
    """Hues on a fine grid, the six sector boundaries k/6 and points just either side of them,
    and hues past 1 (wrapped: hue 1.25 is hue 0.25)."""
    edges = np.arange(7) / 6.0
    hues = np.concatenate((np.linspace(0.0, 1.0, 241), edges, edges + 1e-9, edges[1:] - 1e-9))
    want = [colorsys.hsv_to_rgb(h % 1.0, saturation, 1.0) for h in hues]
    got = glitter.prism_colors(hues, saturation)
    np.testing.assert_allclose(got, want, atol=1e-12)
    wrapped = glitter.prism_colors(hues + 1.0, saturation)
    np.testing.assert_allclose(wrapped, want, atol=1e-7)


def test_the_default_saturation_and_the_primaries():
    """Hue 0 is red, 1/3 green, 2/3 blue; the default saturation 0.8 leaves 0.2 of white."""
    got = glitter.prism_colors(np.array([0.0, 1.0 / 3.0, 2.0 / 3.0]))
    np.testing.assert_allclose(got, 0.2 + 0.8 * np.eye(3), atol=1e-12)
    assert got.shape == (3, 3) and got.dtype == np.float64

"""core.bloom's constants from their definitions (issue 34): Rec. 709 luminance, the thesis's
kernels, the threshold's rule and what it leaves alone (alpha), the parameters' types."""

from __future__ import annotations

import numpy as np
import pytest

from snow_addon.core import bloom, snow_optics

#: ITU-R BT.709-6 (2015), part 2, item 3.2: E'Y = 0.2126 E'R + 0.7152 E'G + 0.0722 E'B
BT709_LUMA = (0.2126, 0.7152, 0.0722)
#: The thesis's four Gaussian kernels (thesis 3.2.1, Figure 4): 5x5, 11x11, 21x21, 41x41 px
THESIS_WIDTHS = (5, 11, 21, 41)


def _primaries_y_row():
    """The Y row of linear sRGB -> XYZ: the Rec. 709 primaries (0.64, 0.33), (0.30, 0.60),
    (0.15, 0.06) scaled so that RGB (1, 1, 1) is the D65 white (0.3127, 0.3290) at Y = 1."""
    xyz = lambda x, y: np.array((x / y, 1.0, (1.0 - x - y) / y))  # noqa: E731
    p = np.column_stack([xyz(0.64, 0.33), xyz(0.30, 0.60), xyz(0.15, 0.06)])
    return (p * np.linalg.solve(p, xyz(0.3127, 0.3290)))[1]


def test_the_luminance_weights_are_rec_709():
    """The weights are BT.709's published ones, which are the primaries' Y row (0.212639,
    0.715169, 0.072192) to four decimals; the same in core.snow_optics."""
    y = _primaries_y_row()
    assert tuple(np.round(y, 4)) == BT709_LUMA
    assert tuple(bloom.LUMINANCE) == BT709_LUMA
    assert tuple(snow_optics.LUMINANCE) == BT709_LUMA


def test_luminance_of_a_pixel_by_hand():
    """(1, 2, 3): 0.2126 + 1.4304 + 0.2166 = 1.8596; the fourth channel (alpha) is no colour."""
    img = np.array([[[1.0, 2.0, 3.0, 9.0], [1.0, 0.0, 0.0, 0.0]]])
    np.testing.assert_allclose(bloom.luminance(img), [[1.8596, 0.2126]], rtol=1e-12)


def test_the_threshold_scales_colour_not_alpha():
    """glint * max(0, 1 - t / L): (2, 2, 2) has L = 2; t = 0.5 keeps 3/4 of it, t = 3 none; a
    sparkle's alpha is coverage, not light, and is returned as it came."""
    g = np.array([[[2.0, 2.0, 2.0, 0.7], [0.0, 0.0, 0.0, 0.4]]])
    half = bloom.threshold_glints(g, 0.5)
    np.testing.assert_allclose(half[0, 0], (1.5, 1.5, 1.5, 0.7), rtol=1e-12)
    np.testing.assert_allclose(half[0, 1], (0.0, 0.0, 0.0, 0.4))
    none = bloom.threshold_glints(g, 3.0)
    np.testing.assert_allclose(none[0, :, :3], 0.0)
    np.testing.assert_allclose(none[0, :, 3], (0.7, 0.4))


@pytest.mark.parametrize("width", THESIS_WIDTHS)
def test_a_thesis_kernel_of_width_n_has_n_taps_at_1080_pixels(width):
    """At the reference height a kernel N pixels wide is Blender size (N - 1) / 2 with
    2 ceil(size) + 1 = N taps; a 4K frame (2160 px) doubles the size."""
    radii = dict(zip(THESIS_WIDTHS, bloom.blur_radii(1080), strict=True))
    assert radii[width] == (width - 1) / 2
    assert len(bloom.gaussian_weights(radii[width])) == width
    assert dict(zip(THESIS_WIDTHS, bloom.blur_radii(2160), strict=True))[width] == width - 1


def test_the_default_kernels_are_the_theses():
    assert tuple(bloom.THESIS_KERNELS) == THESIS_WIDTHS
    assert bloom.blur_radii() == (2.0, 5.0, 10.0, 20.0)


def test_the_default_threshold_blooms_the_brighter_half_of_default_sparkles():
    """The default threshold keeps the brighter half of default sparkles (white, radiance
    uniform between 0 and the default intensity): half of them, +-2.5 % (4000 sparkles: the
    share's standard deviation is 0.8 %; a threshold 10 % off moves it by 5 %)."""
    g = bloom.sparkle_image(100, 100, 4000, seed=4)
    lit = bloom.luminance(g) > 0.0
    kept = bloom.luminance(bloom.threshold_glints(g, bloom.DEFAULT_BLOOM["threshold"])) > 0.0
    assert kept.sum() / lit.sum() == pytest.approx(0.5, abs=0.025)


def test_validated_bloom_values_come_out_as_floats():
    """ints, floats and numpy numbers give Python floats (the weights a tuple of them); bools,
    strings, NaN and negative values are refused."""
    out = bloom.validate_params(
        {
            "strength": 3,
            "size_scale": np.float32(0.5),
            "threshold": np.int64(7),
            "weights": [1, 2, 3, 4],
        }
    )
    assert out == {
        "strength": 3.0,
        "size_scale": 0.5,
        "threshold": 7.0,
        "weights": (1.0, 2.0, 3.0, 4.0),
    }
    assert all(type(v) is float for v in (out["strength"], out["size_scale"], out["threshold"]))
    assert type(out["weights"]) is tuple and all(type(w) is float for w in out["weights"])
    for bad in (False, "1", float("inf"), -0.5, None):
        with pytest.raises(ValueError, match="'strength' must be a number >= 0"):
            bloom.validate_params({"strength": bad})
    with pytest.raises(ValueError, match="'weights'"):
        bloom.validate_params({"weights": [1.0, 1.0, True, 1.0]})


def test_the_default_weights_fall_off_with_the_kernel_size():
    """DEFAULT_BLOOM's rule: the wider the blur, the smaller its weight (a haze is the widest
    blur dominating); each about half the one before (to within 0.01)."""
    w = bloom.DEFAULT_BLOOM["weights"]
    pairs = list(zip(w[:-1], w[1:], strict=True))
    assert len(w) == len(THESIS_WIDTHS) and all(a > b > 0 for a, b in pairs)
    assert all(abs(b - a / 2) <= 0.01 for a, b in pairs)

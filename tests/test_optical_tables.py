"""The optical data tables of core.physical and core.snow_optics, entry by entry, against this
file's own transcriptions of their sources (issue 34), and their interpolation against the
sources' precision."""

from __future__ import annotations

import numpy as np
import pytest

from snow_addon.core import physical, snow_optics

#: Warren, S. G. and Brandt, R. E. (2008), J. Geophys. Res. 113, D14220: ice Ih at 266 K,
#: (wavelength um, real index, imaginary index), 0.39-1.00 um, transcribed from the authors'
#: table as the refractiveindex.info database holds it (database/data/main/H2O/nk/
#: Warren-2008.yml, CC0).
WARREN_BRANDT_2008 = """
0.390 1.3203 2.0E-011    0.400 1.3194 2.365E-011  0.410 1.3185 2.669E-011
0.420 1.3177 3.135E-011  0.430 1.3170 4.140E-011  0.440 1.3163 6.268E-011
0.450 1.3157 9.239E-011  0.460 1.3151 1.325E-010  0.470 1.3145 1.956E-010
0.480 1.3140 2.861E-010  0.490 1.3135 4.172E-010  0.500 1.3130 5.889E-010
0.510 1.3126 8.036E-010  0.520 1.3121 1.076E-009  0.530 1.3117 1.409E-009
0.540 1.3114 1.813E-009  0.550 1.3110 2.289E-009  0.560 1.3106 2.839E-009
0.570 1.3103 3.461E-009  0.580 1.3100 4.159E-009  0.590 1.3097 4.930E-009
0.600 1.3094 5.730E-009  0.610 1.3091 6.890E-009  0.620 1.3088 8.580E-009
0.630 1.3085 1.040E-008  0.640 1.3083 1.220E-008  0.650 1.3080 1.430E-008
0.660 1.3078 1.660E-008  0.670 1.3076 1.890E-008  0.680 1.3073 2.090E-008
0.690 1.3071 2.400E-008  0.700 1.3069 2.900E-008  0.710 1.3067 3.440E-008
0.720 1.3065 4.030E-008  0.730 1.3062 4.300E-008  0.740 1.3060 4.920E-008
0.750 1.3059 5.870E-008  0.760 1.3057 7.080E-008  0.770 1.3055 8.580E-008
0.780 1.3053 1.020E-007  0.790 1.3051 1.180E-007  0.800 1.3049 1.340E-007
0.810 1.3047 1.400E-007  0.820 1.3046 1.430E-007  0.830 1.3044 1.450E-007
0.840 1.3042 1.510E-007  0.850 1.3040 1.830E-007  0.860 1.3039 2.150E-007
0.870 1.3037 2.650E-007  0.880 1.3035 3.350E-007  0.890 1.3033 3.920E-007
0.900 1.3032 4.200E-007  0.910 1.3030 4.440E-007  0.920 1.3028 4.740E-007
0.930 1.3027 5.110E-007  0.940 1.3025 5.530E-007  0.950 1.3023 6.020E-007
0.960 1.3022 7.550E-007  0.970 1.3020 9.260E-007  0.980 1.3019 1.120E-006
0.990 1.3017 1.330E-006  1.000 1.3015 1.620E-006
"""

#: CIE standard illuminant D65, relative spectral power, 380-780 nm every 10 nm (CIE 15:2004,
#: table T.1; ISO 11664-2:2007).
CIE_D65 = """
380 49.9755  390 54.6482  400 82.7549  410 91.4860  420 93.4318  430 86.6823  440 104.865
450 117.008  460 117.812  470 114.861  480 115.923  490 108.811  500 109.354  510 107.802
520 104.790  530 107.689  540 104.405  550 104.046  560 100.000  570 96.3342  580 95.7880
590 88.6856  600 90.0062  610 89.5991  620 87.6987  630 83.2886  640 83.6992  650 80.0268
660 80.2146  670 82.2778  680 78.2842  690 69.7213  700 71.6091  710 74.3490  720 61.6040
730 69.8856  740 75.0870  750 63.5927  760 46.4182  770 66.8054  780 63.3828
"""


def _columns(text: str, width: int) -> np.ndarray:
    return np.array(text.split(), dtype=np.float64).reshape(-1, width)


WB = _columns(WARREN_BRANDT_2008, 3)
D65 = _columns(CIE_D65, 2)


def test_the_transcriptions_are_whole():
    """Every 10 nm, no row missing or repeated: 390-1000 nm (62 rows), 380-780 nm (41)."""
    np.testing.assert_allclose(WB[:, 0] * 1e3, np.arange(390.0, 1001.0, 10.0), atol=1e-9)
    np.testing.assert_array_equal(D65[:, 0], np.arange(380.0, 781.0, 10.0))


def test_the_real_index_is_warren_and_brandt_entry_by_entry():
    """ICE_INDEX (390-780 nm) is the source's real part, every entry, exactly as printed."""
    visible = WB[:, 0] <= 0.780 + 1e-9
    np.testing.assert_allclose(physical.ICE_WAVELENGTHS, WB[visible, 0] * 1e3, atol=1e-9)
    np.testing.assert_array_equal(physical.ICE_INDEX, WB[visible, 1])


def test_the_imaginary_index_is_warren_and_brandt_entry_by_entry():
    """ICE_K (390-1000 nm) is the source's imaginary part, every entry, exactly as printed."""
    np.testing.assert_allclose(snow_optics.ICE_K_WAVELENGTHS, WB[:, 0] * 1e3, atol=1e-9)
    np.testing.assert_array_equal(snow_optics.ICE_K, WB[:, 2])


def test_d65_is_the_cie_table_entry_by_entry():
    np.testing.assert_array_equal(snow_optics.D65_WAVELENGTHS, D65[:, 0])
    np.testing.assert_array_equal(snow_optics.D65, D65[:, 1])


def test_the_tables_are_met_at_their_rows():
    """Interpolation passes through every row: the index, chi (log-linear) and D65."""
    lam = WB[:, 0] * 1e3
    visible = lam <= 780.0
    np.testing.assert_allclose(physical.ice_index(lam[visible]), WB[visible, 1], rtol=1e-15)
    np.testing.assert_allclose(snow_optics.ice_absorption_index(lam), WB[:, 2], rtol=1e-12)
    np.testing.assert_allclose(snow_optics.d65(D65[:, 0]), D65[:, 1], rtol=1e-15)


def test_the_index_between_rows_is_within_the_tables_precision():
    """The source prints n to four decimals (rounding: +-5e-5). Between two rows the linear
    interpolation differs from the parabola through that row pair and the next (a smooth curve
    through the table) by |second difference| / 8 <= 1e-4 / 8: within the rounding. Checked
    at every 5 nm midpoint, and the midpoint is the mean of its rows (linear)."""
    lam, n = WB[WB[:, 0] <= 0.780 + 1e-9, 0] * 1e3, WB[WB[:, 0] <= 0.780 + 1e-9, 1]
    mid = physical.ice_index(lam[:-1] + 5.0)
    np.testing.assert_allclose(mid, (n[:-1] + n[1:]) / 2, rtol=1e-15)
    for k in range(len(lam) - 2):
        parabola = np.polyfit(lam[k : k + 3], n[k : k + 3], 2)
        assert abs(np.polyval(parabola, lam[k] + 5.0) - mid[k]) <= 5e-5


def test_chi_between_rows_is_within_the_measurements_uncertainty():
    """chi spans five decades: it is interpolated linearly in log chi (as Warren and Brandt
    interpolate it themselves), so a midpoint is the geometric mean of its rows. That stays
    within 2 % of the log-parabola through the row pair and the next everywhere, inside the
    uncertainty of the measured visible absorption of ice (+-3.5 % at 390-400 nm in the table of
    Picard, Libois and Arnaud 2016, The Cryosphere 10, 2655, whose values differ from these
    by an order of magnitude)."""
    lam, chi = WB[:, 0] * 1e3, WB[:, 2]
    mid = snow_optics.ice_absorption_index(lam[:-1] + 5.0)
    np.testing.assert_allclose(mid, np.sqrt(chi[:-1] * chi[1:]), rtol=1e-12)
    for k in range(len(lam) - 2):
        parabola = np.polyfit(lam[k : k + 3], np.log(chi[k : k + 3]), 2)
        assert abs(np.exp(np.polyval(parabola, lam[k] + 5.0)) / mid[k] - 1.0) <= 0.02


@pytest.mark.parametrize("lam", [389.9, 780.1])
def test_the_index_table_ends_at_the_visible(lam):
    with pytest.raises(ValueError, match="390-780"):
        physical.ice_index(lam)


def test_the_d65_white_point_is_the_cies():
    """D65's chromaticity x = 0.31272, y = 0.32903 (CIE 15:2004, table T.3, 2-degree
    observer), to the four decimals of IEC 61966-2-1: (0.3127, 0.3290)."""
    assert snow_optics.D65_XY == (round(0.31272, 4), round(0.32903, 4))

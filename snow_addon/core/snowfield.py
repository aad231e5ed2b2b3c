"""Snow surface types from measured snow roughness, seeded and tileable (numpy only).

Every type is a height grid over [-size/2, size/2]^2 (Z up, metres; the vertex layout of
``terrain.height_field``). All but Thesis are synthesised on a periodic grid, so a tile's last
row and column repeat its first and copies placed ``size`` apart join without a seam.

A field is the sum of named components:

- ``texture``: the small-scale snow roughness every type carries, a two-regime fractal (fBm)
  spectrum. Fresh snow shows two scaling regimes, crystal-sized and a larger
  ballistic-deposition regime, split by the size of the aggregated crystals (Manes et al. 2008,
  WRR 44, W11407, doi:10.1029/2007WR006689). Their crossover length and exponents could not be
  read from the sources available to us; the values used are Fassnacht, Williams and Corrao's
  (2009, Ecological Complexity 6, 221-229): profile fractal dimension D = 1.77 between 0.1 and
  1 cm, D = 1.53-1.56 at longer scales (so the crossover is at 1 cm), random roughness RR about
  2 mm through the accumulation season, doubling to about 4 mm in melt;
- ``forms``: the type's bedforms (ripples and drifts, sastrugi, sun cups);
- ``ground``: a gentle swell of the ground under fresh snow (terrain, not snow roughness).

Sources of the bedform numbers are given with each type below. Where a number has no source we
say so: those are our choices, made by rendering.
"""

from __future__ import annotations

import functools
from collections.abc import Generator
from dataclasses import dataclass, replace

import numpy as np

from . import curvature, roughness, terrain

TYPES = ("thesis", "fresh", "wind_packed", "sastrugi", "melt")
#: the types synthesised on a periodic grid (all but Thesis): they tile (sample_heights)
TILEABLE = tuple(k for k in TYPES if k != "thesis")
#: the types whose forms follow the wind direction
WIND_TYPES = ("wind_packed", "sastrugi")
LABELS = {
    "thesis": "Smoothed Noise",
    "fresh": "Fresh Powder",
    "wind_packed": "Wind-Packed",
    "sastrugi": "Sastrugi",
    "melt": "Melt",
}
DESCRIPTIONS = {
    "thesis": "Random bumps smoothed by box filters, one length scale (the original model's)",
    "fresh": "Fresh snow without wind: a fine two-regime fractal texture on a gentle swell",
    "wind_packed": "Ripples and drifts across the wind, with steep lee faces",
    "sastrugi": "Sharp ridges along the wind, their steep edge facing it",
    "melt": "Sun cups: smooth hollows parted by sharp ridges, under a refrozen crust",
}
#: the surface settings only the Thesis type reads, and those only the other types read
THESIS_KEYS = ("amplitude", "smooth_passes", "drift_amplitude", "drift_scale")
TYPE_KEYS = ("wind_direction", "feature_size", "relief", "age")

#: fewest vertices per side of a tileable type (the Thesis field takes 2): its last row and
#: column repeat the first, so 3 is the smallest tile with two heights per side
MIN_RESOLUTION = 3

#: crossover between the crystal and deposition regimes (m): the 1 cm scale break of Fassnacht
#: et al. 2009 (Manes et al. 2008 give the concept, not a value we could find)
CROSSOVER = 0.01
#: profile Hurst exponents H = 2 - D above and below the crossover (Fassnacht et al. 2009)
HURST_LARGE = 2.0 - 1.55
HURST_SMALL = 2.0 - 1.77
#: wavelength (m) beyond which the deposition regime saturates (is flat): the 1 m profile
#: length over which RR is reported (longer waves are the swell, drifts and bedforms)
TEXTURE_OUTER = 1.0
#: smallest wavelength (m) of the texture: a small crystal's size (0.2 mm)
TEXTURE_INNER = 0.0002
#: mesh wavelengths above HANDOVER grid spacings carry the texture, the shader the rest
HANDOVER = 6.0


@dataclass(frozen=True)
class FieldSettings:
    """One snow surface type and its physical parameters.

    ``wind_direction``: degrees counter-clockwise from +X the wind blows towards.
    ``feature_size``: metres (fresh: the ground swell's wavelength; wind-packed: ripple
    wavelength; sastrugi: spacing across the wind; melt: sun-cup diameter).
    ``relief``: metres (fresh: swell height; wind-packed: drift height; sastrugi: height;
    melt: cup depth). ``age``: days since the snow fell (fresh) or since melt began (melt).
    ``texture_rr``: the texture's random roughness (m). None takes the type's default.
    """

    kind: str = "fresh"
    resolution: int = 256
    size: float = 8.0
    seed: int = 0
    wind_direction: float = 0.0
    feature_size: float | None = None
    relief: float | None = None
    age: float = 0.0
    texture_rr: float | None = None


#: per type: (feature_size m, relief m, texture RR m)
DEFAULTS = {
    "fresh": (3.0, 0.06, 0.002),
    "wind_packed": (0.2, 0.05, 0.002),
    "sastrugi": (0.6, 0.08, 0.002),
    "melt": (0.4, 0.06, 0.004),
}


def resolved(settings: FieldSettings) -> FieldSettings:
    """``settings`` with the type's defaults filled in and everything checked."""
    if settings.kind not in TYPES:
        raise ValueError(f"unknown snow surface type {settings.kind!r}; one of {TYPES}")
    if settings.kind != "thesis" and int(settings.resolution) < MIN_RESOLUTION:
        raise ValueError(
            f"{LABELS[settings.kind]} needs a resolution of at least {MIN_RESOLUTION} vertices "
            f"per side (a tile of 2 is one vertex repeated: flat), got {settings.resolution}"
        )
    if not (np.isfinite(settings.size) and settings.size > 0):
        raise ValueError(f"size must be a positive number of metres, got {settings.size}")
    if settings.kind == "thesis":
        return settings
    feature, relief, rr = DEFAULTS[settings.kind]
    out = replace(
        settings,
        feature_size=feature if settings.feature_size is None else settings.feature_size,
        relief=relief if settings.relief is None else settings.relief,
        texture_rr=rr if settings.texture_rr is None else settings.texture_rr,
    )
    if not (out.feature_size > 0 and out.relief >= 0 and out.texture_rr >= 0 and out.age >= 0):
        raise ValueError(
            f"{LABELS[out.kind]}: feature size must be > 0 m; relief, texture roughness and age "
            f"must be >= 0 (got {out.feature_size}, {out.relief}, {out.texture_rr}, {out.age})"
        )
    return out


def spacing(settings: FieldSettings) -> float:
    """Grid spacing (m) between neighbouring vertices."""
    return float(settings.size) / (int(settings.resolution) - 1)


# -- spectral synthesis on the periodic grid --------------------------------------------------


def _wavenumbers(n: int, dx: float, wind_direction: float):
    """Angular wavenumbers (rad/m) along and across the wind on an n x n periodic grid."""
    k = 2.0 * np.pi * np.fft.fftfreq(n, dx)
    kx, ky = np.meshgrid(k, k)
    a = np.radians(wind_direction)
    return kx * np.cos(a) + ky * np.sin(a), -kx * np.sin(a) + ky * np.cos(a)


def _synthesise(power: np.ndarray, rms: float, rng: np.random.Generator) -> np.ndarray:
    """A real periodic Gaussian field whose spectrum is ``power`` (any scale), scaled so its
    expected variance is ``rms``^2 (white noise of unit variance filtered in Fourier space)."""
    power = np.where(np.isfinite(power), power, 0.0)
    power[0, 0] = 0.0
    mean = power.mean()
    if mean <= 0 or rms == 0:
        return np.zeros(power.shape)
    return _filtered(rng.standard_normal(power.shape), np.sqrt(power / mean) * rms)


def _filtered(white: np.ndarray, amplitude: np.ndarray) -> np.ndarray:
    """Re ifft2(fft2(white) * amplitude) for real ``white`` and ``amplitude``, through the half
    spectrum of the real transforms (half the work). The spectrum of a real field is Hermitian,
    so the real part is the filter by the even part (a[k] + a[-k]) / 2 of the amplitude: equal
    to ``amplitude`` where it is a function of |k| (on an even grid its Nyquist row and column
    are not: their -k is the same index)."""
    rows, cols = white.shape
    half = np.arange(cols // 2 + 1)
    mirror = amplitude[np.ix_(-np.arange(rows) % rows, -half % cols)]
    even = 0.5 * (amplitude[:, half] + mirror)
    return np.fft.irfft2(np.fft.rfft2(white) * even, s=white.shape)


def _regime(k: np.ndarray, outer: float, hurst: float) -> np.ndarray:
    """fBm power k^-(2 + 2 hurst), flat below 2 pi / outer, zero past TEXTURE_INNER."""
    q = np.maximum(k, 2.0 * np.pi / outer)
    return q ** -(2.0 + 2.0 * hurst) * (k <= 2.0 * np.pi / TEXTURE_INNER)


def _regime_variance(outer: float, hurst: float) -> float:
    """Radial integral of :func:`_regime` (its variance up to a constant factor)."""
    k = np.geomspace(1e-3, 2.0 * np.pi / TEXTURE_INNER, 6000)
    y = _regime(k, outer, hurst) * k
    return float(np.sum((y[1:] + y[:-1]) * np.diff(k)) / 2.0)


def texture_power(k: np.ndarray, age: float = 0.0) -> np.ndarray:
    """Relative 2-D power spectrum of the snow texture at angular wavenumbers ``k`` (rad/m).

    Two fractal regimes (Manes et al. 2008): the deposition regime (Hurst HURST_LARGE, flat
    beyond TEXTURE_OUTER) and the crystal regime (HURST_SMALL, flat beyond CROSSOVER), scaled
    so that their variograms cross at CROSSOVER, the crossover length's definition: the
    crystal regime's variance is the deposition regime's semivariogram there,
    (CROSSOVER / TEXTURE_OUTER)^(2 HURST_LARGE) of its own. ``age`` (days) rounds off the
    smallest scales as metamorphism does (Fassnacht et al. 2009 and their 2004 laboratory runs
    found roughness falling as fresh crystals metamorphose): a Gaussian cut-off at
    TEXTURE_INNER x (1 + age). That rate is our choice; we found none published."""
    k = np.abs(np.asarray(k, dtype=np.float64))
    small = (CROSSOVER / TEXTURE_OUTER) ** (2.0 * HURST_LARGE)
    power = _regime(k, TEXTURE_OUTER, HURST_LARGE) / _regime_variance(TEXTURE_OUTER, HURST_LARGE)
    power = power + small * _regime(k, CROSSOVER, HURST_SMALL) / _regime_variance(
        CROSSOVER, HURST_SMALL
    )
    smoothing = TEXTURE_INNER * (1.0 + float(age)) / (2.0 * np.pi)
    return power * np.exp(-((k * smoothing) ** 2))


def mesh_weight(k: np.ndarray, dx: float) -> np.ndarray:
    """Share (0..1) of the texture power at wavenumber ``k`` that a mesh of spacing ``dx`` m
    carries; the shader's micro relief carries 1 - weight, so the two add to one spectrum.
    A smooth step at the wavelength HANDOVER x dx, where linear interpolation between vertices
    still keeps about 95 % of the power."""
    kh = 2.0 * np.pi / (HANDOVER * dx)
    return 1.0 / (1.0 + (np.abs(k) / kh) ** 8)


def _radial_integral(y: np.ndarray, k: np.ndarray) -> float:
    """Trapezoid rule (numpy 1.26 and 2.x spell it differently)."""
    return float(np.sum((y[1:] + y[:-1]) * np.diff(k)) / 2.0)


_RADIAL_K = np.geomspace(1e-2, 2.0 * np.pi / TEXTURE_INNER, 4000)


def _radial_share(weight) -> float:
    """Share of the texture variance that ``weight(k)`` keeps (isotropic radial quadrature)."""
    density = texture_power(_RADIAL_K) * _RADIAL_K
    return _radial_integral(density * weight(_RADIAL_K), _RADIAL_K) / _radial_integral(
        density, _RADIAL_K
    )


def texture_density(k: np.ndarray, texture_rr: float, age: float = 0.0) -> np.ndarray:
    """Absolute 2-D power spectral density (m^2 per (rad/m)^2) of a texture whose random
    roughness is ``texture_rr`` (m): its integral over d^2k / (2 pi)^2 is the texture's
    variance, (texture_rr / rr_per_rms())^2."""
    sigma = texture_rr / rr_per_rms()
    total = _radial_integral(texture_power(_RADIAL_K) * _RADIAL_K, _RADIAL_K) / (2.0 * np.pi)
    return sigma**2 * texture_power(k, age) / total


@functools.cache
def rr_per_rms(window: float = roughness.RR_WINDOW) -> float:
    """Expected random roughness (on ``window``-metre profiles, roughness.random_roughness) of
    the texture per unit RMS height: sqrt(E[residual^2]) of a detrended window, from the
    profile covariance of the spectrum (a Toeplitz matrix and the projection off a line)."""
    n, m = 2048, 257
    dx = window / (m - 1)
    k = 2.0 * np.pi * np.fft.fftfreq(n, dx)
    # the profile spectrum sums the isotropic 2-D power over ky: over |ky| (0 and the Nyquist
    # once, the others twice, as fftfreq holds them), on the |kx| of each kx
    half = np.abs(k[: n // 2 + 1])
    twice = np.full(half.size, 2.0)
    twice[[0, -1]] = 1.0
    folded = twice @ texture_power(np.hypot(*np.meshgrid(half, half)))
    profile = folded[np.minimum(np.arange(n), n - np.arange(n))]
    profile[0] = 0.0
    profile /= profile.sum()
    lags = np.arange(m) * dx
    cov = np.cos(np.outer(lags, k)) @ profile
    c = cov[np.abs(np.subtract.outer(np.arange(m), np.arange(m)))]
    basis = np.linalg.qr(np.column_stack((np.ones(m), lags)))[0]
    residual = np.trace(c) - np.trace(basis.T @ c @ basis)
    return float(np.sqrt(residual / m))


def mesh_texture_rms(texture_rr: float, dx: float) -> float:
    """RMS height (m) of the texture's share that a mesh of spacing ``dx`` carries, for a
    texture whose random roughness is ``texture_rr`` (m)."""
    return texture_rr / rr_per_rms() * np.sqrt(_radial_share(lambda k: mesh_weight(k, dx)))


@dataclass(frozen=True)
class ReliefBand:
    """What the shader's micro relief must carry on a mesh: wavelengths between the two bounds
    (m), its RMS height (m) and the profile Hurst exponents at its two ends (the crystal regime
    below CROSSOVER, the deposition regime above)."""

    wavelength_min: float
    wavelength_max: float
    rms: float
    hurst_small: float
    hurst_large: float


def shader_band(settings: FieldSettings) -> ReliefBand:
    """The band of the snow texture that a surface of these settings leaves to the shader
    (everything the mesh weight does not carry), so mesh and shader add to one spectrum."""
    s = resolved(settings)
    if s.kind == "thesis":
        raise ValueError("the Thesis surface has no texture spectrum to hand over")
    longest = HANDOVER * spacing(s)
    rms = relief_rms(longest, s.texture_rr)
    return ReliefBand(TEXTURE_INNER, longest, rms, HURST_SMALL, HURST_LARGE)


def relief_rms(wavelength_max: float, texture_rr: float = DEFAULTS["fresh"][2]) -> float:
    """RMS height (m) of the texture (random roughness ``texture_rr`` m) at the wavelengths a
    mesh whose handover wavelength is ``wavelength_max`` m leaves to the shader (1 - mesh
    weight): the micro relief's height."""
    dx = wavelength_max / HANDOVER
    share = _radial_share(lambda k: 1.0 - mesh_weight(k, dx))
    return texture_rr / rr_per_rms() * float(np.sqrt(share))


#: the shader relief's range of longest wavelengths (m) where relief_fit holds: a 2 cm mesh
#: spacing's handover up to the texture's outer scale
RELIEF_FIT_RANGE = (0.02, TEXTURE_OUTER)
#: octave gain of the shader's fBm relief (Blender Noise, lacunarity 2): amplitude ~
#: wavelength^H, the deposition regime's H (the crystal regime below CROSSOVER holds about
#: 2 % of the texture's variance and is left to it)
RELIEF_ROUGHNESS = 2.0**-HURST_LARGE


@functools.cache
def relief_fit() -> tuple[float, float]:
    """(a, b) of relief_rms(w) ~ a w^b (metres) over RELIEF_FIT_RANGE for the default texture,
    least squares in log-log: the shader's relief height on a mesh that names no band."""
    w = np.geomspace(*RELIEF_FIT_RANGE, 24)
    rms = np.array([relief_rms(x) for x in w])
    b, log_a = np.polyfit(np.log(w), np.log(rms), 1)
    return float(np.exp(log_a)), float(b)


def _periodic_sample(h: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Bilinear samples of the periodic grid ``h`` at fractional (column x, row y) indices."""
    n, m = h.shape
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    x0, y0 = x0 % m, y0 % n
    x1, y1 = (x0 + 1) % m, (y0 + 1) % n
    top = h[y0, x0] * (1 - fx) + h[y0, x1] * fx
    return top * (1 - fy) + (h[y1, x0] * (1 - fx) + h[y1, x1] * fx) * fy


def _lean(h: np.ndarray, wind_direction: float, lean: float) -> np.ndarray:
    """Shear bedforms along the wind: each point takes the height found lean x h / (steepest
    slope) grid steps upwind. lean > 0 moves crests downwind and steepens the lee faces, < 0
    moves them upwind and steepens the faces towards the wind; |lean| < 1 never folds."""
    gx, gy = np.gradient(h)
    a = np.radians(wind_direction)
    steepest = np.max(np.abs(gx * np.cos(a) + gy * np.sin(a)))
    if steepest == 0.0:
        return h
    s = lean * h / steepest
    rows, cols = np.indices(h.shape, dtype=np.float64)
    return _periodic_sample(h, cols - s * np.cos(a), rows - s * np.sin(a))


def _band(k: np.ndarray, k0: float, width: float) -> np.ndarray:
    """A Gaussian bump of relative ``width`` around |k| = k0."""
    return np.exp(-(((np.abs(k) - k0) / (width * k0)) ** 2))


#: a surface type's forms in stages: yields the share done, returns the components by name
Forms = Generator[float, None, dict[str, np.ndarray]]


def _fresh(s: FieldSettings, kp, kq, rng) -> Forms:
    """Fresh powder without wind: only the texture, on a smooth swell of the ground (isotropic,
    wavelength ``feature_size``); the swell's height is our choice."""
    k = np.hypot(kp, kq)
    swell = np.exp(-((k * s.feature_size / (2.0 * np.pi)) ** 2))
    ground = _synthesise(swell, s.relief / (2.0 * np.sqrt(2.0)), rng)
    yield 1.0
    return {"ground": ground}


def _wind_packed(s: FieldSettings, kp, kq, rng) -> Forms:
    """Ripples across the wind (wavelength ``feature_size``; snow ripples of about 23 cm with
    steeper lee faces, Cornish 1914; about 10 mm high, Gray and Male 2004) on drifts ten times
    longer, also across the wind (profiles are rougher along the wind where dunes are, Fassnacht
    et al. 2009), ``relief`` high; the drift length and height are our choices."""
    kr, kd = 2.0 * np.pi / s.feature_size, 0.2 * np.pi / s.feature_size
    ripples = _band(kp, kr, 0.25) * np.exp(-((kq / (0.35 * kr)) ** 2))
    drifts = _band(kp, kd, 0.5) * np.exp(-((kq / (0.5 * kd)) ** 2))
    forms = _synthesise(ripples, 0.010 / (2.0 * np.sqrt(2.0)), rng)
    yield 0.3
    forms = forms + _synthesise(drifts, s.relief / (2.0 * np.sqrt(2.0)), rng)
    yield 0.6
    return {"forms": _lean(forms, s.wind_direction, 0.7)}


def _sastrugi(s: FieldSettings, kp, kq, rng) -> Forms:
    """Sastrugi: sharp ridges along the wind (AMS Glossary), ``feature_size`` apart across it and
    about four times as long, ``relief`` high (usually several cm, up to 1 m: Gray and Male 2004),
    with the steep eroded edge facing the wind (Kochanski, Anderson and Tucker 2019, The
    Cryosphere 13, 1267). The crests are the zero lines of a band-limited field (|g| kinks), the
    troughs its rounded extremes; the aspect ratio 4 is our choice."""
    ks = 2.0 * np.pi / s.feature_size
    g = _synthesise(_band(kq, ks, 0.5) * np.exp(-((kp * 4.0 / ks) ** 2)), 1.0, rng)
    yield 0.5
    ridged = np.clip(1.0 - np.abs(g) / 1.5, 0.0, None) ** 2
    spread = np.percentile(ridged, 98) - np.percentile(ridged, 2)
    forms = s.relief * ridged / (spread or 1.0)
    return {"forms": _lean(forms, s.wind_direction, -0.7)}


def _melt(s: FieldSettings, n: int, rng) -> Forms:
    """Sun cups: a honeycomb of smooth concave hollows parted by sharp narrow ridges,
    quasi-periodic at 20-80 cm and 2-50 cm deep (Post and LaChapelle 1971; Herzfeld et al. 2003,
    Hydrol. Process. 17, 619; Rhodes, Armstrong and Warren 1987, J. Glaciol. 33, 135): the
    squared distance to the nearest of jittered cup centres, ``feature_size`` apart, ``relief``
    deep; the refrozen crust is the texture at the melt-season RR."""
    cells = max(1, int(round(s.size / s.feature_size)))
    centres = (np.indices((cells, cells)).transpose(1, 2, 0) + 0.5) + rng.uniform(
        -0.4, 0.4, (cells, cells, 2)
    )
    t = np.arange(n) * cells / n  # grid positions in cell units, the lattice at a random
    phase = rng.uniform(0.0, 1.0, 2)  # phase (no grid row runs along the lattice's borders)
    cy, cx = np.meshgrid(t + phase[0], t + phase[1], indexing="ij")
    best = np.full((n, n), np.inf)
    for oy in (-1, 0, 1):
        for ox in (-1, 0, 1):
            iy, ix = np.floor(cy).astype(int) + oy, np.floor(cx).astype(int) + ox
            c = centres[iy % cells, ix % cells]
            dy = c[..., 0] + (iy - iy % cells) - cy
            dx = c[..., 1] + (ix - ix % cells) - cx
            best = np.minimum(best, dy * dy + dx * dx)
        yield (oy + 2) / 3.0
    depth = np.percentile(best, 98) - best.min()
    return {"forms": s.relief * (best - best.min()) / (depth or 1.0)}


def components(settings: FieldSettings) -> dict[str, np.ndarray]:
    """The periodic (n - 1) x (n - 1) components of a non-Thesis field by name (metres)."""
    return curvature.finish(components_steps(settings))


#: components_steps's shares done once the texture's spectrum and the texture are made
_SPECTRUM_DONE, _TEXTURE_DONE = 0.2, 0.4


def components_steps(settings: FieldSettings):
    """:func:`components` in stages: yields the share done after the texture's spectrum, the
    texture and within the type's forms (each synthesis, the lean); returns them."""
    s = resolved(settings)
    if s.kind == "thesis":
        raise ValueError("the Thesis surface is one box-filtered field, without components")
    n, dx = int(s.resolution) - 1, spacing(s)
    kp, kq = _wavenumbers(n, dx, s.wind_direction)
    k = np.hypot(kp, kq)
    rng = [np.random.default_rng([int(s.seed), TYPES.index(s.kind), i]) for i in range(2)]
    density = texture_density(k, s.texture_rr, s.age if s.kind == "fresh" else 0.0)
    amplitude = np.sqrt(density * mesh_weight(k, dx)) * n / s.size  # mode variance S dk^2
    amplitude[0, 0] = 0.0
    yield _SPECTRUM_DONE
    out = {"texture": _filtered(rng[0].standard_normal((n, n)), amplitude)}
    yield _TEXTURE_DONE
    if s.kind == "melt":
        forms = _melt(s, n, rng[1])
    else:
        maker = {"fresh": _fresh, "wind_packed": _wind_packed, "sastrugi": _sastrugi}[s.kind]
        forms = maker(s, kp, kq, rng[1])
    out.update((yield from curvature.scaled(forms, _TEXTURE_DONE, 1.0)))
    return out


def height_grid(settings: FieldSettings, **thesis_options) -> np.ndarray:
    """(resolution, resolution) heights (m): the sum of the components, the first row and
    column repeated as the last (tileable). Thesis: ``terrain.height_field``'s heights, given
    ``thesis_options`` (amplitude, smooth_passes, drift_*) unchanged."""
    s = resolved(settings)
    r = int(s.resolution)
    if s.kind == "thesis":
        v, _ = terrain.height_field(r, s.size, seed=s.seed, **thesis_options)
        return v[:, 2].reshape(r, r)
    return _tiled(components(s))


def _tiled(parts: dict[str, np.ndarray]) -> np.ndarray:
    """The sum of the periodic components, the first row and column repeated as the last."""
    return np.pad(sum(parts.values()), ((0, 1), (0, 1)), mode="wrap")


def height_field(settings: FieldSettings, **thesis_options) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, triangles) of a surface type, in ``terrain.height_field``'s layout; the Thesis
    type returns exactly what ``terrain.height_field`` returns."""
    return curvature.finish(height_field_steps(settings, **thesis_options))


def height_field_steps(settings: FieldSettings, **thesis_options):
    """:func:`height_field` in stages (a 2048^2 field takes seconds): yields the share done
    after each component; returns (vertices, triangles)."""
    s = resolved(settings)
    if s.kind == "thesis":
        return terrain.height_field(int(s.resolution), s.size, seed=s.seed, **thesis_options)
    r = int(s.resolution)
    z = _tiled((yield from curvature.scaled(components_steps(s), 0.0, 0.8)))
    yield 0.8
    axis = np.linspace(-s.size / 2.0, s.size / 2.0, r)
    xx, yy = np.meshgrid(axis, axis)
    return np.column_stack((xx.ravel(), yy.ravel(), z.ravel())), terrain.grid_triangles(r)


def sample_heights(settings: FieldSettings, xy: np.ndarray, centred: bool = False) -> np.ndarray:
    """Heights (m) of a tileable type at any (n, 2) XY points (m): the tile repeats every
    ``size`` metres and is interpolated bilinearly between its vertices, so a snow cover's top
    (or any mesh) can take a surface type at its own vertices. ``centred``: less the tile's
    mean height (a cover keeps its mean depth)."""
    s = resolved(settings)
    if s.kind == "thesis":
        raise ValueError("the Thesis surface does not tile: pick another surface type")
    h = height_grid(s)[:-1, :-1]
    if centred:
        h = h - h.mean()
    dx = spacing(s)
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2) + s.size / 2.0
    return _periodic_sample(h, xy[:, 0] / dx, xy[:, 1] / dx)

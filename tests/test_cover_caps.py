"""Snow caps that round like snow (issue 31), core.cover against geometry: on a curved top (a
sphere) the cap is a mound whose sides stay under cover.MAX_SIDE, with no sliver triangles;
on flat ground an edge's thinning is the falloff's own."""

from __future__ import annotations

import math

import numpy as np

from snow_addon.core import cover


def sphere(radius=1.0, segments=64, rings=32, z=1.0):
    """A UV sphere, outward CCW, centred at (0, 0, z)."""
    th = np.linspace(0.0, math.pi, rings + 1)[1:-1]
    ph = np.linspace(0.0, 2 * math.pi, segments, endpoint=False)
    tt, pp = np.meshgrid(th, ph, indexing="ij")
    v = radius * np.column_stack(
        ((np.sin(tt) * np.cos(pp)).ravel(), (np.sin(tt) * np.sin(pp)).ravel(), np.cos(tt).ravel())
    )
    v = np.vstack((v, [[0, 0, radius], [0, 0, -radius]]))
    top, bottom = len(v) - 2, len(v) - 1
    i, j = np.meshgrid(np.arange(rings - 2), np.arange(segments), indexing="ij")
    a = (i * segments + j).ravel()
    b = (i * segments + (j + 1) % segments).ravel()
    quads = np.concatenate([np.column_stack((a, a + segments, b + segments)),
                            np.column_stack((a, b + segments, b))])  # fmt: skip
    k = np.arange(segments)
    last = (rings - 2) * segments
    caps = np.concatenate([np.column_stack((np.full(segments, top), k, (k + 1) % segments)),
                           np.column_stack((np.full(segments, bottom), last + (k + 1) % segments,
                                            last + k))])  # fmt: skip
    v[:, 2] += z
    return v, np.concatenate([quads, caps])


def steeper_share(c: cover.Cover, degrees: float) -> float:
    """Share of the cover's surface area steeper than ``degrees``."""
    p = c.vertices[c.triangles]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    area = np.linalg.norm(n, axis=1)
    steep = n[:, 2] < math.cos(math.radians(degrees)) * area
    return float(area[steep].sum() / area.sum())


def min_angles(c: cover.Cover) -> np.ndarray:
    """The smallest corner angle (degrees) of each cover triangle, in 3D."""
    p = c.vertices[c.triangles]
    out = np.full(len(p), 180.0)
    for k in range(3):
        u, w = p[:, (k + 1) % 3] - p[:, k], p[:, (k + 2) % 3] - p[:, k]
        cos = np.einsum("ij,ij->i", u, w) / (np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1))
        out = np.minimum(out, np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
    return out


def test_a_cap_on_a_sphere_is_a_mound_whose_sides_stay_under_the_max_side():
    """A 1 m sphere, the default 30 cm of snow: <= 5 % of the cap's surface steeper than 70
    degrees (issue 31; a thinning as on flat ground made 39 %), none steeper than MAX_SIDE
    plus a degree, the mound its depth on top (less the drape's thinning over a dome), and no
    sliver triangles."""
    v, t = sphere()
    s = cover.CoverSettings(noise_amplitude=0.0)
    c = cover.build_cover(v, t, s)
    assert steeper_share(c, 70.0) <= 0.05
    assert steeper_share(c, cover.MAX_SIDE + 1.0) <= 0.005
    top = np.hypot(c.vertices[:, 0], c.vertices[:, 1]) < 0.05
    assert np.all(np.abs(c.thickness[top] - s.depth) < 0.1 * s.depth)  # drape thins a dome
    assert np.percentile(min_angles(c), 0.5) > cover.MIN_RIM_ANGLE - 1.0


def test_on_flat_ground_the_thinning_is_the_falloffs_own():
    """plain_falloff: the falloff on flat ground, wider on a slope, as wide as keeps the side
    (slope + 1.5 depth / width) at most as steep as flat ground's relative to MAX_SIDE."""
    assert cover.plain_falloff(0.15, 0.3, np.zeros(3)).tolist() == [0.15] * 3
    slope = np.array([0.2, 0.6, 1.0])
    w = cover.plain_falloff(0.15, 0.3, slope)
    assert np.all(np.diff(w) > 0) and np.all(w > 0.15) and np.all(w <= cover.MAX_WIDEN * 0.15)
    limit = math.tan(math.radians(cover.MAX_SIDE))
    np.testing.assert_allclose(1.0 / (limit - slope) - 1.0 / limit, (w - 0.15) / 0.45)

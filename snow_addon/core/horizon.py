"""A snowfield that runs to the horizon: the detailed snow surface in the middle, faded flat at
its edges onto a gentle swell that a coarse far field carries out to the horizon.

Coordinates in metres, Z up. The far field shares the near surface's grid coordinates along
its inner edge, so the two meshes meet vertex to vertex with no gap or T-junction; its cells
grow geometrically outwards, so 2 km of snow costs a few thousand vertices.
"""

from __future__ import annotations

import numpy as np


def edge_fade(xy: np.ndarray, half_size: float, width: float) -> np.ndarray:
    """(n,) weights: 1 farther than ``width`` inside the square |x|, |y| <= ``half_size``,
    falling smoothly (smoothstep) to 0 on its edge and outside."""
    xy = np.asarray(xy, dtype=np.float64)[:, :2]
    if width <= 0.0 or half_size <= 0.0:
        raise ValueError("the fade needs a positive half size and width")
    t = np.clip((half_size - np.abs(xy)) / width, 0.0, 1.0)
    s = t * t * (3.0 - 2.0 * t)
    return s[:, 0] * s[:, 1]


def swell(xy: np.ndarray, amplitude: float = 0.25, seed: int = 0) -> np.ndarray:
    """(n,) heights of a gentle swell: eight cosine waves of 14 to 90 m wavelength in seeded
    directions, summed and scaled to an RMS of ``amplitude`` metres (a wind-laid snowfield's
    metre-scale undulation; cf. the drift scales of core.snowfield)."""
    rng = np.random.default_rng(seed)
    angles = rng.uniform(0.0, np.pi, 8)
    wavelengths = np.geomspace(14.0, 90.0, 8)
    phases = rng.uniform(0.0, 2.0 * np.pi, 8)
    k = (2.0 * np.pi / wavelengths)[:, None] * np.stack((np.cos(angles), np.sin(angles)), axis=1)
    xy = np.asarray(xy, dtype=np.float64)[:, :2]
    waves = np.cos(xy @ k.T + phases) / np.sqrt(wavelengths / wavelengths[0])
    rms = np.sqrt(0.5 * np.sum(1.0 / (wavelengths / wavelengths[0])))
    return amplitude * waves.sum(axis=1) / rms


def far_axis(inner: np.ndarray, extent: float, growth: float = 1.2) -> np.ndarray:
    """``inner`` (sorted, evenly spaced grid coordinates) continued on both sides with steps
    that grow by ``growth`` each, out to +-``extent`` (the last step lands on it)."""
    inner = np.asarray(inner, dtype=np.float64)
    if inner.size < 2 or extent <= inner[-1] or growth <= 1.0:
        raise ValueError(
            "the far field needs 2+ inner coordinates, an extent beyond them and growth > 1"
        )
    step, outer = inner[1] - inner[0], [inner[-1]]
    while outer[-1] < extent:
        step *= growth
        outer.append(min(outer[-1] + step, extent) if outer[-1] + 2 * step < extent else extent)
    right = np.array(outer[1:])
    return np.concatenate((-right[::-1], inner, right))


def far_field(inner: np.ndarray, extent: float, growth: float = 1.2):
    """(vertices (n, 3) at z = 0, triangles (m, 3) CCW from +Z): the grid over far_axis in x
    and y with the cells inside the inner square left out (the near surface fills them)."""
    axis = far_axis(inner, extent, growth)
    n = axis.size
    xx, yy = np.meshgrid(axis, axis)
    vertices = np.column_stack((xx.ravel(), yy.ravel(), np.zeros(n * n)))
    first = int(np.searchsorted(axis, inner[0]))
    last = first + len(inner) - 1  # the inner square's cells: rows and columns first..last-1
    r, c = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    hole = (r >= first) & (r < last) & (c >= first) & (c < last)
    r, c = r[~hole], c[~hole]
    v00 = r * n + c
    v01, v10, v11 = v00 + 1, v00 + n, v00 + n + 1
    triangles = np.empty((2 * v00.size, 3), dtype=np.int64)
    triangles[0::2] = np.column_stack((v00, v01, v11))
    triangles[1::2] = np.column_stack((v00, v11, v10))
    used = np.unique(triangles)  # the hole's inner vertices belong to no triangle: drop them
    remap = np.full(n * n, -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    return vertices[used], remap[triangles]

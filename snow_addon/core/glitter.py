"""Seeded per-vertex glitter data (thesis 3.2.1): crystal facing vectors and randoms."""

from __future__ import annotations

from functools import partial

import numpy as np

from . import curvature

#: The prism hue of a crystal is fract((u1 + u2) HUE_SPREAD) of its two facing randoms: a
#: multiplier far above 1 decorrelates the hue from the facing vector (shader and tests)
HUE_SPREAD = 37.0
_CHUNK = 1 << 16  # rows of facing vectors drawn, then turned on the thread pool, at once


def facing_vectors(normals: np.ndarray, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Random unit facing vectors, uniform over the hemisphere around each normal.

    ``normals``: (n, 3). Returns ``(facing, random)``: float64 (n, 3) unit vectors with
    ``dot(facing, normal) >= 0`` and float64 (n,) uniform in [0, 1) (per-crystal colour and
    threshold random). A zero normal gets a vector uniform over the whole sphere.
    Seeded: the same seed and count give bit-identical output everywhere.

    The draws come from one stream in this thread, _CHUNK rows after another (the numbers of a
    single draw of them all); each drawn chunk is made unit and turned on the thread pool
    (curvature.in_order) while the next is drawn.
    """
    normals = np.asarray(normals, dtype=np.float64)
    if normals.ndim != 2 or normals.shape[1] != 3:
        raise ValueError(f"normals must have shape (n, 3), got {normals.shape}")
    rng = np.random.default_rng(seed)
    facing = np.empty(normals.shape)

    def drawn():  # runs in this thread, in row order: the stream is drawn once, in sequence
        for lo in range(0, len(facing), _CHUNK):
            rows = slice(lo, lo + _CHUNK)
            rng.standard_normal(out=facing[rows])
            yield rows

    curvature._each(partial(_turned, facing, normals), drawn())
    return facing, rng.random(normals.shape[0])


def _turned(facing: np.ndarray, normals: np.ndarray, rows: slice) -> None:
    """facing[rows] made unit (a zero draw: +z) and flipped to the side of normals[rows]."""
    f = facing[rows]
    length = np.linalg.norm(f, axis=1, keepdims=True)
    f /= np.where(length > 0.0, length, 1.0)
    f[length[:, 0] == 0.0] = (0.0, 0.0, 1.0)
    f[np.einsum("ij,ij->i", f, normals[rows]) < 0.0] *= -1.0


def prism_colors(random: np.ndarray, saturation: float = 0.8) -> np.ndarray:
    """Prism colours: hue = ``random`` (0-1), the given saturation, value 1 (HSV -> linear RGB).

    The same conversion as Blender's Combine Color node in HSV mode.
    """
    h = np.asarray(random, dtype=np.float64) % 1.0 * 6.0
    s = float(saturation)
    i = np.floor(h).astype(int) % 6
    f = h - np.floor(h)
    p, q, t = 1.0 - s, 1.0 - s * f, 1.0 - s * (1.0 - f)
    one = np.ones_like(h)
    r = np.choose(i, [one, q, p, p, t, one])
    g = np.choose(i, [t, one, one, q, p, p])
    b = np.choose(i, [p, p, t, one, one, q])
    return np.column_stack((r, g, b))


def prism_hue(u1, u2) -> np.ndarray:
    """Hue in [0, 1) of a prism crystal from its randoms u1, u2 (the shader's rule)."""
    return np.mod((np.asarray(u1, dtype=np.float64) + np.asarray(u2)) * HUE_SPREAD, 1.0)

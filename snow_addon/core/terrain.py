"""Seeded snow height fields on a regular grid (thesis 3.1.2), Z up, metres."""

from __future__ import annotations

import numpy as np


def height_field(
    resolution: int = 256,
    size: float = 8.0,
    amplitude: float = 0.3,
    smooth_passes: int = 4,
    seed: int = 0,
    drift_amplitude: float = 0.0,
    drift_scale: float = 2.0,
    drift_octaves: int = 2,
) -> tuple[np.ndarray, np.ndarray]:
    """Build the thesis snow surface.

    A ``resolution`` x ``resolution`` vertex grid over [-size/2, size/2]^2 in XY. Heights are
    uniform random in [0, 1) times ``amplitude`` (metres), smoothed by ``smooth_passes`` 3x3 box
    filters (edges replicate, so the grid does not shrink). ``drift_amplitude`` (metres) adds
    large-scale drifts: smooth value noise with features of ``drift_scale`` metres, halving in
    size and amplitude for each of ``drift_octaves``; 0 keeps the thesis field exact.

    Returns ``(vertices, triangles)``: float64 (n, 3) and int64 (m, 3), two counter-clockwise
    triangles per quad (normals +Z). Vertex ``i * resolution + j`` is row i (y), column j (x).
    The same arguments give bit-identical output on every machine (numpy PCG64).
    """
    resolution = int(resolution)
    if resolution < 2:
        raise ValueError(f"resolution must be at least 2 vertices per side, got {resolution}")
    if not (np.isfinite(size) and size > 0):
        raise ValueError(f"size must be a positive number of metres, got {size}")
    if smooth_passes < 0:
        raise ValueError(f"smooth_passes must be >= 0, got {smooth_passes}")
    rng = np.random.default_rng(seed)
    heights = rng.random((resolution, resolution)) * amplitude
    for _ in range(int(smooth_passes)):
        heights = box_filter3(heights)
    axis = np.linspace(-size / 2.0, size / 2.0, resolution)
    if drift_amplitude:
        heights = heights + drift_amplitude * drift_noise(
            axis, drift_scale, drift_octaves, np.random.default_rng([seed, 1])
        )
    xx, yy = np.meshgrid(axis, axis)
    vertices = np.column_stack((xx.ravel(), yy.ravel(), heights.ravel()))
    return vertices, grid_triangles(resolution)


def box_filter3(a: np.ndarray) -> np.ndarray:
    """One 3x3 mean filter; edges replicate (as scipy.ndimage.uniform_filter mode='nearest')."""
    p = np.pad(a, 1, mode="edge")
    rows = p[:-2] + p[1:-1] + p[2:]
    return (rows[:, :-2] + rows[:, 1:-1] + rows[:, 2:]) / 9.0


def grid_triangles(resolution: int) -> np.ndarray:
    """Two counter-clockwise (seen from +Z) triangles per quad of a row-major vertex grid."""
    r = resolution
    i, j = np.meshgrid(np.arange(r - 1), np.arange(r - 1), indexing="ij")
    v00 = (i * r + j).ravel()
    v01, v10 = v00 + 1, v00 + r
    v11 = v10 + 1
    tris = np.empty((2 * v00.size, 3), dtype=np.int64)
    tris[0::2] = np.column_stack((v00, v01, v11))
    tris[1::2] = np.column_stack((v00, v11, v10))
    return tris


def grid_edges(resolution: int) -> tuple[np.ndarray, np.ndarray]:
    """The edges of :func:`grid_triangles` as Blender stores them: (E, 2) int32 vertex pairs
    (the rows' edges, the columns', the quads' diagonals) and, per face corner in triangle
    order, the int32 index of the edge from that corner to the next. Built directly from the
    grid's layout, so a surface's mesh needs no edge search (``Mesh.update(calc_edges=True)``:
    2-3 s on a 2048^2 grid)."""
    r = resolution
    q = max(r - 1, 0)  # quads per side
    across, down = r * q, q * r  # the rows' edges (v, v + 1), the columns' (v, v + r)
    edges = np.empty((across + down + q * q, 2), dtype=np.int32)
    rows = np.arange(r, dtype=np.int32)[:, None] * r
    cols = np.arange(q, dtype=np.int32)[None, :]
    edges[:across, 0] = (rows + cols).ravel()
    edges[:across, 1] = edges[:across, 0] + 1
    edges[across : across + down, 0] = np.arange(q * r, dtype=np.int32)
    edges[across : across + down, 1] = edges[across : across + down, 0] + r
    v00 = (rows[:q] + cols).ravel()  # each quad's first vertex
    edges[across + down :, 0] = v00
    edges[across + down :, 1] = v00 + r + 1
    quad = np.arange(q * q, dtype=np.int32)  # quad i * q + j: also its lower row edge
    col_edge = quad + np.repeat(np.arange(across, across + q, dtype=np.int32), q)  # left
    corner_edge = np.empty((q * q, 2, 3), dtype=np.int32)
    # triangle v00 v01 v11: the lower row edge, the right column edge, the diagonal
    corner_edge[:, 0, 0] = quad
    corner_edge[:, 0, 1] = col_edge + 1
    np.add(quad, across + down, out=corner_edge[:, 0, 2])
    # triangle v00 v11 v10: the diagonal, the upper row edge, the left column edge
    corner_edge[:, 1, 0] = corner_edge[:, 0, 2]
    corner_edge[:, 1, 1] = quad + q
    corner_edge[:, 1, 2] = col_edge
    return edges, corner_edge.ravel()


def drift_noise(
    axis: np.ndarray, scale: float, octaves: int, rng: np.random.Generator
) -> np.ndarray:
    """Smooth value noise in [-1, 1]-ish on the grid ``axis`` x ``axis``: metre-scale drifts."""
    out = np.zeros((axis.size, axis.size))
    amp, cell = 1.0, float(scale)
    for _ in range(max(int(octaves), 0)):
        out += amp * _value_noise(axis, cell, rng)
        amp, cell = amp * 0.5, cell * 0.5
    return out


def _value_noise(axis: np.ndarray, cell: float, rng: np.random.Generator) -> np.ndarray:
    t = (axis - axis[0]) / cell
    n = int(np.ceil(t[-1])) + 2
    lattice = rng.random((n, n)) * 2.0 - 1.0
    i0 = np.floor(t).astype(int)
    f = t - i0
    f = f * f * (3.0 - 2.0 * f)
    a = lattice[np.ix_(i0, i0)]
    b = lattice[np.ix_(i0, i0 + 1)]
    c = lattice[np.ix_(i0 + 1, i0)]
    d = lattice[np.ix_(i0 + 1, i0 + 1)]
    fy, fx = f[:, None], f[None, :]
    return (a * (1 - fx) + b * fx) * (1 - fy) + (c * (1 - fx) + d * fx) * fy


def planar_uv(vertices: np.ndarray) -> np.ndarray:
    """UVs from XY, scaled to [0, 1] over the bounding square (keeps the aspect ratio)."""
    xy = np.asarray(vertices, dtype=np.float64)[:, :2]
    lo = xy.min(axis=0)
    extent = float(np.max(xy.max(axis=0) - lo)) or 1.0
    return (xy - lo) / extent

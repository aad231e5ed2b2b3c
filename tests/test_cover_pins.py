"""core.cover's sub-grid lift and cell split against their geometry (issue 34): hand-placed
vertices over a small grid, and every link pattern of one cell against the split rule."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from snow_addon.core import cover


def _grid(nx=3, ny=3, hx=1.0, hy=1.0):
    return cover.Grid(0.0, 0.0, hx, hy, nx, ny)


def _lift(points, grid, base=None, gradient=(0.0, 0.0), slope=1.0, tol=1e-9):
    xx, yy = grid.xy()
    if base is None:
        base = gradient[0] * xx + gradient[1] * yy
    g = np.stack((np.full(xx.shape, gradient[0]), np.full(xx.shape, gradient[1])))
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return cover._lift_to_vertices(base, grid, pts, g, slope, tol) - base


def test_a_vertex_lifts_its_nearest_node_by_its_height_over_the_tangent_plane():
    """Surface z = 0.1 x + 0.2 y on unit cells. A vertex at (1.3, 0.8) belongs to node (1, 1)
    (rounding); the tangent plane there gives 0.3 + 0.1 * 0.3 + 0.2 * (-0.2) = 0.29, so a vertex
    at z = 0.39 lifts that node by 0.1 and no other. Of two vertices on one node the higher
    counts; one under the plane lifts nothing."""
    grid = _grid()
    lift = _lift(
        [(1.3, 0.8, 0.39), (0.9, 1.2, 0.3 - 0.01 + 0.2 * 0.2 + 0.05)], grid, None, (0.1, 0.2)
    )
    want = np.zeros((3, 3))
    want[1, 1] = 0.1
    np.testing.assert_allclose(lift, want, atol=1e-12)
    below = _lift([(1.3, 0.8, 0.2)], grid, None, (0.1, 0.2))
    np.testing.assert_array_equal(below, 0.0)


def test_the_lift_reaches_the_coverage_angles_rise_over_half_a_cell_diagonal():
    """Cells 2 x 0.5: half the diagonal is hypot(2, 0.5) / 2 = 1.0308; at a 30-degree coverage
    angle the rise over it is tan 30 * 1.0308 = 0.59512. A bump of 0.594 lifts, one of 0.597
    is a separate layer (a wall top, not a sub-grid bump) and lifts nothing."""
    grid = _grid(hx=2.0, hy=0.5)
    slope = math.tan(math.radians(30.0))
    reach = slope * math.hypot(2.0, 0.5) / 2.0
    assert reach == pytest.approx(0.59512, abs=1e-5)
    inside = _lift([(2.3, 0.6, 0.594)], grid, slope=slope)
    assert inside[1, 1] == pytest.approx(0.594) and np.count_nonzero(inside) == 1
    assert np.all(_lift([(2.3, 0.6, 0.597)], grid, slope=slope) == 0.0)


def test_vertices_off_the_grid_or_over_a_hole_lift_nothing():
    """A vertex nearest to no node (beyond the grid's half cell) or to a node without surface
    (NaN) changes nothing."""
    grid = _grid()
    assert np.all(_lift([(3.6, 1.0, 0.1), (-0.6, 1.0, 0.1), (1.0, 2.6, 0.1)], grid) == 0.0)
    base = np.zeros((3, 3))
    base[1, 1] = np.nan
    lifted = _lift([(1.0, 1.0, 0.1)], grid, base=base)
    assert np.isnan(lifted[1, 1]) and np.all(np.nan_to_num(lifted) == 0.0)


# -- the cell split ------------------------------------------------------------------------------

CORNERS = {"00": (0, 0), "10": (1, 0), "11": (1, 1), "01": (0, 1)}
EDGES = (("00", "10"), ("10", "11"), ("11", "01"), ("01", "00"), ("00", "11"), ("10", "01"))
MAIN = (("00", "10", "11"), ("00", "11", "01"))  # split along c00-c11
ANTI = (("00", "10", "01"), ("10", "11", "01"))  # split along c10-c01


def _links(edges):
    """(8, 2, 2) links of one cell (node ids j * 2 + i) holding ``edges``, both directions."""
    out = np.zeros((len(cover._NEIGHBOURS), 2, 2), dtype=bool)
    for a, b in edges:
        for (i0, j0), (i1, j1) in ((CORNERS[a], CORNERS[b]), (CORNERS[b], CORNERS[a])):
            out[cover._NEIGHBOURS.index((i1 - i0, j1 - j0)), j0, i0] = True
    return out


def _node(name):
    i, j = CORNERS[name]
    return j * 2 + i


@pytest.mark.parametrize("mask", range(64))
def test_the_cell_is_split_along_the_diagonal_that_keeps_more_triangles(mask):
    """Every set of the cell's six links: a triangle is kept when its three corners are
    pairwise linked; the cell splits along c00-c11 unless c10-c01 keeps more triangles. The
    triangles come counter-clockwise seen from above (positive area)."""
    edges = [e for k, e in enumerate(EDGES) if mask >> k & 1]
    linked = {frozenset(e) for e in edges}

    def kept(split):
        return [
            t for t in split if all(frozenset(p) in linked for p in itertools.combinations(t, 2))
        ]

    main, anti = kept(MAIN), kept(ANTI)
    want = anti if len(anti) > len(main) else main
    got = cover._cell_faces(_links(edges), _grid(2, 2))
    assert sorted(map(tuple, got)) == sorted(tuple(map(_node, t)) for t in want)
    xy = np.array([(i, j) for j in (0, 1) for i in (0, 1)], dtype=float)  # node j * 2 + i
    for a, b, c in got:
        (ux, uy), (vx, vy) = xy[b] - xy[a], xy[c] - xy[a]
        assert ux * vy - uy * vx > 0


@pytest.mark.parametrize("hi", [(0.01, 1000.0), (0.5, 0.5), (300.0, 200.0)])
def test_the_automatic_resolution_is_the_finest_within_both_budgets(hi):
    """Auto resolution: the finest spacing whose cover of the projected area stays within
    AUTO_VERTICES and whose grid over the box within MAX_GRID_NODES (here neither the depth nor
    the falloff bounds it): within both at the chosen spacing, beyond one of them at 0.9 of it.
    A strip 1 cm x 1 km, a 0.5 m square, a 300 x 200 m lot (boxes narrower and wider than 1)."""
    lo, hi = np.zeros(2), np.array(hi)
    area = 0.9 * float(np.prod(hi))
    settings = cover.CoverSettings(depth=1e-6, falloff=1e-6)
    s = cover.auto_resolution(area, lo, hi, settings)

    def within(spacing):
        grid = cover.fit_grid(lo, hi, spacing)
        return area / spacing**2 <= cover.AUTO_VERTICES and grid.size <= cover.MAX_GRID_NODES

    assert within(s) and not within(0.9 * s)

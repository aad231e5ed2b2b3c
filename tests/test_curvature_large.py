"""Issue 20: the chunked large-mesh curvature code gives the numbers of the implementation it
replaced, on a 1M-vertex grid (the thesis field, 1000 x 1000), within 1e-9 relative.

The "before" values come from tests/curvature_before.py, a frozen copy of the committed code
(3ce7d55) kept only as this oracle. Tolerance: |new - before| <= 1e-9 * max |before| per
quantity; the changes are the order of floating-point sums (observed ~1e-13), while a wrong
neighbour set, weight or iteration count moves values by 1e-3 and more of that scale.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from stages import run_stages

from snow_addon.core import curvature, surface
from snow_addon.core.names import ATTR_MEAN_CURVATURE, ATTR_RELATIVE_HEIGHT
from snow_addon.core.terrain import height_field

sys.path.insert(0, str(Path(__file__).parent))
import curvature_before as before  # noqa: E402

RTOL = 1e-9
pytestmark = pytest.mark.slow  # a 1M-vertex mesh


@pytest.fixture(scope="module")
def grid():
    return height_field(1000, 8.0, 0.3, 4, 0)


def close(new: np.ndarray, old: np.ndarray) -> float:
    """max |new - old| relative to max |old|."""
    return float(np.abs(new - old).max() / np.abs(old).max())


def test_apply_pipeline_equals_the_committed_code_in_small_steps(grid):
    v, t = grid
    shares, values = run_stages(surface.snow_attribute_steps(v, t))
    normals = before.vertex_normals(v, t)
    height = before.relative_height(v, t, normals)
    height = np.clip(height / np.percentile(np.abs(height), 99.0), -1.0, 1.0)
    assert close(values[ATTR_MEAN_CURVATURE], before.mean_curvature(v, t, "meyer")) <= RTOL
    assert close(values[ATTR_RELATIVE_HEIGHT], height) <= RTOL
    # chunked work: increasing shares, none more than 1/20 of the work after the one before
    assert shares == sorted(shares) and shares[-1] == 1.0
    assert np.diff([0.0, *shares]).max() <= 0.05


def test_normals_equal_the_committed_code(grid):
    v, t = grid
    assert close(curvature.vertex_normals(v, t), before.vertex_normals(v, t)) <= RTOL


def test_quadric_equals_the_committed_code(grid):
    v, t = grid
    kh = curvature.mean_curvature(v, t, "quadric")
    assert close(kh, before.mean_curvature(v, t, "quadric")) <= RTOL


@pytest.mark.parametrize("neighbours", [6, 9, 20])
def test_quadric_ring_paths_equal_the_committed_code(neighbours):
    # 6: the 1-ring suffices (5 of 6 neighbours); 9: the 2-ring (the corners need a 3rd ring);
    # 20: every vertex needs the 3rd ring (the 2-ring of a grid vertex holds 18)
    v, t = height_field(60, 8.0, 0.3, 4, 0)
    kh = curvature.mean_curvature(v, t, "quadric", neighbours)
    assert close(kh, before.mean_curvature(v, t, "quadric", neighbours)) <= RTOL
    nb = curvature.nearest_ring_neighbours(v, t, neighbours - 1)
    mesh = curvature.prepare(v, t)
    ptr, nbr = curvature.finish(mesh.adjacency_steps())
    rows = np.arange(len(v))
    table = curvature._neighbour_table(ptr, nbr)
    fast = curvature._nearest_two_rings(mesh.vt, ptr, nbr, table, rows, neighbours - 1)
    assert np.array_equal(fast, nb)  # the table path picks the ring search's neighbours
    closed = curvature._nearest_two_rings(mesh.vt, ptr, nbr, table, rows, neighbours - 1, True)
    assert np.array_equal(closed, nb)  # and so without gathering the 1-ring twice


@pytest.mark.parametrize("seed", range(4))
def test_closed_ring_path_on_holey_shuffled_grids_picks_the_ring_search_neighbours(seed):
    # a quarter of the triangles removed (boundaries, bow ties), 30 % flipped, vertices
    # shuffled, 5 isolated vertices: no triangle repeats a vertex, so the closed path holds
    rng = np.random.default_rng(seed)
    v, t = height_field(40, 8.0, 0.3, 4, seed)
    perm = rng.permutation(len(v))
    v, t = v[perm], np.argsort(perm)[t]
    t = t[rng.random(len(t)) > 0.25]
    flip = rng.random(len(t)) < 0.3
    t[flip] = t[flip][:, ::-1]
    v = np.vstack([v, rng.random((5, 3))])
    mesh = curvature.prepare(v, t)
    ptr, nbr = curvature.finish(mesh.adjacency_steps())
    table = curvature._neighbour_table(ptr, nbr)
    rows = np.arange(len(v))
    for count in (5, 8, 12):
        want = curvature.nearest_ring_neighbours(v, t, count)
        got = curvature._nearest_two_rings(mesh.vt, ptr, nbr, table, rows, count, True)
        assert np.array_equal(got, want)

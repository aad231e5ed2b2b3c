"""Issue 20, fifth pass: the passes the thread pool took over give the one-thread results bit
for bit: the facing vectors (drawn in the calling thread, turned on the pool), the adjacency's
two sorts (two halves split at a vertex, each counting its own vertices), the sky raster (a
raster per thread, merged by max) and its look-ups. The pool runs threads here even on one
CPU."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from snow_addon.core import cover, glitter, terrain
from snow_addon.core import curvature as cv


@pytest.fixture
def threads(monkeypatch):
    monkeypatch.setattr(cv, "_cpus", lambda: 2)  # threads even where this runs on one CPU


def one_draw_facing(normals, seed):
    """The facing vectors as committed before the pool drew them in chunks: one draw of all."""
    rng = np.random.default_rng(seed)
    facing = rng.standard_normal(normals.shape)
    length = np.linalg.norm(facing, axis=1, keepdims=True)
    facing /= np.where(length > 0.0, length, 1.0)
    facing[length[:, 0] == 0.0] = (0.0, 0.0, 1.0)
    facing[np.einsum("ij,ij->i", facing, normals) < 0.0] *= -1.0
    return facing, rng.random(len(normals))


def test_facing_vectors_in_chunks_on_threads_equal_one_draw(monkeypatch, threads):
    monkeypatch.setattr(glitter, "_CHUNK", 100)  # 13 chunks, the last one short
    normals = np.random.default_rng(2).normal(size=(1234, 3))
    normals[::7] = 0.0
    pairs = zip(glitter.facing_vectors(normals, 9), one_draw_facing(normals, 9), strict=True)
    for got, want in pairs:
        np.testing.assert_array_equal(got, want)
    assert glitter.facing_vectors(np.zeros((0, 3)))[0].shape == (0, 3)


def reference_adjacency(t: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR of the distinct edge neighbours, ascending, from np.unique of both edge directions."""
    e = np.concatenate([t[:, [k, (k + 1) % 3]] for k in range(3)])
    e = e[e[:, 0] != e[:, 1]]
    e = np.unique(np.concatenate([e, e[:, ::-1]]), axis=0)  # rows sorted by (vertex, neighbour)
    return np.concatenate([[0], np.cumsum(np.bincount(e[:, 0], minlength=n))]), e[:, 1]


def messy_grid(shuffled: bool) -> tuple[np.ndarray, np.ndarray]:
    """A holey 40 x 40 grid with a self edge, a doubled and a flipped triangle and an isolated
    vertex; ``shuffled``: vertex indices in random order (every key chunk straddles the cut)."""
    v, t = terrain.height_field(40, 8.0, 0.3, 4, 0)
    t = t[(np.arange(len(t)) % 11) != 0]
    t = np.vstack((t, [[5, 5, 6]], t[:3], t[3:4, ::-1]))
    v = np.vstack((v, [[0.0, 0.0, 9.0]]))
    if shuffled:
        perm = np.random.default_rng(4).permutation(len(v))
        v, t = v[perm], np.argsort(perm)[t]
    return v, t.astype(np.int32)


@pytest.mark.parametrize("shuffled", [False, True])
@pytest.mark.parametrize("cut", [None, 0, 1, 0.5, 1.0])  # None: the median cut; else * n
def test_adjacency_in_two_halves_equals_a_reference(monkeypatch, threads, shuffled, cut):
    monkeypatch.setattr(cv, "_STEP", 256)  # many chunks per half, chunk seams inside runs
    v, t = messy_grid(shuffled)
    if cut is not None:
        monkeypatch.setattr(cv, "_cut", lambda t, n: int(cut * n))
    ptr, nbr = cv.finish(cv.prepare(v, t).adjacency_steps())
    want_ptr, want_nbr = reference_adjacency(t, len(v))
    assert ptr.dtype == np.int64 and nbr.dtype == np.int32
    np.testing.assert_array_equal(ptr, want_ptr)
    np.testing.assert_array_equal(nbr, want_nbr)


def test_the_raster_per_thread_equals_one_raster(monkeypatch):
    monkeypatch.setattr(cover, "_TRI_CHUNK", 300)  # 24 chunks over the two threads
    v, t = terrain.height_field(60, 8.0, 0.3, 4, 0)
    grid = cover.fit_grid(v[:, :2].min(0), v[:, :2].max(0), 8.0 / 90)

    def everything():
        start = np.full((grid.ny, grid.nx), 0.05)
        return (
            cover.rasterise_max(v, t, grid),
            cover.rasterise_max(v, t, grid, out=start, above=0.0),
        )

    serial = everything()
    monkeypatch.setattr(cv, "_cpus", lambda: 2)
    writers, chunk = set(), cover._rasterise_chunk

    def counted(*args):
        writers.add(threading.get_ident())
        time.sleep(0.002)  # both threads take chunks
        chunk(*args)

    monkeypatch.setattr(cover, "_rasterise_chunk", counted)
    for got, want in zip(everything(), serial, strict=True):
        np.testing.assert_array_equal(got, want)
    assert len(writers) >= 2  # second rasters were written and merged
    assert np.isfinite(serial[1]).all()  # the grid lies within the mesh: every node rasterised

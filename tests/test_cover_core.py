"""core.cover: the snow cover's geometry against independent truths (no Blender needed)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from snow_addon.core import cover, terrain

FLAT = cover.CoverSettings(noise_amplitude=0.0, resolution=0.04)


def box(lo, hi):
    """A closed box, outward CCW triangles."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    v = np.array(
        [
            [x0, y0, z0],
            [x1, y0, z0],
            [x1, y1, z0],
            [x0, y1, z0],
            [x0, y0, z1],
            [x1, y0, z1],
            [x1, y1, z1],
            [x0, y1, z1],
        ],
        float,
    )
    quads = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
    return v, np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])


def plane(size=6.0, z=0.0, n=2):
    """An n x n vertex grid plane, normals +Z."""
    axis = np.linspace(-size / 2, size / 2, n)
    xx, yy = np.meshgrid(axis, axis)
    return np.column_stack((xx.ravel(), yy.ravel(), np.full(n * n, z))), terrain.grid_triangles(n)


def rotate(v, axis, degrees):
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    i, j = [k for k in range(3) if k != axis]
    out = v.copy()
    out[:, i], out[:, j] = c * v[:, i] - s * v[:, j], s * v[:, i] + c * v[:, j]
    return out


def edge_face_counts(triangles):
    """Faces per undirected edge, and the largest number of faces sharing one directed edge."""
    directed = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    _, per_edge = np.unique(np.sort(directed, axis=1), axis=0, return_counts=True)
    _, per_directed = np.unique(directed, axis=0, return_counts=True)
    return per_edge, per_directed.max()


def edge_lengths(c):
    t = c.triangles
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    d = c.vertices[e[:, 0], :2] - c.vertices[e[:, 1], :2]
    return np.linalg.norm(d, axis=1), np.abs(d)


# -- the snow layer --------------------------------------------------------------------------


@pytest.mark.parametrize("depth,resolution", [(0.3, 0.04), (0.1, 0.025)])
def test_depth_and_resolution_on_a_plane(depth, resolution):
    s = cover.CoverSettings(depth=depth, resolution=resolution, noise_amplitude=0.0, falloff=0.2)
    c = cover.build_cover(*plane(), s)
    x, y = c.vertices[:, 0], c.vertices[:, 1]
    inner = np.maximum(np.abs(x), np.abs(y)) < 3.0 - 0.2 - 4 * resolution
    assert np.allclose(c.base, 0.0) and inner.sum() > 1000
    assert np.allclose(c.thickness[inner], depth * (1 + cover.LIFT), rtol=1e-9)
    assert c.thickness.min() >= cover.LIFT * depth - 1e-12  # on the surface, never below
    lengths, d = edge_lengths(c)
    axis_aligned = lengths[np.min(d, axis=1) < 1e-9]
    assert abs(np.median(axis_aligned) / resolution - 1) < 0.1
    # the cover spans the plane: its bounding box reaches the plane's edges
    assert np.allclose(c.vertices[:, :2].min(axis=0), -3.0)
    assert np.allclose(c.vertices[:, :2].max(axis=0), 3.0)


def test_resolution_is_independent_of_the_input_density():
    coarse = cover.build_cover(*plane(n=2), FLAT)
    fine = cover.build_cover(*plane(n=97), FLAT)
    assert coarse.vertices.shape == fine.vertices.shape
    assert np.allclose(coarse.vertices, fine.vertices, atol=1e-9)


def test_edges_thin_to_nothing_over_the_falloff():
    s = cover.CoverSettings(noise_amplitude=0.0, falloff=0.5, resolution=0.05)
    c = cover.build_cover(*plane(size=4.0), s)
    x, y = c.vertices[:, 0], c.vertices[:, 1]
    inset = 2.0 - np.maximum(np.abs(x), np.abs(y))  # distance to the plane's edge
    rim = inset < 1e-9
    assert rim.sum() > 100 and np.allclose(c.thickness[rim], cover.LIFT * s.depth)
    middle = (np.abs(y) < 0.5) & (x > 0)  # a strip across the right-hand edge
    order = np.argsort(inset[middle])
    profile = c.thickness[middle][order]
    assert np.all(np.diff(profile) >= -1e-12)  # rises monotonically inwards
    assert np.allclose(profile[inset[middle][order] > 0.5 + 3 * 0.05], s.depth * (1 + cover.LIFT))


def test_a_tilted_plane_gets_snow_on_its_surface_within_the_angle():
    v, t = plane(size=2.0, n=5)
    tilted = rotate(v, axis=0, degrees=30.0)  # about X: z = y tan 30
    c = cover.build_cover(tilted, t, FLAT)
    y = c.vertices[:, 1]
    assert np.allclose(c.base, y * math.tan(math.radians(30.0)), atol=1e-9)
    assert c.thickness.min() > 0


def test_a_plane_steeper_than_the_angle_gets_none():
    v, t = plane(size=2.0)
    with pytest.raises(cover.NoSnow, match="tilted 60.0 degrees: raise the coverage angle"):
        cover.build_cover(rotate(v, axis=0, degrees=60.0), t, cover.CoverSettings(angle=45.0))
    c = cover.build_cover(rotate(v, 0, 60.0), t, cover.CoverSettings(angle=61.0))
    assert len(c.triangles) > 0
    with pytest.raises(cover.NoSnow, match="no face points upwards"):
        cover.build_cover(v, t[:, ::-1], FLAT)  # normals down


# -- cube on a plane ---------------------------------------------------------------------------


def _cube_on_plane(sky_occlusion=True):
    s = cover.CoverSettings(noise_amplitude=0.0, sky_occlusion=sky_occlusion)
    cube, ground = box((-0.5, -0.5, 0.0), (0.5, 0.5, 1.0)), plane()
    return (
        cover.build_cover(*cube, s, occluders=[ground]),
        cover.build_cover(*ground, s, occluders=[cube]),
        s,
    )


def test_cube_top_and_plane_around_get_snow_sides_and_under_do_not():
    top, ground, s = _cube_on_plane()
    # the top: all of it, at z >= 1, nothing down the sides
    assert np.all(top.base == 1.0) and np.all(np.abs(top.vertices[:, :2]) <= 0.5 + 1e-12)
    assert np.allclose(np.abs(top.vertices[:, :2]).max(axis=0), 0.5)
    assert abs(top.thickness.max() - s.depth * (1 + cover.LIFT)) < 1e-9
    # the plane: snow around the cube, none under it
    r = np.max(np.abs(ground.vertices[:, :2]), axis=1)
    assert not np.any(r < 0.5 - 1e-9)
    assert np.sum(np.abs(r - 0.5) < 1e-9) >= 4 * 25  # right up to the cube's walls
    assert np.allclose(ground.base, 0.0)


def test_without_sky_occlusion_the_plane_under_the_cube_gets_snow():
    _, ground, _ = _cube_on_plane(sky_occlusion=False)
    r = np.max(np.abs(ground.vertices[:, :2]), axis=1)
    assert np.sum(r < 0.4) > 100


def test_one_mesh_with_two_layers_never_joins_them():
    cube, ground = box((-0.5, -0.5, 0.0), (0.5, 0.5, 1.0)), plane(n=3)
    v = np.concatenate([cube[0], ground[0]])
    t = np.concatenate([cube[1], ground[1] + len(cube[0])])
    c = cover.build_cover(v, t, FLAT)  # the cube occludes its own floor
    z = c.base[c.triangles]
    assert np.all(z.max(axis=1) - z.min(axis=1) < 1e-9)  # no face bridges the 1 m step
    on_top = c.base == 1.0
    assert on_top.sum() > 500 and (c.base == 0.0).sum() > 10000
    r = np.max(np.abs(c.vertices[:, :2]), axis=1)
    assert not np.any(~on_top & (r < 0.5))
    rim = ~on_top & (r < 0.5 + 1.5 * FLAT.resolution)
    assert rim.any() and np.allclose(c.thickness[rim], cover.LIFT * FLAT.depth)


def test_an_occluder_above_removes_snow_under_it_only():
    ground = plane(size=4.0)
    roof = plane(size=2.0, z=2.0)  # a floating slab over the middle
    c = cover.build_cover(*ground, FLAT, occluders=[roof])
    r = np.max(np.abs(c.vertices[:, :2]), axis=1)
    assert not np.any(r < 1.0) and np.any(r < 1.0 + 2 * FLAT.resolution)
    low = plane(size=2.0, z=-1.0)  # below the plane: hides nothing
    alone = cover.build_cover(*ground, FLAT)
    assert np.array_equal(
        cover.build_cover(*ground, FLAT, occluders=[low]).vertices, alone.vertices
    )
    assert len(alone.vertices) > 0.99 * (4 / 0.04 + 1) ** 2


# -- a clean boundary --------------------------------------------------------------------------


def _boundary(c):
    t = c.triangles
    e = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    edges, counts = np.unique(e, axis=0, return_counts=True)
    return np.unique(edges[counts == 1])


def _square_distance(xy, degrees, half=0.5):
    """Distance of points near a square's outline to it (the square rotated about Z)."""
    local = rotate(np.column_stack((xy, np.zeros(len(xy)))), axis=2, degrees=-degrees)
    return np.abs(np.max(np.abs(local[:, :2]), axis=1) - half)


def _xy_area(c):
    a, b, d = (c.vertices[c.triangles[:, k], :2] for k in range(3))
    return 0.5 * ((b - a)[:, 0] * (d - a)[:, 1] - (b - a)[:, 1] * (d - a)[:, 0])


def test_the_edge_follows_a_rotated_top_not_the_grid():
    v, t = box((-0.5, -0.5, 0.0), (0.5, 0.5, 1.0))
    turned = rotate(v, axis=2, degrees=25.0)
    c = cover.build_cover(turned, t, FLAT)
    rim = _boundary(c)
    off = _square_distance(c.vertices[rim, :2], 25.0)
    assert np.median(off) < 1e-9  # on the true edge, not a staircase up to a cell inside
    assert np.percentile(off, 90) < 0.2 * FLAT.resolution and off.max() < FLAT.resolution
    area = _xy_area(c)
    assert np.all(area > 0)  # no fold
    assert 0.97 < area.sum() <= 1.0 + 1e-9  # the whole top, not more
    assert np.allclose(c.thickness[rim], cover.LIFT * FLAT.depth)


def test_the_ground_cover_meets_the_walls_of_a_rotated_cube():
    cube = box((-0.5, -0.5, 0.0), (0.5, 0.5, 1.0))
    turned = (rotate(cube[0], axis=2, degrees=25.0), cube[1])
    c = cover.build_cover(*plane(size=4.0), FLAT, occluders=[turned])
    rim = _boundary(c)
    near = rim[np.max(np.abs(c.vertices[rim, :2]), axis=1) < 1.5]  # not the plane's border
    off = _square_distance(c.vertices[near, :2], 25.0)
    assert len(near) > 50 and np.median(off) < 1e-9 and off.max() < 1.5 * FLAT.resolution
    local = rotate(c.vertices, axis=2, degrees=-25.0)
    assert not np.any(np.max(np.abs(local[:, :2]), axis=1) < 0.5 - 1e-9)  # nothing inside


def test_moved_edges_stay_on_a_sloped_surface():
    v, t = plane(size=2.0, n=3)
    slope = rotate(rotate(v, axis=0, degrees=30.0), axis=2, degrees=20.0)
    c = cover.build_cover(slope, t, FLAT)
    normal = rotate(rotate(np.array([[0.0, 0.0, 1.0]]), 0, 30.0), 2, 20.0)[0]
    height = -(normal[0] * c.vertices[:, 0] + normal[1] * c.vertices[:, 1]) / normal[2]
    rim = _boundary(c)
    assert np.allclose(c.base, height, atol=1e-9)  # on the plane everywhere, the rim included
    assert np.allclose(c.thickness[rim], cover.LIFT * FLAT.depth)
    assert np.all(_xy_area(c) > 0)


# -- mesh quality ------------------------------------------------------------------------------


def _noisy_terrain(seed=1):
    v, t = terrain.height_field(120, 6.0, amplitude=0.6, smooth_passes=3, seed=seed)
    return v, t


def test_cover_is_edge_manifold_and_consistently_wound():
    for c in (*_cube_on_plane()[:2], cover.build_cover(*_noisy_terrain(), cover.CoverSettings())):
        per_edge, per_directed = edge_face_counts(c.triangles)
        assert per_edge.max() <= 2 and per_directed == 1
        assert len(np.unique(np.sort(c.triangles, axis=1), axis=0)) == len(c.triangles)
        normals = cover.tilt_cosines(c.vertices, c.triangles)[0]
        assert np.all(normals > 0)  # every face points up
        assert len(np.unique(c.triangles)) == len(c.vertices)  # no loose vertices


def test_on_a_noisy_terrain_the_snow_lies_on_top():
    v, t = _noisy_terrain()
    s = cover.CoverSettings(noise_amplitude=0.0, resolution=0.05)
    c = cover.build_cover(v, t, s)
    fine = cover.fit_grid(np.array([-3.0, -3.0]), np.array([3.0, 3.0]), 0.013)
    snow = cover.rasterise_max(c.vertices, c.triangles, fine)
    ground = cover.rasterise_max(v, t, fine)
    both = np.isfinite(snow) & np.isfinite(ground)
    gap = (snow - ground)[both]
    assert both.sum() > 50000
    # the input pokes through at almost no point, and by little: 0.15 % of the points, where
    # the thinning of an edge on a slope is widened (cover.plain_falloff), by 2 mm
    assert np.mean(gap < 0.0) < 0.002 and np.percentile(gap, 0.1) > -0.01 * s.depth
    assert abs(np.median(gap) - s.depth) < 0.1 * s.depth  # visible depth = requested depth


def test_same_seed_same_snow_other_seed_other_drifts():
    v, t = plane(size=3.0)
    s = cover.CoverSettings(noise_amplitude=0.05, seed=7)
    a, b = cover.build_cover(v, t, s), cover.build_cover(v, t, s)
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.triangles, b.triangles)
    other = cover.build_cover(v, t, cover.CoverSettings(noise_amplitude=0.05, seed=8))
    assert np.abs(other.vertices[:, 2] - a.vertices[:, 2]).max() > 0.02
    inner = np.max(np.abs(a.vertices[:, :2]), axis=1) < 1.5 - s.falloff - 3 * s.resolution
    spread = a.thickness[inner] - s.depth * (1 + cover.LIFT)
    assert spread.max() - spread.min() > 0.03  # the drifts are there, within +-amplitude
    assert np.all(np.abs(spread) <= s.noise_amplitude + 1e-9)
    assert a.thickness.max() <= s.depth * (1 + cover.LIFT) + s.noise_amplitude


def test_value_noise_is_smooth_bounded_and_world_anchored():
    x = np.linspace(-5, 5, 2001)
    n = cover.value_noise(x, np.full_like(x, 0.3), scale=0.5, seed=3)
    assert np.all(np.abs(n) <= 1.0) and n.std() > 0.2
    assert np.abs(np.diff(n)).max() < 4 * (x[1] - x[0]) / 0.5 * 1.5  # Lipschitz: no jumps
    shifted = cover.value_noise(x[1000:], np.full(1001, 0.3), scale=0.5, seed=3)
    assert np.array_equal(shifted, n[1000:])  # a point's value does not depend on the grid


def _plane_cover(settings, shift=0.0):
    """The cover of a flat 4 m plane at z = 0, shifted ``shift`` m along x."""
    n = 41
    axis = np.linspace(-2.0, 2.0, n)
    xx, yy = np.meshgrid(axis + shift, axis)
    v = np.column_stack((xx.ravel(), yy.ravel(), np.zeros(n * n)))
    return cover.build_cover(v, terrain.grid_triangles(n), settings)


@pytest.mark.parametrize("top", [t for t in cover.TOP_TYPES if t != cover.NOISE_TOP])
def test_a_surface_type_top_is_that_snowfield_tile_on_the_depth(top):
    """Issue 19: a cover's top can take a measured surface type. Inside the falloff the top is
    the depth plus the type's tile (snowfield.sample_heights, less its mean) at each vertex,
    world-anchored (a shifted input gives the same heights where they overlap), and its
    relief is the tile's: the same RMS as the tile's own grid (within 25 % on this patch)."""
    from snow_addon.core import snowfield

    s = cover.CoverSettings(noise_amplitude=0.0, resolution=0.02, top_type=top, seed=4)
    c = _plane_cover(s)
    v = c.vertices
    inner = (np.abs(v[:, 0]) < 1.6) & (np.abs(v[:, 1]) < 1.6)
    field = snowfield.FieldSettings(kind=top, resolution=401, size=cover.TOP_TILE, seed=4)
    tile = snowfield.sample_heights(field, v[inner, :2], centred=True)
    got = v[inner, 2] - s.depth * (1 + cover.LIFT)
    np.testing.assert_allclose(got, tile, atol=1e-9)
    grid = snowfield.height_grid(field)[:-1, :-1]
    assert np.std(got) == pytest.approx(np.std(grid), rel=0.25)
    other = _plane_cover(s, shift=0.5)
    mine = {(round(x, 6), round(y, 6)): z for x, y, z in v[inner]}
    shared = [(mine[(round(x, 6), round(y, 6))], z) for x, y, z in other.vertices
              if (round(x, 6), round(y, 6)) in mine and abs(x - 0.5) < 1.6]  # fmt: skip
    assert len(shared) > 1000
    np.testing.assert_allclose(*np.transpose(shared), atol=1e-9)


def test_surface_type_tops_differ_and_a_bad_one_is_named():
    tops = {
        t: _plane_cover(cover.CoverSettings(resolution=0.05, top_type=t)) for t in cover.TOP_TYPES
    }
    heights = [c.vertices[:, 2] for c in tops.values()]
    assert all(len(h) == len(heights[0]) for h in heights)
    for i in range(len(heights)):
        for j in range(i):
            assert np.abs(heights[i] - heights[j]).max() > 0.005
    with pytest.raises(ValueError, match="unknown snow top 'slush'"):
        cover.validate(cover.CoverSettings(top_type="slush"))


# -- pieces against brute force ---------------------------------------------------------------


def brute_max(v, t, grid):
    """Top-down max height at each node by barycentric tests of every triangle (no culling)."""
    xx, yy = grid.xy()
    p = np.stack([xx.ravel(), yy.ravel()], axis=1)[:, None, :]  # (nodes, 1, 2)
    a, b, c = (v[t[:, k]][None] for k in range(3))

    def cross(u, w):
        return u[..., 0] * w[..., 1] - u[..., 1] * w[..., 0]

    area = cross(b[..., :2] - a[..., :2], c[..., :2] - a[..., :2])
    with np.errstate(divide="ignore", invalid="ignore"):
        w = [cross(q1[..., :2] - p, q2[..., :2] - p) / area for q1, q2 in ((b, c), (c, a), (a, b))]
    inside = (w[0] >= -1e-9) & (w[1] >= -1e-9) & (w[2] >= -1e-9) & (np.abs(area) > 1e-9)
    z = w[0] * a[..., 2] + w[1] * b[..., 2] + w[2] * c[..., 2]
    return np.where(inside, z, -np.inf).max(axis=1).reshape(xx.shape)


def test_rasterise_max_matches_brute_force():
    rng = np.random.default_rng(4)
    v = rng.uniform(-1, 1, (60, 3))
    t = rng.integers(0, 60, (40, 3))
    grid = cover.fit_grid(np.array([-1.0, -1.0]), np.array([1.0, 1.0]), 0.05)
    got = cover.rasterise_max(v, t, grid)
    want = brute_max(v, t, grid)
    assert np.isfinite(got).sum() > 200
    assert np.array_equal(np.isfinite(got), np.isfinite(want))
    assert np.allclose(got[np.isfinite(got)], want[np.isfinite(want)], atol=1e-9)


def test_edge_distance_matches_brute_force():
    rng = np.random.default_rng(2)
    edge = rng.random((30, 40)) < 0.02
    grid = cover.Grid(0.0, 0.0, 0.1, 0.07, 40, 30)
    got = cover.edge_distance(edge, grid, cap=0.9)
    xx, yy = grid.xy()
    d = np.hypot(xx.ravel()[:, None] - xx[edge][None], yy.ravel()[:, None] - yy[edge][None])
    want = np.minimum(d.min(axis=1), 0.9).reshape(edge.shape)
    assert np.allclose(got, want, atol=1e-12)


def test_too_fine_a_resolution_is_refused_with_what_to_use():
    v, t = plane(size=100.0)
    with pytest.raises(ValueError, match=r"about 1,11\d,\d+,\d+ snow vertices.*at least 0\.1"):
        cover.build_cover(v, t, cover.CoverSettings(resolution=0.003))
    grid = cover.fit_grid(np.array([-50.0, -50.0]), np.array([50.0, 50.0]), 0.105)
    cover.check_size(1e4, grid, 0.105)  # the suggested resolution passes


def test_bad_settings_say_what_to_change():
    v, t = plane()
    for kwargs, message in (
        ({"depth": 0.0}, "depth must be positive"),
        ({"angle": 90.0}, r"angle must be in \[0, 90\)"),
        ({"resolution": -1.0}, "resolution"),
        ({"falloff": float("nan")}, "finite"),
    ):
        with pytest.raises(ValueError, match=message):
            cover.build_cover(v, t, cover.CoverSettings(**kwargs))


def test_a_strip_narrower_than_the_resolution_gets_none():
    v = np.array([[0, 0, 0], [5, 0, 0], [5, 0.01, 0], [0, 0.01, 0]], float)
    with pytest.raises(cover.NoSnow, match="narrower than the resolution"):
        cover.build_cover(v, np.array([[0, 1, 2], [0, 2, 3]]), FLAT)


def test_join_offsets_the_indices():
    top, ground, _ = _cube_on_plane()
    joined = cover.join([top, ground])
    assert len(joined.vertices) == len(top.vertices) + len(ground.vertices)
    assert np.array_equal(
        joined.vertices[joined.triangles[len(top.triangles) :]], ground.vertices[ground.triangles]
    )


# -- automatic resolution --------------------------------------------------------------------


def test_auto_resolution_is_the_finest_within_the_vertex_budget():
    """A 200 m plane: the cover has at most AUTO_VERTICES vertices and more than 90 % of them
    (the finest spacing the budget allows)."""
    settings = cover.CoverSettings(resolution=cover.AUTO, noise_amplitude=0.0)
    c = cover.build_cover(*plane(size=200.0), settings)
    assert 0.9 * cover.AUTO_VERTICES < len(c.vertices) <= cover.AUTO_VERTICES


def test_auto_resolution_on_a_small_object_stops_at_a_fraction_of_the_edge():
    settings = cover.CoverSettings(resolution=cover.AUTO, depth=0.3, falloff=0.15)
    c = cover.build_cover(*box((0, 0, 0), (1.3, 1.3, 1.3)), settings)
    expect = 0.15 / cover.AUTO_CELLS_PER_EDGE
    assert expect * (1 - 1 / 60) <= c.spacing <= expect  # 1.3 m fitted: 70 cells of 1.86 cm


def test_auto_resolution_keeps_far_apart_pieces_within_the_grid_limit():
    """Two 1 m tiles 300 m apart: tiny area, huge box; the grid must stay within its limit."""
    a, b = plane(size=1.0), plane(size=1.0)
    v = np.vstack((a[0], b[0] + [300.0, 300.0, 0.0]))
    t = np.vstack((a[1], b[1] + len(a[0])))
    c = cover.build_cover(v, t, cover.CoverSettings(resolution=cover.AUTO))
    assert c.grid.size <= cover.MAX_GRID_NODES
    assert c.grid.size > 0.9 * cover.MAX_GRID_NODES  # and as fine as that allows


def test_a_fixed_resolution_stays():
    c = cover.build_cover(*plane(size=6.0), cover.CoverSettings(resolution=0.1))
    assert c.spacing == pytest.approx(0.1)


# -- edges like snow -------------------------------------------------------------------------


def _rim_angles(c):
    """Smallest XY corner angle (degrees) of each triangle touching the boundary."""
    rim = np.zeros(len(c.vertices), dtype=bool)
    rim[_boundary(c)] = True
    t = c.triangles[rim[c.triangles].any(axis=1)]
    p = c.vertices[t][:, :, :2]
    out = []
    for k in range(3):
        u, w = p[:, (k + 1) % 3] - p[:, k], p[:, (k + 2) % 3] - p[:, k]
        cos = np.einsum("ij,ij->i", u, w) / np.linalg.norm(u, axis=1) / np.linalg.norm(w, axis=1)
        out.append(np.degrees(np.arccos(np.clip(cos, -1, 1))))
    return np.min(out, axis=0)


def _rim_turns(c):
    """Angles (degrees) between the normals of neighbouring triangles that both touch the
    boundary: a smooth rim turns little from one to the next, needles and saw teeth a lot."""
    v, t = c.vertices, c.triangles
    rim = np.zeros(len(v), dtype=bool)
    rim[_boundary(c)] = True
    p = v[t]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    e = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    face = np.tile(np.arange(len(t)), 3)
    order = np.argsort(e[:, 0] * len(v) + e[:, 1])
    key, face = (e[:, 0] * len(v) + e[:, 1])[order], face[order]
    same = np.flatnonzero(key[1:] == key[:-1])
    a, b = face[same], face[same + 1]
    both = rim[t[a]].any(axis=1) & rim[t[b]].any(axis=1)
    cos = np.einsum("ij,ij->i", n[a[both]], n[b[both]])
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _turned_box_on_ground(degrees=17.0):
    cube = box((-0.65, -0.65, 0.0), (0.65, 0.65, 1.3))
    turned = (rotate(cube[0], axis=2, degrees=degrees), cube[1])
    return turned, plane(size=4.0)


@pytest.mark.parametrize("degrees", [5.0, 17.0, 31.0])
def test_the_boundary_has_no_needles(degrees):
    """Snapping a staircase onto a turned edge left needles (corners of 2.6 degrees seen from
    above at 5 degrees, 8.6 at 17) and a saw-toothed rim (neighbouring rim normals turning by
    a median 12 degrees on the top at 31, 25 on the ground at the 95th percentile at 17):
    collapsed now, the rim rises smoothly."""
    turned, ground = _turned_box_on_ground(degrees)
    top = cover.build_cover(*turned, FLAT, occluders=[ground])
    around = cover.build_cover(*ground, FLAT, occluders=[turned])
    assert np.median(_rim_turns(top)) < 8.0 and np.percentile(_rim_turns(around), 95) < 10.0
    for c in (top, around):
        angles = _rim_angles(c)
        assert angles.min() > 9.0 and np.percentile(angles, 1) > 14.0
        per_edge, per_directed = edge_face_counts(c.triangles)
        assert per_edge.max() <= 2 and per_directed == 1  # still one clean sheet
        assert np.all(_xy_area(c) > 0)


def test_the_cap_rounds_over_the_top_edge_with_its_depth_showing():
    """On the box top the snow rises as 1 - (1 - s)^2.5 from the convex edge, s the distance
    over the falloff, evened along the rim (cover._even_band: within 25 % of the depth on
    this coarse grid, the first rows of nodes lowered the most, 8 % beyond them): a third of
    the falloff in, 0.64 of the depth by the profile, at least 0.35 after the evening on this
    grid of 4 cm (a smoothstep, which paints the edge thin, gives 26 %; a quarter circle
    75 %)."""
    turned, ground = _turned_box_on_ground()
    c = cover.build_cover(*turned, FLAT, occluders=[ground])
    inset = _square_distance(c.vertices[:, :2], 17.0, half=0.65)
    f = FLAT.falloff
    want = FLAT.depth * (cover.LIFT + 1.0 - (1.0 - np.clip(inset / f, 0, 1)) ** 2.5)
    off = np.abs(c.thickness - want)
    assert np.percentile(off, 99) < 0.25 * FLAT.depth and off.max() < 0.4 * FLAT.depth  # corners
    beyond = inset > 2.5 * FLAT.resolution  # past the first two rows
    assert np.percentile(off[beyond], 99) < 0.08 * FLAT.depth
    third = np.abs(inset - f / 3) < 0.3 * FLAT.resolution  # the first row of this coarse grid
    assert third.sum() > 20 and np.all(c.thickness[third] > 0.35 * FLAT.depth)
    assert np.median(c.thickness[third]) > 0.45 * FLAT.depth


def test_a_30_cm_cap_keeps_04_of_its_depth_3_cm_inside_a_1_m_box_top():
    """Issue 31's measure, with the default settings (noise off): a pillow rounded with a
    radius equal to its depth keeps sqrt(1 - 0.9^2) = 0.44 of it 3 cm in; the cap >= 0.4."""
    cube = box((-0.5, -0.5, 0.0), (0.5, 0.5, 1.0))
    s = cover.CoverSettings(noise_amplitude=0.0)
    c = cover.build_cover(*cube, s, occluders=[plane(size=4.0)])
    inset = 0.5 - np.max(np.abs(c.vertices[:, :2]), axis=1)
    side = np.min(np.abs(c.vertices[:, :2]), axis=1) < 0.3  # away from the corners
    rings = np.unique(np.round(inset[side], 6))  # the grid's rows parallel to the edge
    rings = rings[rings < 0.1]
    low = [c.thickness[side & (np.abs(inset - r) < 1e-6)].min() for r in rings]
    assert len(rings) >= 4 and rings[0] == 0.0 and np.all(np.diff(low) > 0)
    at_3cm = np.interp(0.03, rings, low)  # on the cap's faces between the rows
    assert at_3cm >= 0.4 * s.depth, at_3cm / s.depth


def test_the_ground_snow_meets_the_wall_at_full_depth():
    """No groove at the foot of the box: the ground cover keeps its whole depth up to the
    walls, and still thins to nothing at the plane's open border."""
    turned, ground = _turned_box_on_ground()
    c = cover.build_cover(*ground, FLAT, occluders=[turned])
    inset = _square_distance(c.vertices[:, :2], 17.0, half=0.65)
    at_wall = (inset < 1.5 * FLAT.resolution) & (np.max(np.abs(c.vertices[:, :2]), axis=1) < 1.5)
    assert at_wall.sum() > 50
    np.testing.assert_allclose(c.thickness[at_wall], FLAT.depth * (1 + cover.LIFT), rtol=1e-6)
    border = np.max(np.abs(c.vertices[:, :2]), axis=1) > 2.0 - 1e-9
    assert border.sum() > 100 and np.allclose(c.thickness[border], cover.LIFT * FLAT.depth)

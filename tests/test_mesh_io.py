"""blender.mesh.read_triangles against Blender's own loop triangles: quads and triangles are
split in numpy (mesh._quad_corners), every other mesh and every doubtful quad by Blender."""

from __future__ import annotations

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from snow_addon.blender import mesh  # noqa: E402


def _loop_triangles(me) -> np.ndarray:
    corner_vert = np.empty(len(me.loops), dtype=np.int32)
    me.attributes[".corner_vert"].data.foreach_get("value", corner_vert)
    me.calc_loop_triangles()
    corners = np.empty(len(me.loop_triangles) * 3, dtype=np.int32)
    me.loop_triangles.foreach_get("loops", corners)
    return corner_vert[corners].reshape(-1, 3)


def _fast(me) -> bool:
    """Whether read_triangles takes the numpy split (not Blender's loop triangles)."""
    corner_vert = np.empty(len(me.loops), dtype=np.int32)
    me.attributes[".corner_vert"].data.foreach_get("value", corner_vert)
    start = np.empty(len(me.polygons), dtype=np.int32)
    me.polygons.foreach_get("loop_start", start)
    positions = np.empty(len(me.vertices) * 3, dtype=np.float32)
    me.attributes["position"].data.foreach_get("vector", positions)
    return mesh._quad_corners(corner_vert, start, positions.reshape(-1, 3)) is not None


def _planar_quads(rng, count, dart_share, offset=5.0):
    """Planar quads in random planes: convex, or (``dart_share`` of them) with corner 1 or 3
    pulled in past the diagonal 0-2, which Blender then splits on 1-3."""
    turn = rng.uniform(-0.4, 0.4, (count, 4)) + np.arange(4) * np.pi / 2  # no sliver corners
    angle = rng.uniform(0.0, 2.0 * np.pi, (count, 1)) + turn
    radius = rng.uniform(0.5, 1.5, (count, 4))
    dart = np.flatnonzero(rng.random(count) < dart_share)
    radius[dart, 1 + 2 * rng.integers(0, 2, len(dart))] *= 0.05
    quads = np.stack([radius * np.cos(angle), radius * np.sin(angle), 0 * angle], axis=-1)
    roll = rng.integers(0, 4, count)  # which corner comes first
    quads = quads[np.arange(count)[:, None], (np.arange(4) + roll[:, None]) % 4]
    plane = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    return (quads @ plane.T + rng.normal(size=(count, 1, 3)) * offset).reshape(-1, 3)


def _mesh(vertices, faces):
    me = bpy.data.meshes.new("Quads")
    me.from_pydata(np.asarray(vertices).tolist(), [], faces)
    me.update()
    return me


@pytest.mark.parametrize("darts", [0.0, 0.4, 1.0])
def test_quads_and_triangles_split_as_blender_splits_them(blank, darts):
    rng = np.random.default_rng(3)
    v = _planar_quads(rng, 1500, darts)
    quad = rng.random(1500) < 0.8
    faces = [list(range(4 * k, 4 * k + (4 if quad[k] else 3))) for k in range(1500)]
    me = _mesh(v, faces)
    assert _fast(me)
    assert np.array_equal(mesh.read_triangles(me, np.int32), _loop_triangles(me))
    only_quads = _mesh(v, [list(range(4 * k, 4 * k + 4)) for k in range(1500)])
    assert _fast(only_quads)
    want = _loop_triangles(only_quads)
    assert np.array_equal(mesh.read_triangles(only_quads), want)
    split_13 = want[0::2, 2] == want[0::2, 0] + 3  # 0 1 3 + 1 2 3
    assert split_13.any() == (darts > 0) and split_13.mean() < 0.6 * darts + 0.01


def test_doubtful_quads_and_ngons_are_left_to_blender(blank):
    rng = np.random.default_rng(4)
    bent = rng.normal(size=(4 * 800, 3))  # random, twisted quads: some near either test's edge
    me = _mesh(bent, [list(range(4 * k, 4 * k + 4)) for k in range(800)])
    assert np.array_equal(mesh.read_triangles(me), _loop_triangles(me))
    flat = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [1, 1, 0]], dtype=float)  # 0 1 2 in a line
    me = _mesh(flat, [[0, 1, 2, 3]])
    assert not _fast(me) and np.array_equal(mesh.read_triangles(me), _loop_triangles(me))
    far = _planar_quads(rng, 200, 0.5, offset=0.0) * 1e-3 + 1e4  # mm quads 10 km out
    me = _mesh(far, [list(range(4 * k, 4 * k + 4)) for k in range(200)])
    assert not _fast(me) and np.array_equal(mesh.read_triangles(me), _loop_triangles(me))
    ngons = _planar_quads(rng, 2, 0.0).tolist() + [[9, 9, 0], [10, 9, 0], [10, 10, 0], [9, 10, 0]]
    ngons.append([9.5, 10.5, 0])
    me = _mesh(ngons, [[0, 1, 2, 3], [4, 5, 6, 7], [8, 9, 10, 11, 12]])
    assert np.array_equal(mesh.read_triangles(me), _loop_triangles(me))
    me = _mesh(ngons, [[0, 1, 2], [8, 9, 10, 11, 12]])  # 8 corners, 2 faces: no quads either
    assert not _fast(me) and np.array_equal(mesh.read_triangles(me), _loop_triangles(me))


def test_a_grid_written_with_its_own_edges_is_the_mesh_blender_builds(blank):
    """mesh.fill_mesh with core.terrain.grid_edges against Blender's edge search
    (update(calc_edges=True)): the same edges, each corner's edge from it to the next corner,
    and nothing for Mesh.validate to mend."""
    from snow_addon.core import terrain

    side = 9
    vertices, triangles = terrain.height_field(side, 2.0, 0.2, 1, 3)
    given, searched = bpy.data.meshes.new("given"), bpy.data.meshes.new("searched")
    mesh.fill_mesh(given, vertices, triangles, edges=terrain.grid_edges(side))
    mesh.fill_mesh(searched, vertices, triangles)

    def edge_set(me):
        pairs = np.empty(2 * len(me.edges), dtype=np.int32)
        me.attributes[".edge_verts"].data.foreach_get("value", pairs)
        return np.unique(np.sort(pairs.reshape(-1, 2), axis=1), axis=0)

    np.testing.assert_array_equal(edge_set(given), edge_set(searched))
    corner_vert = np.empty(len(given.loops), dtype=np.int32)
    corner_edge = np.empty(len(given.loops), dtype=np.int32)
    given.attributes[".corner_vert"].data.foreach_get("value", corner_vert)
    given.attributes[".corner_edge"].data.foreach_get("value", corner_edge)
    pairs = np.empty(2 * len(given.edges), dtype=np.int32)
    given.attributes[".edge_verts"].data.foreach_get("value", pairs)
    corners = corner_vert.reshape(-1, 3)
    want = np.sort(np.stack([corners, np.roll(corners, -1, axis=1)], -1).reshape(-1, 2), 1)
    np.testing.assert_array_equal(np.sort(pairs.reshape(-1, 2)[corner_edge], axis=1), want)
    assert not given.validate(verbose=True)  # nothing to mend

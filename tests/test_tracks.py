"""Tracks: core.tracks against the analytic cross-sections, and blender.tracks on a mesh."""

from __future__ import annotations

import numpy as np
import pytest

from snow_addon.core import curvature, terrain, tracks

STRAIGHT = np.array([[-1.0, 0.0], [1.0, 0.0]])


def grid(size=1.2, n=121):
    """A flat n x n vertex grid, 1 cm spacing by default, normals +Z."""
    axis = np.linspace(-size / 2, size / 2, n)
    xx, yy = np.meshgrid(axis, axis)
    v = np.column_stack((xx.ravel(), yy.ravel(), np.zeros(n * n)))
    return v, terrain.grid_triangles(n), axis


def test_furrow_depth_rim_and_curvature_signs():
    v, tri, axis = grid()
    track = tracks.TrackSettings(width=0.2, depth=0.05, lanes=1)  # rim 1.5 cm over 10 cm
    pressed = tracks.press(v, [STRAIGHT], track)
    n = len(axis)
    z = pressed[:, 2].reshape(n, n)
    c = n // 2
    assert z[c, c] == pytest.approx(-0.05, abs=1e-12)  # the full depth on the curve
    column = z[:, c]
    assert column.max() == pytest.approx(0.015, abs=1e-4)  # rim = 0.3 x depth
    rim_row = np.argmax(column)
    assert abs(abs(axis[rim_row]) - 0.15) < 0.011  # half width + half rim width
    kh = curvature.mean_curvature(pressed, tri).reshape(n, n)
    # z = -D (1 - (2t/w)^2)^2 bends by z'' = 16 D / w^2 across: kH = z'' / 2 = 10 /m, concave
    assert kh[c, c] == pytest.approx(8 * 0.05 / 0.2**2, rel=0.05)
    # the rim R sin^2(pi x / rw): z'' = -2 pi^2 R / rw^2 at its top, kH = -14.8 /m, convex
    assert kh[rim_row, c] == pytest.approx(-(np.pi**2) * 0.015 / 0.1**2, rel=0.1)
    assert np.all(z[np.abs(axis) > 0.2 + 0.011, :] == 0)  # untouched beyond the rim


def test_two_lanes_gauge_apart_and_masked_vertices_stay():
    v, _, axis = grid()
    ski = tracks.PRESETS["ski"]
    n = len(axis)
    z = tracks.press(v, [STRAIGHT], ski)[:, 2].reshape(n, n)[:, n // 2]
    lows = axis[np.argsort(z)[:2]]
    assert sorted(np.round(lows, 2)) == [-0.11, 0.11]  # lane centres gauge / 2 either side
    assert z[n // 2] == 0  # between the lanes, beyond their rims
    frozen = tracks.press(v, [STRAIGHT], ski, mask=v[:, 1] > 0)[:, 2]
    assert np.all(frozen[v[:, 1] <= 0] == 0) and frozen.min() == pytest.approx(-ski.depth)


def test_footprints_are_sharp_alternating_and_flat_bottomed():
    v, tri, axis = grid(size=1.6, n=161)
    fp = tracks.PRESETS["footprints"]
    n = len(axis)
    z = tracks.press(v, [STRAIGHT], fp)[:, 2].reshape(n, n)
    # print k is centred at s = (k + 1/2) stride from the start (x = -1), left for even k
    for k in (2, 3):
        x = -1.0 + (k + 0.5) * fp.stride
        side = 1 if k % 2 == 0 else -1
        i, j = np.argmin(np.abs(axis - side * fp.gauge / 2)), np.argmin(np.abs(axis - x))
        assert z[i, j] == pytest.approx(-fp.depth)  # flat bottom at the full depth
        assert z[i, j + 3] == pytest.approx(-fp.depth)  # 3 cm along: still the bottom
    # the walls take 15 % of the radius: the steepest slope is many times the furrow's
    wall = np.abs(np.diff(z, axis=1)).max() / 0.01
    furrow = tracks.press(v, [STRAIGHT], tracks.PRESETS["ski"])[:, 2].reshape(n, n)
    assert wall > 3 * np.abs(np.diff(furrow, axis=0)).max() / 0.01


def test_crossing_tracks_keep_the_deeper_trough():
    v, _, axis = grid()
    deep = tracks.TrackSettings(width=0.2, depth=0.05, lanes=1)
    across = np.array([[0.0, -1.0], [0.0, 1.0]])
    both = tracks.press(v, [STRAIGHT, across], deep)[:, 2]
    assert both.min() == pytest.approx(-0.05)
    one = tracks.press(v, [STRAIGHT], deep)[:, 2]
    other = tracks.press(v, [across], deep)[:, 2]
    troughs = np.minimum(np.minimum(one, other), 0)
    assert np.allclose(both[troughs < 0], troughs[troughs < 0])


def test_nearest_on_polyline_distance_arc_length_and_side():
    corner = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    pts = np.array([[0.5, 0.2], [1.3, 0.5], [0.5, -0.1]])
    dist, s, t = tracks.nearest_on_polyline(pts, corner)
    np.testing.assert_allclose(dist, [0.2, 0.3, 0.1])
    np.testing.assert_allclose(s, [0.5, 1.5, 0.5])
    np.testing.assert_allclose(np.sign(t), [1, -1, -1])  # left of travel is positive


def test_chain_edges_splits_splines():
    runs = tracks.chain_edges(np.array([[0, 1], [1, 2], [3, 4], [4, 5], [5, 3]]))
    assert [r.tolist() for r in runs] == [[0, 1, 2], [3, 4, 5, 3]]


def test_bad_tracks_are_refused():
    v, _, _ = grid(n=5)
    with pytest.raises(ValueError, match="depth"):
        tracks.press(v, [STRAIGHT], tracks.TrackSettings(depth=-0.1))
    with pytest.raises(ValueError, match="two points"):
        tracks.press(v, [STRAIGHT[:1]])


# -- Blender ----------------------------------------------------------------------------------


def _curve(bpy, points, name="Track"):
    data = bpy.data.curves.new(name, "CURVE")
    data.dimensions = "3D"
    spline = data.splines.new("POLY")
    spline.points.add(len(points) - 1)
    for p, co in zip(spline.points, points, strict=True):
        p.co = (*co, 1.0)
    obj = bpy.data.objects.new(name, data)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def test_press_tracks_into_a_snow_surface_recomputes_curvature(blank):
    import bpy

    from snow_addon.blender import mesh
    from snow_addon.blender import tracks as btracks
    from snow_addon.core import names

    v, tri, axis = grid()
    obj = bpy.data.objects.new("Snow", mesh.new_mesh("Snow", v, tri))
    blank.collection.objects.link(obj)
    obj.location = (0.3, 0.0, 1.0)  # the track follows the world, not the object's origin
    curve = _curve(bpy, [(-0.9, 0.0, 1.0), (0.3, 0.0, 1.0)])  # ends over the object's x = 0
    mesh.compute_snow_attributes(obj)
    before = mesh.read_attribute(obj.data, names.ATTR_MEAN_CURVATURE)
    assert np.abs(before).max() < 1e-9  # flat
    track = tracks.TrackSettings(width=0.2, depth=0.05, lanes=1)
    moved = btracks.press_tracks(obj, [curve], track)
    assert moved > 0
    n = len(axis)
    z = mesh.read_vertices(obj.data)[:, 2].reshape(n, n)
    kh = mesh.read_attribute(obj.data, names.ATTR_MEAN_CURVATURE).reshape(n, n)
    c = n // 2  # world y = 0 is object row c
    assert np.allclose(z[c, axis < -0.01], -0.05, atol=1e-6)  # along the curve, full depth
    assert np.all(z[:, axis > 0.21] == 0)  # past the curve's end and its rim: untouched
    assert kh[c, c] > 5.0  # concave in the furrow
    assert kh[np.argmax(z[:, c]), c] < -5.0  # convex on the rim


def test_press_tracks_refuses_and_changes_nothing(blank):
    import bpy

    from snow_addon.blender import mesh
    from snow_addon.blender import tracks as btracks

    v, tri, _ = grid(n=11)
    obj = bpy.data.objects.new("Snow", mesh.new_mesh("Snow", v, tri))
    blank.collection.objects.link(obj)
    lamp = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "POINT"))
    with pytest.raises(ValueError, match="'Lamp'.*not a curve"):
        btracks.press_tracks(obj, [lamp])
    curve = _curve(bpy, [(-1, 0, 0), (1, 0, 0)])
    with pytest.raises(ValueError, match="'Track' on 'Snow'.*depth"):
        btracks.press_tracks(obj, [curve], tracks.TrackSettings(depth=0.0))
    assert np.array_equal(mesh.read_vertices(obj.data), v.astype(np.float32).astype(float))


def test_press_tracks_operator_with_undo_and_poll_messages(addon):
    import bpy

    from snow_addon.blender import mesh

    bpy.ops.ed.undo_push(message="start")
    assert bpy.ops.snow.add_surface("EXEC_DEFAULT", True, resolution=64, size=2.0) == {"FINISHED"}
    surface = bpy.context.active_object
    flat = mesh.read_vertices(surface.data)
    assert not bpy.ops.snow.press_tracks.poll()  # no curve selected
    curve = _curve(bpy, [(-1.2, 0.0, 0.0), (1.2, 0.0, 0.0)])
    curve.select_set(True)
    surface.select_set(True)
    bpy.context.view_layer.objects.active = surface
    assert bpy.ops.snow.press_tracks("EXEC_DEFAULT", True, kind="path") == {"FINISHED"}
    pressed = mesh.read_vertices(bpy.context.active_object.data)
    centre = np.abs(pressed[:, 1]) < 0.02  # the two rows either side of the curve (y = 0)
    assert np.count_nonzero(centre) == 2 * 64
    path = tracks.PRESETS["path"]
    want = _furrow_depth(pressed[centre, 1], path)  # 1 mm short of the depth: 1.6 cm off
    np.testing.assert_allclose(pressed[centre, 2] - flat[centre, 2], want, atol=1e-5)
    bpy.context.view_layer.objects.active = curve
    assert not bpy.ops.snow.press_tracks.poll()  # the curve itself is no snow
    bpy.ops.ed.undo()  # back to the surface as added (the curve came after that step)
    np.testing.assert_allclose(mesh.read_vertices(bpy.context.active_object.data), flat)


# -- tracks kept through rebuilds ---------------------------------------------------------------


def _furrow_depth(offset, track):
    """core.tracks' one-lane furrow at ``offset`` (m) from the curve: -D (1 - (2t / w)^2)^2."""
    u = 2.0 * np.abs(offset) / track.width
    return np.where(u < 1, -track.depth * (1 - u * u) ** 2, 0.0)


def _base(obj):
    """The surface's vertices as its settings build it, without tracks."""
    from snow_addon import properties
    from snow_addon.blender import scene as snow_scene

    settings = properties.surface_settings(obj.snow_illumination.surface)
    return snow_scene.surface_arrays(settings)[0]


def _assert_furrow(obj, y0, track):
    """A one-lane furrow along y = y0 (a curve across the whole surface) at core.tracks' depth
    over the surface its settings build, the snow attributes those of the pressed mesh."""
    from snow_addon import properties
    from snow_addon.blender import mesh
    from snow_addon.core import names, surface

    v, base = mesh.read_vertices(obj.data), _base(obj)
    inside = np.abs(v[:, 1] - y0) < track.width / 2
    assert np.count_nonzero(inside) >= 4 * round(np.sqrt(len(v)))  # rows of the trough
    want = _furrow_depth(v[inside, 1] - y0, track)
    np.testing.assert_allclose(v[inside, 2] - base[inside, 2], want, atol=1e-5)
    settings = properties.surface_settings(obj.snow_illumination.surface)
    values = surface.snow_attributes(
        v, mesh.read_triangles(obj.data), settings.curvature, settings.seed
    )
    kh = mesh.read_attribute(obj.data, names.ATTR_MEAN_CURVATURE)
    np.testing.assert_allclose(kh, values[names.ATTR_MEAN_CURVATURE], rtol=1e-4, atol=1e-3)


def _press(bpy, surface, curve, kind):
    bpy.context.view_layer.update()  # objects linked from Python get their view-layer base here
    for o in bpy.context.view_layer.objects:
        o.select_set(o in (surface, curve))
    bpy.context.view_layer.objects.active = surface
    assert bpy.ops.snow.press_tracks("EXEC_DEFAULT", True, kind=kind) == {"FINISHED"}


def test_tracks_are_pressed_again_when_the_surface_is_rebuilt_with_undo(addon):
    import bpy

    from snow_addon.blender import mesh

    path = tracks.PRESETS["path"]
    bpy.ops.ed.undo_push(message="start")
    assert bpy.ops.snow.add_surface("EXEC_DEFAULT", True, resolution=64, size=2.0) == {"FINISHED"}
    surface = bpy.context.active_object
    _press(bpy, surface, _curve(bpy, [(-1.2, 0.0, 0.0), (1.2, 0.0, 0.0)]), "path")
    surface = bpy.context.active_object
    _assert_furrow(surface, 0.0, path)
    pressed = mesh.read_vertices(surface.data)
    surface.snow_illumination.surface.seed = 5  # the sidebar: rebuilt, the track pressed again
    bpy.ops.ed.undo_push(message="seed")
    assert not np.allclose(mesh.read_vertices(surface.data), pressed, atol=1e-3)  # new snow
    _assert_furrow(surface, 0.0, path)
    surface.snow_illumination.surface.resolution = 49
    bpy.ops.ed.undo_push(message="resolution")
    assert len(surface.data.vertices) == 49 * 49
    _assert_furrow(surface, 0.0, path)
    bpy.ops.ed.undo()  # back to seed 5 at 64 x 64, the track in
    surface = bpy.context.active_object
    assert len(surface.data.vertices) == 64 * 64 and surface.snow_illumination.surface.seed == 5
    _assert_furrow(surface, 0.0, path)
    bpy.ops.ed.undo()
    bpy.ops.ed.undo()  # before Press Tracks: nothing to press again
    surface = bpy.context.active_object
    assert len(surface.snow_illumination.tracks) == 0
    surface.snow_illumination.surface.seed = 6
    np.testing.assert_allclose(mesh.read_vertices(surface.data), _base(surface), atol=1e-6)


def test_a_deleted_track_curve_is_left_out_of_the_rebuild(addon, capsys):
    import bpy
    from test_addon import _draw_all, _sidebar_context

    from snow_addon.blender import mesh

    ski, path = tracks.PRESETS["ski"], tracks.PRESETS["path"]
    assert bpy.ops.snow.add_surface(resolution=64, size=2.0) == {"FINISHED"}
    surface = bpy.context.active_object
    a = _curve(bpy, [(-1.2, -0.5, 0.0), (1.2, -0.5, 0.0)], name="Skis")
    b = _curve(bpy, [(-1.2, 0.4, 0.0), (1.2, 0.4, 0.0)], name="Walk")
    _press(bpy, surface, a, "ski")
    _press(bpy, surface, b, "path")
    b.location.y = 0.1  # the track follows its curve to where it is at the rebuild
    for o in bpy.context.view_layer.objects:
        o.select_set(o == a)
    assert bpy.ops.object.delete() == {"FINISHED"}  # the viewport's Delete
    bpy.context.view_layer.objects.active = surface
    with _sidebar_context():
        log = _draw_all(bpy.context)
    assert ("label", "'Skis' deleted: its track goes at the next rebuild", False) in log
    assert ("label", "Tracks along 1 curve: kept when rebuilt", False) in log
    surface.snow_illumination.surface.seed = 3  # rebuilt: no traceback, the deleted one left out
    message = surface.snow_illumination.update_message  # the panel shows it
    assert "track curve 'Skis' was deleted: its track is left out" in message
    _assert_furrow(surface, 0.5, path)
    v, base = mesh.read_vertices(surface.data), _base(surface)
    skis = np.abs(v[:, 1] + 0.5) < ski.gauge / 2 + ski.width  # where the skis were
    np.testing.assert_allclose(v[skis, 2], base[skis, 2], atol=1e-6)
    records = surface.snow_illumination.tracks
    assert [[c.name for c in press.curves] for press in records] == [["Walk"]]  # forgotten
    bpy.data.objects.remove(b)  # removed from the file: Rebuild Surface warns and rebuilds
    bpy.context.view_layer.objects.active = surface
    assert bpy.ops.snow.rebuild_surface() == {"FINISHED"}
    assert "'Walk' was deleted" in capsys.readouterr().out
    np.testing.assert_allclose(mesh.read_vertices(surface.data), _base(surface), atol=1e-6)
    assert len(surface.snow_illumination.tracks) == 0


def test_press_again_is_press_tracks_on_the_same_mesh(blank):
    import bpy

    from snow_addon.blender import mesh
    from snow_addon.blender import tracks as btracks

    v, tri, _ = grid(n=61)
    obj = bpy.data.objects.new("Snow", mesh.new_mesh("Snow", v, tri))
    blank.collection.objects.link(obj)
    obj.location, obj.rotation_euler, obj.scale = (0.3, 0.1, 1.0), (0.0, 0.0, 0.4), (2.0, 2.0, 1.0)
    curves = [
        _curve(bpy, [(-0.9, 0.0, 1.0), (0.6, 0.2, 1.0)]),
        _curve(bpy, [(0.0, -1.0, 1.0), (0.1, 1.0, 1.0)], name="Other"),
    ]
    feet = tracks.PRESETS["footprints"]
    records = [
        btracks.Pressed((curves[0],), ("Track",)),
        btracks.Pressed((curves[1],), ("Other",), feet),
    ]
    again, notes = btracks.press_again(obj, mesh.read_vertices(obj.data), tri, records)
    assert notes == []
    btracks.press_tracks(obj, [curves[0]])
    btracks.press_tracks(obj, [curves[1]], feet)
    np.testing.assert_allclose(again, mesh.read_vertices(obj.data), atol=1e-6)
    assert np.abs(again[:, 2]).max() > 0.03  # both tracks are in

"""The demo's landscape: the snow surface faded onto a swell, a far field out to the horizon,
a ski track pressed in and a row of fence posts casting long shadows, seen by a standing
photographer (core.horizon)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import bpy
import numpy as np

from ..core import horizon, names, surface, terrain, tracks
from . import compat, drivers, mesh, shader
from . import scene as snow_scene

FAR_NAME = "Snow Far Field"
POST_NAME = "Fence Post"
WOOD_NAME = "Weathered Wood"
WOOD_COLOR = (0.055, 0.042, 0.032)  # grey-brown weathered timber, linear albedo


@dataclass(frozen=True)
class Landscape:
    """The demo's layout, metres. ``size``: the detailed surface's side; ``fade``: how far in
    from its edges its relief fades onto the swell; ``extent``: the far field's half side (the
    horizon: at 2 km a 1.6 m eye sees the ground within 0.05 degrees of it); ``swell``: RMS of
    the metre-scale undulation under both; ``track``: the ski track's polyline (x, y);
    ``posts``: fence post (x, y) positions; ``post_height`` and ``post_radius``; ``camera``:
    the photographer's eye (location, target; 1.55 m up, the horizon on the upper third) and
    ``lens`` (mm)."""

    size: float = 16.0
    resolution: int = 320
    fade: float = 3.0
    extent: float = 2000.0
    swell: float = 0.25
    track: tuple = ((0.9, -6.5), (0.6, -3.0), (-0.4, 0.5), (-2.4, 3.5), (-5.2, 6.0))
    posts: tuple = tuple((1.8 + 0.09 * y, y) for y in np.arange(-1.0, 60.0, 3.2))
    post_height: float = 1.2
    post_radius: float = 0.05
    camera: dict = dataclasses.field(
        default_factory=lambda: {"location": (0.0, -6.0, 1.55), "target": (0.4, 12.0, -0.6)}
    )
    lens: float = 28.0


DEMO = Landscape()
#: the demo's sun (elevation, azimuth in degrees): low, ahead and to the right of the camera,
#: so the posts' shadows run towards the eye across the ski track
SUN = (12.0, 35.0)


def near_shape(layout: Landscape):
    """``shape(vertices, triangles)`` for scene.build_surface_mesh: the surface's relief faded
    flat towards its edges, the swell added, the ski track pressed in."""

    def shape(vertices, triangles):
        v = np.array(vertices, dtype=np.float64)
        fade = horizon.edge_fade(v, layout.size / 2.0, layout.fade)
        v[:, 2] = v[:, 2] * fade + horizon.swell(v, layout.swell)
        return tracks.press(v, [np.array(layout.track)], tracks.PRESETS["ski"])

    return shape


def add_far_field(scene: bpy.types.Scene, near: bpy.types.Object, layout: Landscape):
    """The far field around ``near`` (its inner edge on near's outer vertices), on the swell,
    with the snow material. Its curvature is normalised by the near surface's scale (a swell
    is nearly flat: normalised by itself it would read as deep hollows) and its relative
    height is 0."""
    inner = np.linspace(-layout.size / 2.0, layout.size / 2.0, layout.resolution)
    vertices, triangles = horizon.far_field(inner, layout.extent)
    vertices[:, 2] = horizon.swell(vertices, layout.swell)
    values = surface.snow_attributes(vertices, triangles)
    near_kh = mesh.read_attribute(near.data, names.ATTR_MEAN_CURVATURE)
    scale = float(np.percentile(np.abs(near_kh), 99.0)) or 1.0
    values[names.ATTR_CURVATURE] = np.clip(values[names.ATTR_MEAN_CURVATURE] / scale, -1.0, 1.0)
    values[names.ATTR_RELATIVE_HEIGHT] = np.zeros(len(vertices))
    me = mesh.new_mesh(FAR_NAME, vertices, triangles, terrain.planar_uv(vertices))
    mesh.write_attributes(me, values)
    if names.RELIEF_BAND_KEY in near.data:
        me[names.RELIEF_BAND_KEY] = near.data[names.RELIEF_BAND_KEY]
    me.materials.append(near.active_material)
    obj = bpy.data.objects.new(FAR_NAME, me)
    scene.collection.objects.link(obj)
    return obj


def ground_height(near: bpy.types.Object, layout: Landscape, xy: np.ndarray) -> np.ndarray:
    """(n,) ground heights under ``xy``: the near surface's nearest vertex inside it, the swell
    outside."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    z = horizon.swell(xy, layout.swell)
    half, n = layout.size / 2.0, layout.resolution
    inside = np.all(np.abs(xy) <= half, axis=1)
    cells = np.rint((xy[inside] + half) / layout.size * (n - 1)).astype(np.int64)
    z[inside] = mesh.read_vertices(near.data)[cells[:, 1] * n + cells[:, 0], 2]
    return z


def add_fence(scene: bpy.types.Scene, near: bpy.types.Object, layout: Landscape) -> list:
    """Fence posts at ``layout.posts``, sunk 10 cm into the snow, leaning a little each way
    (seeded), in one weathered-wood material."""
    wood = bpy.data.materials.get(WOOD_NAME) or bpy.data.materials.new(WOOD_NAME)
    bsdf = compat.node_tree(wood).nodes.get("Principled BSDF")
    if bsdf is not None:
        bsdf.inputs["Base Color"].default_value = (*WOOD_COLOR, 1.0)
        bsdf.inputs["Roughness"].default_value = 0.9
    wood.diffuse_color = (*WOOD_COLOR, 1.0)
    xy = np.array(layout.posts, dtype=np.float64)
    ground = ground_height(near, layout, xy)
    lean = np.random.default_rng(7).normal(0.0, math.radians(2.5), (len(xy), 2))
    template = _post_mesh(layout)
    template.materials.append(wood)
    posts = []
    for (x, y), z, (lx, ly) in zip(xy, ground, lean, strict=True):
        obj = bpy.data.objects.new(POST_NAME, template)
        obj.location = (x, y, z - 0.1)
        obj.rotation_euler = (lx, ly, 0.0)
        scene.collection.objects.link(obj)
        posts.append(obj)
    return posts


def _post_mesh(layout: Landscape) -> bpy.types.Mesh:
    """A 12-sided post, base at the origin, ``post_height`` + 10 cm tall, capped."""
    sides, r, h = 12, layout.post_radius, layout.post_height + 0.1
    a = np.linspace(0.0, 2.0 * np.pi, sides, endpoint=False)
    ring = np.column_stack((r * np.cos(a), r * np.sin(a)))
    vertices = np.vstack(
        (np.column_stack((ring, np.zeros(sides))), np.column_stack((ring, np.full(sides, h))))
    )
    vertices = np.vstack((vertices, [[0.0, 0.0, h]]))
    i = np.arange(sides)
    j = (i + 1) % sides
    walls = np.vstack(
        (np.column_stack((i, j, j + sides)), np.column_stack((i, j + sides, i + sides)))
    )
    cap = np.column_stack((i + sides, j + sides, np.full(sides, 2 * sides)))
    return mesh.new_mesh(POST_NAME, vertices, np.vstack((walls, cap)))


def landscape_scene(
    scene: bpy.types.Scene,
    settings: snow_scene.SurfaceSettings,
    sun_elevation: float,
    sun_azimuth: float,
    layout: Landscape = DEMO,
) -> bpy.types.Object:
    """The demo: scene.default_scene's sun, sky and snow material on ``layout``'s landscape
    (``settings``' surface type and seed at the layout's size and resolution)."""
    settings = dataclasses.replace(settings, size=layout.size, resolution=layout.resolution)
    sun = snow_scene.ensure_sun(scene, sun_elevation, sun_azimuth)
    material = shader.ensure_material()
    me = snow_scene.build_surface_mesh(settings, shape=near_shape(layout))
    me.materials.append(material)
    near = bpy.data.objects.new(snow_scene.SURFACE_NAME, me)
    scene.collection.objects.link(near)
    add_far_field(scene, near, layout)
    add_fence(scene, near, layout)
    snow_scene.ensure_sky(scene, sun)
    snow_scene.ensure_camera(scene, **layout.camera, lens=layout.lens)
    scene.camera.data.clip_end = 2.0 * layout.extent
    drivers.bind_sun(material, sun)
    drivers.bind_camera(material, scene)
    scene.view_settings.exposure = 0.0
    return near

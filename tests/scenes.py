"""Scenes shaped like the .blend files people really have, built in the running Blender.

Each builder starts from the current (empty) file and returns a Scene: the objects a user
would select, and what the tests look at. Sizes are kept small enough for tests; the shapes
are those of real files: a heightmap terrain made by modifiers under a mirrored transform, a
game level saved in Edit Mode, props with their own (textured, legacy, shared) materials and
linked duplicates, an armature-deformed character with no ground, a scene with no camera and
no light.
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass, field

import bpy
import numpy as np
from mathutils import Matrix, Vector

from snow_addon.blender import compat, mesh
from snow_addon.core import terrain


@dataclass
class Scene:
    """A built scene: ``selected`` the objects to snow on, ``named`` the ones tests look at,
    ``view`` (direction, distance, target) for a camera that sees the snow."""

    name: str
    selected: list
    named: dict = field(default_factory=dict)
    view: tuple = ((0.3, -1.0, 0.8), 10.0, (0.0, 0.0, 0.0))


def _link(obj, scene=None):
    (scene or bpy.context.scene).collection.objects.link(obj)
    return obj


def _object(name, vertices, triangles, scene=None):
    return _link(bpy.data.objects.new(name, mesh.new_mesh(name, vertices, triangles)), scene)


def box_arrays(lo, hi):
    """A closed box: 8 vertices, 12 outward CCW triangles."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    v = np.array(
        [[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0]]
        + [[x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]],
        dtype=np.float64,
    )
    quads = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
    return v, np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])


def merged(parts):
    """One (vertices, triangles) from several."""
    offsets = np.cumsum([0] + [len(v) for v, _ in parts[:-1]])
    v = np.concatenate([v for v, _ in parts])
    return v, np.concatenate([t + o for (_, t), o in zip(parts, offsets, strict=True)])


def principled(name, color, image=None):
    """A Principled BSDF material of ``color`` (an image texture instead when given)."""
    mat = bpy.data.materials.new(name)
    tree = compat.node_tree(mat)
    bsdf = next(n for n in tree.nodes if n.type == "BSDF_PRINCIPLED")
    bsdf.inputs["Base Color"].default_value = (*color, 1.0)
    if image is not None:
        tex = tree.nodes.new("ShaderNodeTexImage")
        tex.image = image
        tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    return mat


def legacy_diffuse(name, color):
    """A material as old files have them: a Diffuse BSDF into the output."""
    mat = bpy.data.materials.new(name)
    tree = compat.node_tree(mat)
    for node in list(tree.nodes):
        if node.type != "OUTPUT_MATERIAL":
            tree.nodes.remove(node)
    diffuse = tree.nodes.new("ShaderNodeBsdfDiffuse")
    diffuse.inputs["Color"].default_value = (*color, 1.0)
    out = next(n for n in tree.nodes if n.type == "OUTPUT_MATERIAL")
    tree.links.new(diffuse.outputs["BSDF"], out.inputs["Surface"])
    return mat


def _image(name, pixels):
    """A packed float image from (h, w) grey or (h, w, 4) values (kept in the .blend)."""
    h, w = pixels.shape[:2]
    img = bpy.data.images.new(name, w, h, float_buffer=True)
    rgba = pixels if pixels.ndim == 3 else np.repeat(pixels[..., None], 4, axis=2)
    rgba = rgba.astype(np.float32).copy()
    rgba[..., 3] = 1.0
    img.pixels.foreach_set(rgba.ravel())
    img.pack()
    return img


def sun_and_sky(scene=None, elevation=35.0):
    """A sun light and a plain grey-blue world."""
    scene = scene or bpy.context.scene
    sun = _link(bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN")), scene)
    sun.data.energy = 3.0
    sun.rotation_euler = (math.radians(90.0 - elevation), 0.0, math.radians(30.0))
    world = bpy.data.worlds.new("World")
    tree = compat.node_tree(world)
    tree.nodes["Background"].inputs["Color"].default_value = (0.35, 0.45, 0.6, 1.0)
    scene.world = world
    return sun


def camera(view, scene=None, name="Camera"):
    """A camera from ``view`` = (direction, distance, target), looking at the target."""
    scene = scene or bpy.context.scene
    direction, distance, target = view
    d = Vector(direction).normalized()
    cam = _link(bpy.data.objects.new(name, bpy.data.cameras.new(name)), scene)
    cam.location = Vector(target) + distance * d
    cam.rotation_euler = (-d).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    return cam


# -- the scenes -------------------------------------------------------------------------------


def heightmap_terrain(levels=6, mirrored="object", roughness=0.0) -> Scene:
    """A 1-face plane under Subdivision (simple) + Displace by a heightmap image: hills, a rock
    cliff; scale (8, -8, 4) on the object (``mirrored="object"``) or on an empty it is parented
    to (``"parent"``), and parented to a rotated, moved empty either way. ``roughness`` > 0
    adds seeded noise of that amplitude (heightmap units, 2 m each in the world) on a 512 px
    heightmap (3 cm texels): the rough heightmap of a scanned or generated terrain."""
    bpy.ops.mesh.primitive_plane_add(size=2.0)
    plane = bpy.context.active_object
    plane.name = "Terrain"
    n = 512 if roughness else 128
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    h = 0.35 + 0.2 * np.sin(7 * x) * np.cos(5 * y) + 0.05 * np.sin(31 * x + 17 * y)
    h += 0.35 / (1 + np.exp(-(x - 0.6) * 60))  # a cliff band along x = 0.6
    h += roughness * np.random.default_rng(31).random((n, n))
    texture = bpy.data.textures.new("Heightmap", "IMAGE")
    texture.image = _image("Heightmap", h)
    sub = plane.modifiers.new("Subdivision", "SUBSURF")
    sub.subdivision_type = "SIMPLE"
    sub.levels = sub.render_levels = levels
    displace = plane.modifiers.new("Displace", "DISPLACE")
    displace.texture, displace.texture_coords, displace.strength = texture, "UV", 0.5
    displace.mid_level = 0.0
    bpy.ops.object.empty_add(location=(3.0, 1.0, 0.5))
    empty = bpy.context.active_object
    empty.name = "Terrain Root"
    empty.rotation_euler = (0.0, 0.0, 0.4)
    if mirrored == "object":
        plane.scale = (8.0, -8.0, 4.0)
    else:
        empty.scale = (8.0, -8.0, 4.0)
    plane.parent = empty
    rock = principled("Rock", (0.25, 0.22, 0.2))
    plane.data.materials.append(rock)
    sun_and_sky()
    bpy.context.view_layer.update()
    return Scene("terrain", [plane], {"terrain": plane}, ((0.4, -1.0, 0.9), 30.0, (3, 1, 1)))


def _level_arrays(rooms=3, floor_cells=130):
    """A game level: a finely cut floor (30k+ triangles), rooms of 10 cm walls with doorways,
    a staircase and a roof slab over the last room, metres."""
    size = 8.0 * rooms
    axis = np.linspace(0.0, size, floor_cells)
    xx, yy = np.meshgrid(axis, axis)
    floor = np.column_stack((xx.ravel(), yy.ravel(), np.zeros(xx.size)))
    parts = [(floor, terrain.grid_triangles(floor_cells))]
    for k in range(rooms + 1):  # walls across x, a 1.5 m doorway in each
        x = 8.0 * k
        parts.append(box_arrays((x, 0.0, 0.0), (x + 0.1, 3.0, 2.5)))
        parts.append(box_arrays((x, 4.5, 0.0), (x + 0.1, size, 2.5)))
    parts.append(box_arrays((0.0, size - 0.1, 0.0), (size, size, 2.5)))  # back wall
    for k in range(8):  # stairs up to a landing
        parts.append(box_arrays((2.0 + 0.3 * k, 6.0, 0.0), (2.3 + 0.3 * k, 7.5, 0.2 * (k + 1))))
    parts.append(box_arrays((size - 8.0, 0.0, 2.5), (size + 0.5, size, 2.7)))  # roof, overhang
    return merged(parts)


def level(save_in_edit_mode=True) -> Scene:
    """A multi-room level of 30k+ faces; saved in Edit Mode and opened again (as many files
    are), so it starts in Edit Mode with the level active."""
    v, t = _level_arrays()
    obj = _object("Level", v, t)
    obj.data.materials.append(principled("Concrete", (0.5, 0.5, 0.48)))
    sun_and_sky()
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    if save_in_edit_mode:
        bpy.ops.object.mode_set(mode="EDIT")
        path = os.path.join(tempfile.mkdtemp(prefix="snow_level_"), "level.blend")
        bpy.ops.wm.save_as_mainfile(filepath=path)
        bpy.ops.wm.open_mainfile(filepath=path)
        obj = bpy.data.objects["Level"]
    return Scene("level", [obj], {"level": obj}, ((0.2, -1.0, 1.2), 34.0, (12, 12, 0)))


def props() -> Scene:
    """A yard: ground, a red box (Principled), a blue box (legacy Diffuse), a crate with an
    image texture, three linked duplicates of one box sharing a material, a red car."""
    ground = _object("Ground", *terrain_plane(12.0, 2))
    ground.data.materials.append(principled("Asphalt", (0.08, 0.08, 0.08)))
    red = _object("Red Box", *box_arrays((-0.65, -0.65, 0.0), (0.65, 0.65, 1.3)))
    red.data.materials.append(principled("Red", (0.8, 0.02, 0.02)))
    blue = _object("Blue Box", *box_arrays((1.5, -0.5, 0.0), (2.5, 0.5, 1.0)))
    blue.data.materials.append(legacy_diffuse("Blue", (0.02, 0.05, 0.8)))
    check = (np.indices((16, 16)).sum(axis=0) % 2).astype(float) * 0.6 + 0.2
    crate = _object("Crate", *box_arrays((-2.5, 1.0, 0.0), (-1.7, 1.8, 0.8)))
    crate.data.materials.append(principled("Crate", (1, 1, 1), _image("Planks", check)))
    shared = principled("Yellow", (0.8, 0.6, 0.05))
    first = _object("Barrel", *box_arrays((-0.3, -0.3, 0.0), (0.3, 0.3, 0.9)))
    first.data.materials.append(shared)
    first.location = (-2.0, -2.0, 0.0)
    copies = [first]
    for k in (1, 2):
        dup = _link(bpy.data.objects.new(f"Barrel.{k:03d}", first.data))  # linked duplicate
        dup.location = (-2.0 + 0.8 * k, -2.0, 0.0)
        copies.append(dup)
    paint = principled("Car Paint", (0.6, 0.0, 0.02))
    car = _object(
        "Car",
        *merged(
            [
                box_arrays((2.0, 1.5, 0.3), (4.4, 2.5, 0.9)),
                box_arrays((2.6, 1.6, 0.9), (3.8, 2.4, 1.4)),
            ]
        ),
    )
    car.data.materials.append(paint)
    sun_and_sky()
    objects = [ground, red, blue, crate, *copies, car]
    named = {"red": red, "blue": blue, "crate": crate, "ground": ground, "car": car}
    return Scene("props", objects, named, ((0.5, -1.0, 0.7), 11.0, (0.0, 0.0, 0.5)))


def terrain_plane(size, n):
    """An n x n vertex grid plane of ``size`` centred at the origin, normals up."""
    axis = np.linspace(-size / 2, size / 2, n)
    xx, yy = np.meshgrid(axis, axis)
    return np.column_stack((xx.ravel(), yy.ravel(), np.zeros(n * n))), terrain.grid_triangles(n)


def _tube(radius, height, rings, segments):
    """An open cylinder along +Z with closed caps, outward CCW."""
    angle = np.linspace(0.0, 2 * math.pi, segments, endpoint=False)
    z = np.linspace(0.0, height, rings)
    ring = np.column_stack((np.cos(angle), np.sin(angle))) * radius
    v = np.column_stack((np.tile(ring, (rings, 1)), np.repeat(z, segments)))
    i, j = np.meshgrid(np.arange(segments), np.arange(rings - 1))
    a = (j * segments + i).ravel()
    b = (j * segments + (i + 1) % segments).ravel()
    sides = np.concatenate(
        [np.column_stack((a, b, b + segments)), np.column_stack((a, b + segments, a + segments))]
    )
    v = np.vstack((v, [[0, 0, 0], [0, 0, height]]))
    bottom, top = len(v) - 2, len(v) - 1
    k = np.arange(segments)
    caps = np.concatenate(
        [
            np.column_stack((np.full(segments, bottom), (k + 1) % segments, k)),
            np.column_stack(
                (
                    np.full(segments, top),
                    (rings - 1) * segments + k,
                    (rings - 1) * segments + (k + 1) % segments,
                )
            ),
        ]
    )
    return v, np.concatenate([sides, caps])


def character() -> Scene:
    """A character standing on nothing: a body tube deformed by a two-bone armature (weights by
    height), the upper bone bent forward 40 degrees; no ground in the file."""
    body = _object("Character", *_tube(0.3, 1.8, 24, 24))
    body.data.materials.append(principled("Jacket", (0.1, 0.3, 0.1)))
    arm = _link(bpy.data.objects.new("Rig", bpy.data.armatures.new("Rig")))
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="EDIT")
    lower = arm.data.edit_bones.new("Lower")
    lower.head, lower.tail = (0, 0, 0), (0, 0, 0.9)
    upper = arm.data.edit_bones.new("Upper")
    upper.head, upper.tail, upper.parent = (0, 0, 0.9), (0, 0, 1.8), lower
    bpy.ops.object.mode_set(mode="OBJECT")
    z = mesh.read_vertices(body.data)[:, 2]
    w_up = np.clip((z - 0.6) / 0.6, 0.0, 1.0)
    for name, weights in (("Lower", 1.0 - w_up), ("Upper", w_up)):
        group = body.vertex_groups.new(name=name)
        for value in np.unique(np.round(weights, 2)):
            idx = np.flatnonzero(np.round(weights, 2) == value).tolist()
            group.add(idx, float(value), "REPLACE")
    body.modifiers.new("Armature", "ARMATURE").object = arm
    arm.pose.bones["Upper"].rotation_mode = "XYZ"
    arm.pose.bones["Upper"].rotation_euler = (math.radians(40.0), 0.0, 0.0)
    sun_and_sky()
    bpy.context.view_layer.update()
    return Scene(
        "character", [body], {"character": body, "rig": arm}, ((0.6, -1.0, 0.4), 5.0, (0, 0, 1))
    )


def bare() -> Scene:
    """No camera, no light, no world: a bumpy mound on a plane, as a modelling file starts."""
    v, t = terrain.height_field(48, 6.0, amplitude=0.4, smooth_passes=4, seed=3)
    mound = _object("Mound", v, t)
    scene = bpy.context.scene
    scene.world = None
    return Scene("bare", [mound], {"mound": mound}, ((0.3, -1.0, 0.9), 9.0, (0.0, 0.0, 0.0)))


def displaced_surface(transform="object", levels=7) -> Scene:
    """The heightmap surface of ``heightmap_terrain``, 16 x 16 m and 2 m of relief in the
    world, made three ways: ``"none"`` (a 16 m plane, identity transform), ``"object"`` (a
    2 m plane with scale (8, -8, 4)), ``"parent"`` (that scale on an empty it is parented to).
    For comparing what the snow looks like whatever transform made the same world shape."""
    built = heightmap_terrain(
        levels=levels, mirrored="object" if transform == "object" else "parent"
    )
    plane, root = built.named["terrain"], built.named["terrain"].parent
    root.location, root.rotation_euler = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    if transform == "none":
        plane.parent = None
        bpy.data.objects.remove(root)
        plane.data.transform(Matrix.Diagonal((8.0, 8.0, 1.0, 1.0)))
        plane.modifiers["Displace"].strength *= 4.0
    bpy.context.view_layer.update()
    view = ((0.0, -1.0, 0.8), 14.0, (0.0, 0.0, 1.0))
    return Scene(f"displaced_{transform}", [plane], {"terrain": plane}, view)


def table() -> Scene:
    """A garden table on a paved floor of ONE quad (10 x 10 m, 4 vertices): a 2 x 2 m top
    (4 cm thick, 75 cm up) on four 6 cm legs, each its own material."""
    h = 5.0
    quad = np.array([[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]], dtype=np.float64)
    floor = _object("Floor", quad, np.array([[0, 1, 2], [0, 2, 3]]))
    floor.data.materials.append(principled("Paving", (0.35, 0.3, 0.28)))
    parts = [box_arrays((-1.0, -1.0, 0.71), (1.0, 1.0, 0.75))]
    for x, y in ((-1.0, -1.0), (0.94, -1.0), (-1.0, 0.94), (0.94, 0.94)):
        parts.append(box_arrays((x, y, 0.0), (x + 0.06, y + 0.06, 0.71)))
    top = _object("Table", *merged(parts))
    top.data.materials.append(principled("Teak", (0.35, 0.18, 0.08)))
    sun_and_sky()
    named = {"floor": floor, "table": top}
    return Scene("table", [floor, top], named, ((0.5, -1.0, 0.8), 7.0, (0.0, 0.0, 0.3)))


BUILDERS = {
    "terrain": heightmap_terrain,
    "level": level,
    "props": props,
    "character": character,
    "bare": bare,
    "table": table,
}

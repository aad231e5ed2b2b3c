"""A 1M-face snow cover by phases and Blender's BVH ray casts for the same nodes, in a fresh
process for scripts/bench/cover.py.

    python -m scripts.bench.cover_million_worker ARGS_JSON      (prints "RESULT {json}")
"""

from __future__ import annotations

import json
import os
import sys
import time

import bpy
import numpy as np
from mathutils import Vector
from mathutils.bvhtree import BVHTree

from scripts.bench import large_worker
from scripts.common import cold_group_build
from snow_addon import operators
from snow_addon.blender import cover, mesh
from snow_addon.core import cover as core
from snow_addon.core import surface, terrain

if __name__ == "__main__":
    n = json.loads(sys.argv[1])["grid"]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=n, y_subdivisions=n, size=6.0)
    obj = bpy.context.active_object
    co = np.empty(len(obj.data.vertices) * 3)
    obj.data.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    co[:, 2] = 0.25 * core.value_noise(co[:, 0], co[:, 1], 1.5, seed=5, octaves=3)
    obj.data.vertices.foreach_set("co", co.ravel())
    obj.data.update()
    bpy.context.view_layer.update()
    dg = bpy.context.evaluated_depsgraph_get()
    settings = core.CoverSettings()
    out = {"faces": len(obj.data.polygons)}
    t = time.perf_counter()
    own, others = cover.read_geometry(dg, [obj], True)
    out["read_s"] = round(time.perf_counter() - t, 3)
    v, tris = own[obj]
    t = time.perf_counter()
    c = core.build_cover(v, tris, settings, others)
    out["cover_s"] = round(time.perf_counter() - t, 3)
    t = time.perf_counter()
    values = surface.snow_attributes(c.vertices, c.triangles, seed=0)
    out["attributes_s"] = round(time.perf_counter() - t, 3)
    t = time.perf_counter()
    me = mesh.new_mesh("bench", c.vertices, c.triangles, terrain.planar_uv(c.vertices))
    mesh.write_attributes(me, values)
    out["write_s"] = round(time.perf_counter() - t, 3)
    out["cover_vertices"] = len(c.vertices)
    grid = c.grid
    t = time.perf_counter()
    core.rasterise_max(v, tris, grid)
    out["sky_raster_all_faces_s"] = round(time.perf_counter() - t, 3)
    t = time.perf_counter()
    tree = BVHTree.FromObject(obj, dg)
    out["bvh_build_s"] = round(time.perf_counter() - t, 3)
    xx, yy = grid.xy()
    sample = np.column_stack((xx.ravel(), yy.ravel()))[:: max(grid.size // 20000, 1)]
    up = Vector((0.0, 0.0, 1.0))
    t = time.perf_counter()
    for x, y in sample:
        tree.ray_cast(Vector((x, y, -10.0)), up)
    per_ray = (time.perf_counter() - t) / len(sample)
    out["bvh_rays_for_all_nodes_s"] = round(per_ray * grid.size, 3)
    out["grid_nodes"] = grid.size
    import snow_addon

    snow_addon.register()
    out["group_build_s"] = cold_group_build()  # the operator appends it: a first use adds this
    bpy.data.meshes.remove(me)
    for o in bpy.context.view_layer.objects:
        o.select_set(o == obj)
    bpy.context.view_layer.objects.active = obj
    operators.progress = large_worker.Recorder  # its stages: the longest, the memory
    large_worker.phase("operator", bpy.ops.snow.add_cover, out)
    out["operator_s"] = out["operator"]["seconds"]
    print("RESULT " + json.dumps(out))
    sys.stdout.flush()
    os._exit(0)

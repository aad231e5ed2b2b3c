"""Saved files render the same without the add-on; the sun drivers follow an animated sun and
the pixel footprint the camera; EEVEE renders the material and does not recompile when a
socket value changes."""

from __future__ import annotations

import os

import numpy as np
import pytest

pytest.importorskip("bpy")

from subproc import run_python  # noqa: E402

READ_EXR = """
def read(path):
    img = bpy.data.images.load(path)
    px = np.empty(len(img.pixels), dtype=np.float32)
    img.pixels.foreach_get(px)
    return px
def sun_axis_and_socket():
    sun = bpy.data.objects["Snow Sun"]
    node = bpy.data.materials["Snow"].node_tree.nodes["Snow Illumination"]
    return list(sun.matrix_world.col[2][:3]), list(node.inputs["Sun Direction"].default_value)
"""

BUILD = (
    """
import bpy, json, math, numpy as np
from snow_addon.blender import scene as snow_scene
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
snow_scene.default_scene(scene, snow_scene.SurfaceSettings(resolution=24), 12.0, 0.0)
snow_scene.configure_render(scene, "cycles", 2, (32, 24))
scene.render.image_settings.file_format = "OPEN_EXR"
sun = bpy.data.objects["Snow Sun"]
sun.keyframe_insert("rotation_euler", frame=1)
sun.rotation_euler[0] += 0.5
sun.rotation_euler[2] += 1.0
sun.keyframe_insert("rotation_euler", frame=10)
scene.frame_set(1)
bpy.ops.wm.save_as_mainfile(filepath="snow.blend")
"""
    + READ_EXR
    + """
out = {}
for frame in (1, 10):
    scene.frame_set(frame)
    out[f"axis{frame}"], out[f"socket{frame}"] = sun_axis_and_socket()
    scene.render.filepath = f"//a{frame}.exr"
    bpy.ops.render.render(write_still=True)
    out[f"mean{frame}"] = float(read(bpy.path.abspath(scene.render.filepath)).mean())
print("RESULT " + json.dumps(out))
"""
)

REOPEN = (
    """
import bpy, json, importlib.util, numpy as np
assert importlib.util.find_spec("snow_addon") is None, "the add-on must not be importable here"
bpy.ops.wm.open_mainfile(filepath="snow.blend", use_scripts=False)
scene = bpy.context.scene
"""
    + READ_EXR
    + """
out = {"diff": 0.0}
for frame in (1, 10):
    scene.frame_set(frame)
    out[f"axis{frame}"], out[f"socket{frame}"] = sun_axis_and_socket()
    scene.render.filepath = f"//b{frame}.exr"
    bpy.ops.render.render(write_still=True)
    a = read(bpy.path.abspath(f"//a{frame}.exr"))
    b = read(bpy.path.abspath(scene.render.filepath))
    out["diff"] = max(out["diff"], float(np.abs(a - b).max()))
tree = bpy.data.materials["Snow"].node_tree
out["simple"] = [f.driver.is_simple_expression for f in tree.animation_data.drivers]
camera, r = scene.camera.data, scene.render
camera.lens *= 2.0  # the crystal level of detail follows the camera without the add-on
bpy.context.view_layer.update()
out["footprint"] = tree.nodes["Snow Illumination"].inputs["Pixel Footprint"].default_value[0]
out["expected"] = camera.sensor_width / camera.lens / max(r.resolution_x, r.resolution_y)
print("RESULT " + json.dumps(out))
"""
)


def test_saved_file_renders_the_same_without_the_addon_and_follows_the_sun(tmp_path):
    first = run_python(BUILD, tmp_path)
    second = run_python(REOPEN, tmp_path, with_addon=False)
    for result in (first, second):
        for frame in (1, 10):
            axis = np.array(result[f"axis{frame}"])
            assert np.allclose(result[f"socket{frame}"], axis / np.linalg.norm(axis), atol=1e-4)
    assert not np.allclose(first["axis1"], first["axis10"], atol=0.1)  # the sun really moved
    assert first["mean1"] > 0.05  # not a black image
    assert second["diff"] <= 1e-6
    assert second["simple"] == [True] * 5  # 3 sun axes, 2 pixel-footprint terms: no Python
    assert second["footprint"] == pytest.approx(second["expected"], rel=1e-6)


EEVEE = """
import bpy, json, os, time
from snow_addon.blender import scene as snow_scene, shader
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
obj = snow_scene.default_scene(scene, snow_scene.SurfaceSettings(resolution=16), 12.0, 0.0)
snow_scene.configure_render(scene, "eevee", 1, (32, 24))
scene.view_layers[0].aovs.add().name = shader.GLINT_AOV
times = []
for mu in (0.5, 0.3):
    shader.set_params(obj.active_material, {"mu": mu})
    scene.render.filepath = os.path.join(os.getcwd(), f"eevee_{mu}.png")  # 5.0: no '//' unsaved
    start = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    times.append(time.perf_counter() - start)
img = bpy.data.images.load(os.path.join(os.getcwd(), "eevee_0.5.png"))
print("RESULT " + json.dumps({"engine": scene.render.engine, "times": times,
                              "max": max(img.pixels[:])}))
"""


@pytest.mark.skipif(os.environ.get("SNOW_SKIP_EEVEE") == "1", reason="SNOW_SKIP_EEVEE=1")
def test_eevee_renders_and_a_socket_change_does_not_recompile(tmp_path):
    result = run_python(EEVEE, tmp_path, env={"MESA_SHADER_CACHE_DISABLE": "true"})
    first, second = result["times"]
    assert result["engine"].startswith("BLENDER_EEVEE")
    assert result["max"] > 0.2
    # a recompile costs as much as the first render (tens of seconds under llvmpipe)
    assert second < 0.5 * first, result

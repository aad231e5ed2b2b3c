"""scripts/render.py: the argument checks and exit codes, the Blender (`-P ... --`) form, tiny
renders through the command line in a fresh process, --objects on a saved file, frame ranges
and the multilayer EXR with the snow_glint pass."""

from __future__ import annotations

import importlib.util
import math
import os
import struct
import subprocess
import sys
import zlib

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = os.path.join(ROOT, "scripts", "render.py")
TINY = ["--resolution", "48x27", "--samples", "2", "--engine", "cycles"]


def _load_cli():
    spec = importlib.util.spec_from_file_location("render_cli", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


cli = _load_cli()


def _error(capsys, argv):
    """Run main(argv); return (exit status, stderr lines)."""
    code = cli.main(argv)
    lines = capsys.readouterr().err.strip().splitlines()
    return code, lines


# -- arguments (no Blender needed) --------------------------------------------------------


@pytest.mark.parametrize(
    "args, code, words",
    [
        (["--resolution", "12x"], 2, "WxH"),
        (["--resolution", "0x10"], 2, "WxH"),
        (["--engine", "luxcore"], 2, "luxcore"),
        (["--samples", "0"], 2, "positive"),
        (["--frames", "5-2"], 2, "before the first"),
        (["--set", "nope=1"], 2, "unknown parameter 'nope'"),
        (["--set", "mu"], 2, "KEY=VALUE"),
        (["--set", "mu=abc"], 2, "one number"),
        (["--set", "mu=7"], 2, "outside"),
        (["--set", "base_color=1,1"], 2, "r,g,b"),
        (["--set", "glint_angle=45"], 2, "degrees"),
        (["--bloom", "huge"], 2, "huge"),
        (["--debug", "nothing"], 2, "nothing"),
        (["--blend", "/nonexistent/snow.blend"], 1, "no such file"),
        (["--preset", "no_such_preset"], 2, "no_such_preset"),
        (["--surface-resolution", "1"], 2, "at least 2"),
        (["--sun-elevation", "-3"], 2, "below the horizon"),
        (["--meter", "--exposure", "1"], 2, "not allowed with"),
        (["--scene", "valley"], 2, "valley"),
    ],
)
def test_bad_arguments_exit_with_one_line(capsys, tmp_path, args, code, words):
    status, lines = _error(capsys, ["render.py", "--output", str(tmp_path / "a.png"), *args])
    assert status == code
    assert len(lines) == 1 and lines[0].startswith("render.py: error:"), lines
    assert words in lines[0]
    assert not os.listdir(tmp_path)


def test_missing_output_and_bad_extension(capsys, tmp_path):
    assert _error(capsys, ["render.py"])[0] == 2
    status, lines = _error(capsys, ["render.py", "--output", str(tmp_path / "a.jpg")])
    assert status == 2 and len(lines) == 1 and ".png or .exr" in lines[0]


def test_blender_argv_everything_before_dashes_is_blenders():
    argv = ["blender", "-b", "scene.blend", "-P", "scripts/render.py", "--", "--output", "x.png"]
    assert cli.script_args(argv) == ["--output", "x.png"]
    assert cli.script_args(["scripts/render.py", "--output", "x.png"]) == ["--output", "x.png"]
    with pytest.raises(cli.CliError, match="after '--'"):
        cli.script_args(["blender", "-b", "-P", "scripts/render.py", "--output", "x.png"])


def test_set_values_are_converted_to_model_units():
    args = cli.parse_args(
        [
            "--output",
            "a.png",
            "--set",
            "glint_angle=3",
            "--set",
            "mu=0.4",
            "--set",
            "subsurface_color=0.2,0.1,0",
            "--set",
            "prism_angle_max=180",
        ]
    )
    assert args.values["glint_angle"] == pytest.approx(math.radians(3.0))
    assert args.values["prism_angle_max"] == pytest.approx(math.pi)
    assert args.values["mu"] == 0.4
    assert args.values["subsurface_color"] == (0.2, 0.1, 0.0)


def test_frame_paths():
    assert cli.frame_paths("o/a.png", None, 7) == [(7, os.path.abspath("o/a.png"))]
    assert [os.path.basename(p) for _, p in cli.frame_paths("a.png", (1, 2), 1)] == [
        "a_0001.png",
        "a_0002.png",
    ]
    assert [os.path.basename(p) for _, p in cli.frame_paths("f##.exr", (9, 10), 1)] == [
        "f09.exr",
        "f10.exr",
    ]


# -- Blender ------------------------------------------------------------------------------

bpy_needed = pytest.mark.skipif(importlib.util.find_spec("bpy") is None, reason="needs bpy")


def _run_cli(args, cwd):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return subprocess.run(
        [sys.executable, SCRIPT, *args],
        cwd=cwd,
        env=env,
        text=True,
        capture_output=True,
        timeout=300,
    )


def _png(path) -> np.ndarray:
    """(h, w, 4) float pixels of a PNG, read with Blender (rows bottom to top)."""
    import bpy

    img = bpy.data.images.load(str(path))
    px = np.empty(len(img.pixels), dtype=np.float32)
    img.pixels.foreach_get(px)
    w, h = img.size
    bpy.data.images.remove(img)
    return px.reshape(h, w, 4)


def _save_cube_and_monkey(path):
    """A file with a cube, a monkey (with a material of its own), a camera and a sun lamp."""
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(-0.8, 0.0, 0.0))
    bpy.ops.mesh.primitive_monkey_add(size=1.0, location=(0.8, 0.0, 0.0))
    bpy.context.object.data.materials.append(bpy.data.materials.new("Skin"))
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    cam.location, cam.rotation_euler = (0.0, -5.0, 0.6), (math.radians(84), 0.0, 0.0)
    sun = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "SUN"))
    sun.rotation_euler = (math.radians(60), 0.0, math.radians(20))
    scene = bpy.context.scene
    for obj in (cam, sun):
        scene.collection.objects.link(obj)
    scene.camera = cam
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    return {
        o.name: np.array([v.co[:] for v in o.data.vertices])
        for o in scene.objects
        if o.type == "MESH"
    }


@bpy_needed
def test_cli_renders_a_non_blank_png_and_two_frames(tmp_path):
    proc = _run_cli(["--output", str(tmp_path / "snow.png"), *TINY], tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "frame 1 (1/1)" in proc.stdout
    px = _png(tmp_path / "snow.png")
    assert px.shape == (27, 48, 4)
    sky, ground = px[-3:, :, :3], px[:8, :, :3]  # Blender's rows run bottom to top
    assert ground.mean() > 0.3 and ground.std() > 0.01  # lit, textured snow
    assert (sky[:, :24, 2] > sky[:, :24, 0]).all()  # blue sky, away from the sun (to the right)
    proc = _run_cli(["--output", str(tmp_path / "f.png"), "--frames", "1-2", *TINY], tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "frame 2 (2/2)" in proc.stdout
    assert sorted(os.listdir(tmp_path)) == ["f_0001.png", "f_0002.png", "snow.png"]
    assert np.array_equal(_png(tmp_path / "f_0001.png"), _png(tmp_path / "f_0002.png"))


@bpy_needed
def test_cli_errors_in_a_real_process(tmp_path):
    proc = _run_cli(["--output", str(tmp_path / "x.png"), "--resolution", "ten"], tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1].startswith("render.py: error: argument")
    assert "Traceback" not in proc.stderr
    blend = tmp_path / "scene.blend"
    _save_cube_and_monkey(blend)
    proc = _run_cli(
        ["--blend", str(blend), "--objects", "Cube,Teapot", "--output", str(tmp_path / "x.png")],
        tmp_path,
    )
    assert proc.returncode == 1
    last = proc.stderr.strip().splitlines()[-1]
    assert "no object 'Teapot'" in last and "Suzanne" in last
    assert "Traceback" not in proc.stderr
    assert sorted(os.listdir(tmp_path)) == ["scene.blend"]


@bpy_needed
def test_scene_errors_name_the_problem(capsys, tmp_path, blank):
    blend = tmp_path / "scene.blend"
    out = str(tmp_path / "x.png")
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    status, lines = _error(capsys, ["render.py", "--objects", "Cube", "--output", out])
    assert status == 2 and "--objects needs a file" in lines[-1]
    _save_cube_and_monkey(blend)
    for args, words in (
        (["--objects", "Lamp"], "'Lamp' is a light, not a mesh"),
        (["--set", "mu=0.3"], "no snow material"),
    ):
        status, lines = _error(capsys, ["render.py", "--blend", str(blend), *args, "--output", out])
        assert status == 1 and len(lines) == 1 and words in lines[0], lines
    assert sorted(os.listdir(tmp_path)) == ["scene.blend"]


@bpy_needed
def test_an_unusable_object_is_one_line_not_a_traceback(tmp_path, capsys, blank):
    import bpy

    bpy.ops.mesh.primitive_cube_add()
    bpy.context.object.scale = (1.0, 1.0, 0.0)
    blend = tmp_path / "flat.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    out = str(tmp_path / "x.png")
    status, lines = _error(
        capsys, ["render.py", "--blend", str(blend), "--objects", "Cube", "--output", out]
    )
    assert status == 1 and len(lines) == 1 and "zero or invalid scale" in lines[0], lines
    assert not os.path.exists(out)


@bpy_needed
def test_blender_form_applies_snow_to_objects_of_the_open_file(tmp_path, blank):
    import bpy

    from snow_addon.blender import drivers, mesh, shader
    from snow_addon.core import surface

    blend = tmp_path / "scene.blend"
    before = _save_cube_and_monkey(blend)
    plain, out = tmp_path / "plain.png", tmp_path / "snow.png"
    blender = ["blender", "-b", str(blend), "-P", SCRIPT, "--"]
    # no --objects: the file as it is
    assert cli.main([*blender, "--output", str(plain), "--blend", str(blend), *TINY]) == 0
    bpy.ops.wm.open_mainfile(filepath=str(blend))  # what `blender -b scene.blend` does
    argv = [
        *blender,
        *f"--objects Cube,Suzanne --preset relative --set glint_intensity=0 --output {out}".split(),
        *TINY,
    ]
    assert cli.main(argv) == 0
    snow = bpy.data.materials[shader.MATERIAL_NAME]
    assert drivers.bound_sun(snow) == bpy.data.objects["Lamp"]
    for name in ("Cube", "Suzanne"):
        obj = bpy.data.objects[name]
        assert [s.material for s in obj.material_slots] == [snow]
        co = mesh.read_vertices(obj.data)
        assert np.array_equal(co, before[name].astype(np.float32))  # geometry untouched
        world, tris = mesh.world_geometry(obj)
        truth = surface.snow_attributes(world, tris)
        got = mesh.read_attribute(obj.data, "snow_mean_curvature")
        assert np.allclose(got, truth["snow_mean_curvature"], rtol=1e-5, atol=1e-6)
        assert mesh.read_attribute(obj.data, "snow_curvature").min() >= -1.0
    assert (mesh.read_attribute(bpy.data.objects["Cube"].data, "snow_mean_curvature") < 0).all()
    got = shader.get_params(snow)
    assert got["glint_intensity"] == 0.0  # --set comes after the preset
    assert got["relative_suppression"] == 1.0 and got["floor"] == 0.0  # presets/relative.toml
    a, b = _png(plain), _png(out)
    assert a.shape == b.shape == (27, 48, 4)
    changed = np.abs(a[..., :3] - b[..., :3]).max(axis=-1) > 0.02
    assert 0.02 < changed.mean() < 0.9  # the two objects changed, the background did not


@bpy_needed
def test_exposure_built_scenes_metered_files_their_own_unless_asked(tmp_path, blank):
    """A built scene: AgX, exposure metered on the snow (or --exposure); a file keeps its own
    view and exposure, and --meter meters it."""
    import bpy

    from snow_addon.blender import metering

    built = ["render.py", "--scene", "patch", "--surface-resolution", "8", *TINY]
    assert cli.main([*built, "--output", str(tmp_path / "a.png")]) == 0
    scene = bpy.context.scene
    assert scene.view_settings.view_transform == "AgX"
    assert scene.view_settings.exposure == pytest.approx(metering.meter(scene), abs=1e-4)
    assert cli.main([*built, "--exposure", "-0.5", "--output", str(tmp_path / "b.png")]) == 0
    assert bpy.context.scene.view_settings.exposure == -0.5
    blend = tmp_path / "scene.blend"
    _save_cube_and_monkey(blend)
    bpy.context.scene.view_settings.view_transform = "Standard"
    bpy.context.scene.view_settings.exposure = 0.7
    bpy.ops.wm.save_mainfile()
    own = ["render.py", "--blend", str(blend), "--objects", "Cube,Suzanne", *TINY]
    assert cli.main([*own, "--output", str(tmp_path / "c.png")]) == 0
    scene = bpy.context.scene
    assert scene.view_settings.view_transform == "Standard"
    assert scene.view_settings.exposure == pytest.approx(0.7)
    assert cli.main([*own, "--meter", "--output", str(tmp_path / "d.png")]) == 0
    scene = bpy.context.scene
    assert scene.view_settings.exposure != pytest.approx(0.7, abs=0.05)
    assert scene.view_settings.exposure == pytest.approx(metering.meter(scene), abs=1e-4)


# -- EXR ----------------------------------------------------------------------------------

_LINES_PER_CHUNK = {0: 1, 2: 1, 3: 16}  # NONE, ZIPS, ZIP
_PIXEL = {1: (2, np.float16), 2: (4, np.float32), 0: (4, np.uint32)}


def _exr_header(b, i):
    attrs = {}
    while b[i] != 0:
        j = b.index(b"\0", i)
        k = b.index(b"\0", j + 1)
        size = struct.unpack_from("<i", b, k + 1)[0]
        attrs[b[i:j].decode()] = b[k + 5 : k + 5 + size]
        i = k + 5 + size
    return attrs, i + 1


def _exr_channels(raw):
    out, p = [], 0
    while raw[p] != 0:
        q = raw.index(b"\0", p)
        out.append((raw[p:q].decode(), struct.unpack_from("<i", raw, q + 1)[0]))
        p = q + 17
    return out


def _unzip(data):
    """OpenEXR ZIP: zlib, then undo the byte predictor and the two-half interleave."""
    t = np.frombuffer(zlib.decompress(data), dtype=np.uint8).astype(np.int64)
    t[1:] -= 128
    t = np.cumsum(t) & 0xFF
    half = (t.size + 1) // 2
    out = np.empty(t.size, dtype=np.uint8)
    out[0::2], out[1::2] = t[:half], t[half:]
    return out.tobytes()


def read_exr(path) -> dict[str, np.ndarray]:
    """{channel: (h, w) float array} of a scanline OpenEXR, single- or multi-part, written by
    Blender (NONE/ZIPS/ZIP). An independent reader: Blender cannot hand a pass back to Python."""
    b = open(path, "rb").read()
    assert b[:4] == b"\x76\x2f\x31\x01", "not an OpenEXR file"
    multipart = bool(struct.unpack_from("<I", b, 4)[0] & 0x1000)
    headers, i = [], 8
    while True:
        attrs, i = _exr_header(b, i)
        headers.append(attrs)
        if not multipart or b[i] == 0:
            break
    i += multipart
    parts = []
    for attrs in headers:
        x0, y0, x1, y1 = struct.unpack("<4i", attrs["dataWindow"])
        lines = _LINES_PER_CHUNK[attrs["compression"][0]]
        n = (y1 - y0 + lines) // lines
        parts.append((attrs, (x0, y0, x1, y1), lines, struct.unpack_from(f"<{n}Q", b, i)))
        i += 8 * n
    planes = {}
    for attrs, (x0, y0, x1, y1), lines, offsets in parts:
        w, h = x1 - x0 + 1, y1 - y0 + 1
        channels = _exr_channels(attrs["channels"])
        part = {name: np.zeros((h, w), np.float32) for name, _ in channels}
        for offset in offsets:
            p = offset + 4 * multipart
            y, size = struct.unpack_from("<2i", b, p)
            data = b[p + 8 : p + 8 + size]
            rows = min(lines, y1 + 1 - y)
            if size < rows * w * sum(_PIXEL[t][0] for _, t in channels):
                data = _unzip(data)
            pos = 0
            for r in range(rows):
                for name, t in channels:
                    nbytes, dtype = _PIXEL[t]
                    part[name][y - y0 + r] = np.frombuffer(data, dtype, w, pos)
                    pos += nbytes * w
        planes.update(part)
    return planes


def _pass(planes, *names):
    name = next(n for n in names if f"ViewLayer.{n}.R" in planes)
    return np.stack([planes[f"ViewLayer.{name}.{c}"] for c in "RGB"], axis=-1)


@bpy_needed
def test_exr_holds_the_passes_the_glint_aov_and_the_bloom(tmp_path, blank):
    import bpy

    from snow_addon import presets
    from snow_addon.blender import compositor, shader

    out = tmp_path / "snow.exr"
    # bright sparkles at 64x36, above the bloom's threshold: 5 mm grains' facets flat to 1 deg
    dense = "--set grain_radius=0.005 --set glint_angle=1 --set glint_intensity=4"
    argv = f"render.py --output {out} --resolution 64x36 --samples 2 --surface-resolution 32 "
    assert cli.main((argv + f"{dense} --sun-elevation 25 --bloom gaussian").split()) == 0
    assert compositor.bloom_mode(bpy.context.scene) == "gaussian"
    got = shader.get_params(bpy.data.materials[shader.MATERIAL_NAME])
    for key, value in presets.load_preset("default")["shading"].items():  # the product look
        if key not in ("grain_radius", "glint_angle", "glint_intensity"):
            assert np.allclose(got[key], value, rtol=1e-6), key
    planes = read_exr(out)
    for name in ("Combined", "Normal", "snow_glint"):
        assert f"ViewLayer.{name}.R" in planes or f"ViewLayer.{name}.X" in planes, sorted(planes)
    # the default look's glints are lit (issue 15): no emission, the unlit AOV is black, and
    # the bloom's source is the glossy light where the snow's snow_glint_lit mask is 1
    assert _pass(planes, "snow_glint").max() == 0.0
    light = _pass(planes, "GlossDir", "Glossy Direct") * _pass(planes, "GlossCol", "Glossy Color")
    glint = light * planes["ViewLayer.snow_glint_lit.X"][..., None]
    assert glint.max() > 1.0 and 0.0 < (glint.max(axis=-1) > 1.0).mean() < 0.2
    combined = _pass(planes, "Combined")
    assert (combined >= glint - 1e-4).all()
    bloomed = np.stack([planes[f"Composite.Combined.{c}"] for c in "RGB"], axis=-1)
    added = bloomed - combined  # the compositor only adds light, and only near sparkles
    assert added.min() > -1e-4 and added.max() > 1.0
    assert (added.max(axis=-1) > 1e-3).mean() < 0.5
    assert [f for f in os.listdir(tmp_path)] == ["snow.exr"]

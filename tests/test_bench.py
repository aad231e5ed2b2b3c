"""The benchmark entry point stays runnable and prints clean JSON (no timing is asserted)."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_quick_bench_prints_json_with_ratios():
    proc = subprocess.run(
        [sys.executable, "-m", "scripts.bench", "--quick", "--only", "mesh,shader"],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    data = json.loads(proc.stdout)  # fails if Blender's render log leaked onto stdout
    assert data["mesh"]["128x128"]["bpy_mesh_build_s"] > 0
    cycles = data["shader"]["cycles"]  # both renders ran and were timed (values not asserted)
    assert cycles["snow_cpu_s"] > 0 and cycles["principled_cpu_s"] > 0 and cycles["ratio"] > 0


def test_quick_large_bench_reports_stages_and_memory():
    """bench_large's 64k row (issue 20): both operators ran in stages and every reported field
    is there (the values are not asserted)."""
    proc = subprocess.run(
        [sys.executable, "-m", "scripts.bench.large", "--quick"],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    row = json.loads(proc.stdout)["64k"]
    assert row["finite"] and row["vertices"] == 256 * 256 and row["group_build_s"] > 0.0
    for phase in ("apply_meyer", "recompute_quadric"):
        fields = row[phase]
        assert fields["progress_updates"] > 10  # chunked work, not one stage per operator
        for key in ("cpu_seconds", "longest_stage_s", "longest_stage_at", "peak_at"):
            assert key in fields
        assert 0.0 <= fields["peak_at"] <= 1.0 and fields["bytes_per_vertex"] >= 0


def test_cover_bench_row_reports_the_stages_and_the_cold_build():
    """The 1M-face cover row at 100 x 100 (issue 20): the operator ran in stages, timed with
    the node group appended, and the cold build is reported beside it."""
    proc = subprocess.run(
        [sys.executable, "-m", "scripts.bench.cover_million_worker", json.dumps({"grid": 100})],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=ROOT,
    )
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    assert proc.returncode == 0 and lines, proc.stderr[-2000:]
    row = json.loads(lines[-1][len("RESULT ") :])
    assert row["faces"] == 100 * 100 and row["group_build_s"] > 0.0
    assert row["operator"]["progress_updates"] > 5 and row["operator"]["longest_stage_s"] >= 0.0


def test_callgrind_parser_reads_totals_and_compressed_callee_names():
    """scripts/bench/shader_cost's parser against a hand-written callgrind file: a callee named
    once as "(id) name" and later as "(id)" sums its calls; the totals line is the total."""
    from scripts.bench.shader_cost import parse_callgrind

    text = "\n".join(
        [
            "version: 1",
            "events: Ir",
            "fn=(1) main",
            "0 10",
            "cfn=(2) ccl::svm_math(ccl::NodeMathType, float, float, float)",
            "calls=3 0",
            "0 30",
            "cfn=(3) other",
            "calls=1 0",
            "0 4",
            "fn=(2)",
            "0 30",
            "fn=(1)",
            "cfn=(2)",
            "calls=2 0",
            "0 5",
            "totals: 79",
        ]
    )
    total, calls = parse_callgrind(text)
    assert total == 79
    assert calls == {"ccl::svm_math(ccl::NodeMathType, float, float, float)": 5, "other": 1}
    with pytest.raises(ValueError):
        parse_callgrind("events: Ir\nfn=(1) main\n0 1\n")


def _surgery_scene(blank):
    """A 1 m snow grid with curvature and relative height that vary, under a rotated, unevenly
    scaled parent, in a low sun, seen from 1.2 m: relief, glints and the thesis terms all show."""
    from render_helpers import camera, flat_grid

    from snow_addon.blender import mesh, shader

    scene = bpy.context.scene
    n = 24
    obj = flat_grid(scene, n=n, size=1.0)
    rng = np.random.default_rng(7)
    mesh.write_attributes(
        obj.data,
        {
            "snow_curvature": rng.uniform(-2.0, 2.0, n * n),
            "snow_relative_height": rng.uniform(-1.0, 1.0, n * n),
        },
    )
    parent = bpy.data.objects.new("Parent", None)
    scene.collection.objects.link(parent)
    parent.scale, parent.rotation_euler = (1.6, 0.7, 1.0), (0.0, 0.0, 0.4)
    obj.parent = parent
    mat = shader.ensure_material()
    obj.data.materials.append(mat)
    shader.set_params(mat, {"relief_scale": 2.0, "local_height": 0.3})
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.rotation_euler = (math.radians(70.0), 0.0, math.radians(180.0))
    scene.collection.objects.link(sun)
    direction = sun.matrix_world.to_3x3().col[2].normalized()
    shader.group_node(mat).inputs["Sun Direction"].default_value = tuple(direction)
    camera(scene, (0.0, -0.8, 0.6), distance=1.2)
    bpy.context.view_layer.update()
    return scene, obj, mat


def _twin(variant, scene, obj, mat):
    """The same scene set up, without surgery, to shade as ``variant`` should (the lit glints'
    twin is their switch, Glint Intensity 0)."""
    from scripts.bench import shader_cost_worker as worker
    from snow_addon.blender import shader

    if variant == "no_relief":  # a relief too fine to draw: faded out, skipped by Cycles
        shader.set_params(mat, {"relief_scale": 1e4})
    elif variant == "no_lit_glints":
        shader.set_params(mat, worker.SWITCHES["lit_glints_off"][1])
    elif variant == "no_thesis_terms":
        for name in ("snow_curvature", "snow_relative_height"):
            obj.data.attributes.remove(obj.data.attributes[name])


@pytest.mark.parametrize(
    "variant", ["no_relief", "no_lit_glints", "no_thesis_terms", "per_object_constants"]
)
def test_each_cost_surgery_shades_like_its_twin(blank, variant):
    """scripts/bench/shader_cost prices a part as snow minus snow without it, by graph surgery:
    each surgery renders as the material does with that part off by its own controls (or, for
    the per-object constants, as the material itself), and the part did show in the scene."""
    from render_helpers import render

    from scripts.bench import shader_cost_worker as worker

    scene, obj, mat = _surgery_scene(blank)
    size = (48, 36)
    whole = render(scene, size=size, samples=2)[..., :3]
    _twin(variant, scene, obj, mat)
    twin = render(scene, size=size, samples=2)[..., :3]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene_after, obj_after, _mat = _surgery_scene(blank)
    worker.apply_variant(obj_after, variant)
    cut = render(scene_after, size=size, samples=2)[..., :3]
    assert np.isfinite(cut).all() and cut.mean() > 0.05
    differing = np.mean(np.abs(cut - twin).max(axis=-1) > 1e-4)
    assert differing <= 0.01, f"{variant}: {differing:.1%} of the pixels differ from the twin"
    if variant != "per_object_constants":
        shown = np.mean(np.abs(whole - twin).max(axis=-1) > 1e-3)
        assert shown > 0.05, f"{variant}: the part changed only {shown:.1%} of the pixels"


def _surgery_of(part):
    from scripts.bench import shader_cost_worker as worker

    return next(v for v, (priced, _) in worker.SURGERY.items() if priced == part)


@pytest.mark.parametrize("switch", ["relief_off"])  # lit_glints_off: the twin test above
def test_each_switch_shades_like_the_surgery_of_its_part(blank, switch):
    """A user's own control turns its part off whole: Relief Strength 0 takes the relief's
    normal and its roughness variation, exactly as the bench's surgery of that part does (so
    Cycles can fold the part away: test below)."""
    from render_helpers import render

    from scripts.bench import shader_cost_worker as worker

    size = (48, 36)
    renders = {}
    for variant in ("snow", switch, _surgery_of(worker.SWITCHES[switch][0])):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        scene, obj, _mat = _surgery_scene(blank)
        worker.apply_variant(obj, variant)
        renders[variant] = render(scene, size=size, samples=2)[..., :3]
    whole, off, cut = renders.values()
    assert np.isfinite(off).all() and off.mean() > 0.05
    differing = np.mean(np.abs(off - cut).max(axis=-1) > 1e-4)
    assert differing <= 0.01, f"{switch}: {differing:.1%} of the pixels differ from the surgery"
    shown = np.mean(np.abs(whole - off).max(axis=-1) > 1e-3)
    assert shown > 0.05, f"{switch}: the part changed only {shown:.1%} of the pixels"


@pytest.mark.skipif(
    shutil.which("valgrind") is None or not os.environ.get("SNOW_TEST_VALGRIND"),
    reason="instruction counts: valgrind and SNOW_TEST_VALGRIND=1 (about 5 min)",
)
def test_each_switch_saves_what_its_part_costs():
    """Switched off by its control, a part costs Cycles nothing: the instructions of the
    default bench scene with each switch equal those with its part cut out of the graph."""
    from concurrent.futures import ThreadPoolExecutor

    from scripts.bench import shader_cost
    from scripts.bench import shader_cost_worker as worker

    pairs = {s: _surgery_of(part) for s, (part, _values) in worker.SWITCHES.items()}
    variants = ["snow", *pairs, *pairs.values()]
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        counted = pool.map(lambda v: shader_cost._count("default", v, (64, 36), 1), variants)
        rows = dict(zip(variants, counted, strict=True))
    assert not [r for r in rows.values() if "error" in r], rows
    ir = {v: r["instructions"] for v, r in rows.items()}
    for switch, surgery in pairs.items():
        assert ir["snow"] - ir[surgery] > 0.1 * ir["snow"], surgery  # a real share of the cost
        assert abs(ir[switch] - ir[surgery]) <= 0.002 * ir["snow"], (switch, ir)

"""The worker of scripts/bench/large.py: one side x side grid through Apply Snow (Meyer) and
Recompute (quadric) in this fresh process, so the memory peaks are its own.

    python -m scripts.bench.large_worker SIDE      (prints "RESULT {json}", then exits at once)

Peak resident memory is VmHWM of /proc/self/status, reset per phase through
/proc/self/clear_refs; the progress updates are timestamped by standing in for
operators.progress.
"""

from __future__ import annotations

import json
import os
import sys
import time

import bpy
import numpy as np

import snow_addon
from scripts.common import cold_group_build
from snow_addon import operators, properties
from snow_addon.blender import mesh
from snow_addon.core import names, terrain

updates: list[tuple[float, float]] = []  # (perf_counter, share done) of the current phase
peaks: list[float] = []  # the peak resident memory (MB) since the update before, at each update


def status() -> dict[str, float]:
    """VmHWM (peak) and VmRSS (now) of this process, MB."""
    out = {}
    with open("/proc/self/status") as f:
        for line in f:
            key, _, value = line.partition(":")
            if key in ("VmHWM", "VmRSS"):
                out[key] = int(value.split()[0]) / 1024.0  # kB -> MB
    return out


def reset_peak() -> None:
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
    except OSError:  # not permitted: the peak then counts from the process start
        return


def record(share: float) -> None:
    updates.append((time.perf_counter(), share))
    peaks.append(status()["VmHWM"])
    reset_peak()


class Recorder:
    """Stands in for operators.progress: timestamps every update."""

    def __init__(self, context, total):
        self.total = total

    def __enter__(self):
        return lambda value: record(value / self.total)

    def __exit__(self, *exc):
        return False


def phase(name: str, action, out: dict):
    """Run ``action()``, recording its seconds, memory and longest stage in ``out[name]``."""
    updates.clear()
    peaks.clear()
    before = status()["VmRSS"]
    reset_peak()
    start, cpu = time.perf_counter(), time.process_time()
    result = action()
    end = time.perf_counter()
    stamps = [start] + [t for t, _ in updates] + [end]
    shares = [0.0] + [share for _, share in updates] + [1.0]
    gap = int(np.argmax(np.diff(stamps)))
    stage_peaks = [*peaks, status()["VmHWM"]]  # per stage: the peak since the update before
    worst = int(np.argmax(stage_peaks))
    out[name] = {
        "seconds": round(end - start, 2),
        "rss_before_mb": round(before),
        "peak_mb": round(max([status()["VmHWM"], *peaks])),
        "extra_peak_mb": round(max([status()["VmHWM"], *peaks]) - before),
        # up to the last progress update: the snow maths and the mesh reads, not the writes
        "compute_extra_peak_mb": round(max(peaks, default=before) - before),
        "progress_updates": len(updates),
        "longest_stage_s": round(float(np.diff(stamps).max(initial=0.0)), 2),
        "longest_stage_at": round(float(shares[gap]), 3),
        # the share done when the stage holding the memory peak began
        "peak_at": round(float(shares[worst]), 3),
        "cpu_seconds": round(time.process_time() - cpu, 2),
    }
    return result


def measure(side: int) -> dict:
    """One row: build the grid, Apply Snow (Meyer), Recompute (quadric)."""
    out = {"vertices": side * side, "triangles": 2 * (side - 1) ** 2}
    bpy.ops.wm.read_factory_settings(use_empty=True)
    snow_addon.register()
    operators.progress = Recorder
    scene = bpy.context.scene
    start = time.perf_counter()
    vertices, triangles = terrain.height_field(side, 8.0, 0.3, 4, 0)
    out["arrays_s"] = round(time.perf_counter() - start, 2)
    start = time.perf_counter()
    me = mesh.new_mesh("Large", vertices, triangles)
    obj = bpy.data.objects.new("Large", me)
    scene.collection.objects.link(obj)
    out["bpy_mesh_build_s"] = round(time.perf_counter() - start, 2)
    del vertices, triangles
    bpy.context.view_layer.update()
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    out["group_build_s"] = cold_group_build()  # Apply appends it: a first use adds this
    assert phase("apply_meyer", bpy.ops.snow.apply, out) == {"FINISHED"}
    with properties.updates_suspended():  # not the update callback: the operator, timed
        obj.snow_illumination.surface.curvature_method = "quadric"
    assert phase("recompute_quadric", bpy.ops.snow.recompute, out) == {"FINISHED"}
    kh = mesh.read_attribute(me, names.ATTR_MEAN_CURVATURE)
    out["finite"] = bool(np.isfinite(kh).all())
    for name in ("apply_meyer", "recompute_quadric"):
        for key in ("extra_peak_mb", "compute_extra_peak_mb"):
            per_vertex = key.replace("extra_peak_mb", "bytes_per_vertex")
            out[name][per_vertex] = round(out[name][key] * 2**20 / out["vertices"])
    return out


if __name__ == "__main__":
    print("RESULT " + json.dumps(measure(int(sys.argv[1]))), flush=True)
    sys.stdout.flush()
    os._exit(0)  # bpy 4.2 crashes at exit after the add-on's property callbacks were registered

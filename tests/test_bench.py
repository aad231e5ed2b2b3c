"""The benchmark entry point stays runnable and prints clean JSON (no timing is asserted)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

pytest.importorskip("bpy")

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

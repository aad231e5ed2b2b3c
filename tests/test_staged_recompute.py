"""A curvature setting changed in the sidebar on a mesh too large to follow live marks it
pending and waits for the Recompute Curvature button, which runs in steps (progress, "Esc to
cancel"). Issue 20 started that operator by itself once the slider rested; issue 33 asks that
no long operation start from a slider, so the button does it."""

from __future__ import annotations

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from snow_addon import properties  # noqa: E402
from snow_addon.blender import mesh  # noqa: E402
from snow_addon.core import curvature, names  # noqa: E402


@pytest.fixture
def large(addon, monkeypatch):
    """A 12 x 12 snow surface counted as large (the live limit lowered to 100 vertices)."""
    monkeypatch.setattr(properties, "LIVE_VERTEX_LIMIT", 100)
    assert bpy.ops.snow.add_surface(resolution=12) == {"FINISHED"}
    return bpy.context.active_object


def test_a_curvature_change_on_a_large_mesh_waits_for_the_button(large):
    before = mesh.read_attribute(large.data, names.ATTR_MEAN_CURVATURE)
    large.snow_illumination.surface.curvature_method = "quadric"
    assert large.snow_illumination.pending == "CURVATURE"  # at once: nothing computed yet
    assert np.array_equal(mesh.read_attribute(large.data, names.ATTR_MEAN_CURVATURE), before)
    large.snow_illumination.surface.percentile = 90.0  # a dragged slider: still nothing
    assert np.array_equal(mesh.read_attribute(large.data, names.ATTR_MEAN_CURVATURE), before)
    assert bpy.ops.snow.recompute("INVOKE_DEFAULT") == {"FINISHED"}  # the button
    assert large.snow_illumination.pending == "NONE"
    world, tris = mesh.world_geometry(large)
    want = curvature.mean_curvature(world, tris, method="quadric", neighbours=9)
    got = mesh.read_attribute(large.data, names.ATTR_MEAN_CURVATURE)
    assert np.allclose(got, want, atol=1e-4) and not np.allclose(got, before, atol=1e-2)

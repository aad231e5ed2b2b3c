"""Shared fixtures: a clean Blender file per bpy test; bpy tests skip where bpy is missing."""

from __future__ import annotations

import os
import sys
import tempfile

import pytest

import snow_addon  # needs no bpy

try:
    import bpy
except ImportError:  # core tests run without Blender
    bpy = None


def pytest_configure(config):
    """Node groups the tests build are cached in a folder of this run only (also for the
    Blender subprocesses, which inherit it), never in the user's cache."""
    if "SNOW_GROUP_CACHE" not in os.environ:
        os.environ["SNOW_GROUP_CACHE"] = tempfile.mkdtemp(prefix="snow_group_cache_")


@pytest.fixture
def blank():
    """An empty Blender file (factory settings), reset again after the test."""
    if bpy is None:
        pytest.skip("bpy is not installed")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    yield bpy.context.scene
    bpy.ops.wm.read_factory_settings(use_empty=True)


@pytest.fixture
def addon(blank):
    """``blank`` with the add-on registered (unregistered again after the test)."""
    snow_addon.register()
    yield blank
    snow_addon.unregister()


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """Exit at once with pytest's status where bpy crashes at interpreter exit.

    bpy 4.2 segfaults when Python shuts down after any class with Python property callbacks
    (update/get/set/poll, as the add-on's) was registered, even once unregistered: the tests
    pass and the process still returns 139 (measured; 4.5, 5.0 and 5.3 exit cleanly; see
    Blender issue #148959, fixed for 5.0).
    """
    if bpy is not None and bpy.app.version < (5, 0, 0):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(int(getattr(config, "_snow_exitstatus", 0)))


def pytest_sessionfinish(session, exitstatus):
    session.config._snow_exitstatus = exitstatus

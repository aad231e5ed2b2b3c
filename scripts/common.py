"""What the scripts share: the repository root on ``sys.path`` (importing this module puts it
there, so ``snow_addon`` imports from this checkout) and Blender's render log kept off stdout.

A script run as a file has its own folder on ``sys.path`` (``blender -P`` adds none: render.py
adds it), so ``import common`` is the one line of path set-up it needs.
"""

from __future__ import annotations

import contextlib
import os
import sys

SCRIPTS = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(SCRIPTS)
for _path in (SCRIPTS, ROOT):
    if _path not in sys.path:
        sys.path.insert(0, _path)


@contextlib.contextmanager
def renders_to_stderr():
    """Send Blender's render log (written to file descriptor 1 by C code) to stderr, so that a
    script's stdout carries only its JSON."""
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(2, 1)
    try:
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def cold_group_build() -> float:
    """Build the snow node group into an empty cache folder of this process and remove it from
    the file again, so the operator timed next appends it as on any machine that has used the
    add-on once (blender.group_cache); returns the cold build's seconds (the first use ever)."""
    import tempfile
    import time

    import bpy

    from snow_addon.blender import shader

    os.environ["SNOW_GROUP_CACHE"] = tempfile.mkdtemp(prefix="snow_bench_cache_")
    start = time.perf_counter()
    group = shader.ensure_group()
    seconds = time.perf_counter() - start
    bpy.data.node_groups.remove(group)
    return round(seconds, 3)

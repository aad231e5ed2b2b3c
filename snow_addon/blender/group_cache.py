"""A built node group kept in a .blend between Blender sessions, so that only the first Apply
on a machine pays for the build (~500 nodes and ~800 links through ``nodes.new`` and
``links.new``, whose cost grows with the tree: 1.4-2 s) and every later file appends it in
milliseconds.

One file per build: its name carries the shader revision, the Blender version and build hash
and a hash of this add-on's Python sources, so a file is only ever read by the code and the
Blender that wrote it (no versioning on load, no stale graph after an update). The cache is a
speed-up and nothing else: a missing, unreadable or foreign file, or a folder that cannot be
written, means a normal build. ``SNOW_GROUP_CACHE`` names another folder, or ``off``.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
from pathlib import Path

import bpy

from ..core.names import REV_KEY
from ..presets import extension_package

_PACKAGE_DIR = Path(__file__).resolve().parent.parent
_source_hash: str | None = None


def folder() -> Path | None:
    """The cache folder (None: cache off): ``$SNOW_GROUP_CACHE``, else the extension's user
    folder ``cache/``, else ``<temp>/snow_illumination`` when not run as an extension."""
    chosen = os.environ.get("SNOW_GROUP_CACHE")
    if chosen is not None:
        return None if chosen.lower() in ("", "0", "off") else Path(chosen)
    extension = extension_package(__package__ or "")
    if extension is not None:
        return Path(bpy.utils.extension_path_user(extension, path="cache", create=False))
    return Path(tempfile.gettempdir()) / "snow_illumination"


def _sources() -> str:
    """SHA-256 (16 hex digits) of the add-on's Python files, read once per session."""
    global _source_hash
    if _source_hash is None:
        digest = hashlib.sha256()
        for path in sorted(_PACKAGE_DIR.rglob("*.py")):
            digest.update(path.relative_to(_PACKAGE_DIR).as_posix().encode())
            digest.update(path.read_bytes())
        _source_hash = digest.hexdigest()[:16]
    return _source_hash


def path(rev: int) -> Path | None:
    """The file that holds revision ``rev`` built by this code on this Blender (None: off)."""
    base = folder()
    if base is None:
        return None
    return base / f"{_blender_prefix()}r{rev}_{_sources()}.blend"


def _blender_prefix() -> str:
    """The start of the cache files' names written by this Blender build."""
    build = bpy.app.build_hash.decode(errors="replace") if bpy.app.build_hash else "none"
    version = "_".join(str(v) for v in bpy.app.version)
    return f"group_b{version}_{build}_"


def load(name: str, rev: int) -> bpy.types.ShaderNodeTree | None:
    """Append the cached group ``name`` of revision ``rev`` as a new local group (None: no
    usable file; a file that fails to load or holds something else is removed)."""
    file = path(rev)
    if file is None or not file.is_file():
        return None
    before = set(bpy.data.node_groups)
    try:
        with bpy.data.libraries.load(str(file), link=False) as (source, target):
            target.node_groups = [name] if name in source.node_groups else []
    except (OSError, RuntimeError):
        _forget(file)
        return None
    added = [g for g in bpy.data.node_groups if g not in before]
    group = added[0] if len(added) == 1 else None
    if group is None or group.bl_idname != "ShaderNodeTree" or group.get(REV_KEY) != rev:
        for extra in added:
            bpy.data.node_groups.remove(extra)
        _forget(file)
        return None
    group.use_fake_user = False
    _drop_library(file)
    return group


def store(group: bpy.types.ShaderNodeTree, rev: int) -> None:
    """Write ``group`` (built at revision ``rev``) as the cache file, atomically: concurrent
    Blender processes (a farm, a test run) each write a whole file or none."""
    file = path(rev)
    if file is None or file.is_file():
        return
    try:
        file.parent.mkdir(parents=True, exist_ok=True)
        handle, scratch = tempfile.mkstemp(suffix=".blend", dir=file.parent)
        os.close(handle)
        try:
            bpy.data.libraries.write(scratch, {group}, fake_user=True, compress=False)
            os.replace(scratch, file)
        finally:
            if os.path.exists(scratch):
                os.remove(scratch)
    except (OSError, RuntimeError):
        return  # a read-only or full disk: the next Apply builds again
    _prune(file)


def _prune(kept: Path) -> None:
    """Remove the files this Blender build wrote for other revisions or add-on sources (an
    update superseded them), so the folder holds one file per Blender build; files of other
    Blender builds sharing the folder are theirs and stay."""
    for stale in kept.parent.glob(f"{_blender_prefix()}r*.blend"):
        if stale != kept:
            _forget(stale)


def _drop_library(file: Path) -> None:
    """Remove the Library data-block the append leaves behind (nothing is linked from it), so
    the user's file names no cache file."""
    for library in list(bpy.data.libraries):
        same = os.path.realpath(bpy.path.abspath(library.filepath)) == os.path.realpath(file)
        linked = any(g.library == library for g in bpy.data.node_groups)
        if same and not linked:
            bpy.data.libraries.remove(library)


def _forget(file: Path) -> None:
    """Remove a cache file; one already gone or not removable is left (a cache, not data)."""
    with contextlib.suppress(OSError):
        file.unlink()

"""The node group's cache (blender.group_cache): a later file appends the group the first build
wrote, the same graph and the same pixels; a bad, foreign or unwritable cache means a build."""

from __future__ import annotations

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from render_helpers import camera, flat_grid, render  # noqa: E402
from stages import run_stages  # noqa: E402

from snow_addon.blender import group_cache, scene, shader  # noqa: E402


@pytest.fixture
def cache(blank, tmp_path, monkeypatch):
    """A fresh cache folder for one test."""
    monkeypatch.setenv("SNOW_GROUP_CACHE", str(tmp_path))
    return tmp_path


def _fresh_file():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    return bpy.context.scene


def _lit_render(sc) -> np.ndarray:
    """A lit snow probe under a sun: the beauty the material renders (Cycles, 24 x 24)."""
    obj = flat_grid(sc, n=8)
    obj.data.materials.append(shader.ensure_material())
    scene.ensure_sun(sc, elevation_deg=40.0, strength=3.0)
    camera(sc, (0.0, -0.5, 1.0), ortho_scale=2.0)
    return render(sc, size=(24, 24), samples=2)


def test_a_later_file_appends_the_cached_group_same_graph_same_pixels(cache):
    shares, built = run_stages(shader.ensure_group_steps())
    assert shares[-1] == 1.0 and len(shares) >= 5  # built: the cache was empty
    fingerprint = shader.graph_fingerprint(built)
    file = group_cache.path(shader.SHADER_REV)
    assert file.is_file() and file.parent == cache
    before = _lit_render(bpy.context.scene)

    _fresh_file()
    shares, loaded = run_stages(shader.ensure_group_steps())
    assert shares == []  # nothing built: appended
    assert loaded.name == shader.GROUP_NAME and loaded[shader.REV_KEY] == shader.SHADER_REV
    assert shader.graph_fingerprint(loaded) == fingerprint
    assert not loaded.use_fake_user and len(bpy.data.libraries) == 0  # no trace of the cache
    after = _lit_render(bpy.context.scene)
    assert before.max() > 0.05  # a lit image, not black
    np.testing.assert_array_equal(after, before)


def test_a_corrupt_or_foreign_cache_file_is_replaced_by_a_build(cache):
    file = group_cache.path(shader.SHADER_REV)
    file.write_bytes(b"BLENDER-v402 not a blend file")
    shares, group = run_stages(shader.ensure_group_steps())
    assert shares[-1] == 1.0  # built
    assert file.is_file() and file.read_bytes()[:7] == b"BLENDER"  # a real one now
    assert len(bpy.data.node_groups) == 1

    # a file under this revision's name that holds an older revision's group
    group[shader.REV_KEY] = shader.SHADER_REV - 1
    file.unlink()
    bpy.data.libraries.write(str(file), {group}, fake_user=True)
    _fresh_file()
    shares, group = run_stages(shader.ensure_group_steps())
    assert shares[-1] == 1.0 and group[shader.REV_KEY] == shader.SHADER_REV
    assert [g.name for g in bpy.data.node_groups] == [shader.GROUP_NAME]


def test_an_unwritable_cache_or_cache_off_builds_and_writes_nothing(blank, tmp_path, monkeypatch):
    blocker = tmp_path / "a file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("SNOW_GROUP_CACHE", str(blocker / "cache"))
    group = shader.ensure_group()
    assert group[shader.REV_KEY] == shader.SHADER_REV
    monkeypatch.setenv("SNOW_GROUP_CACHE", "off")
    assert group_cache.path(shader.SHADER_REV) is None
    _fresh_file()
    shares, _group = run_stages(shader.ensure_group_steps())
    assert shares[-1] == 1.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a file"]


def test_each_revision_and_blender_has_its_own_file(cache):
    here = group_cache.path(shader.SHADER_REV)
    assert group_cache.path(shader.SHADER_REV + 1) != here
    assert "_".join(str(v) for v in bpy.app.version) in here.name


def test_a_new_file_replaces_this_blenders_stale_ones_and_keeps_other_blenders(cache):
    here = group_cache.path(shader.SHADER_REV)
    superseded = [  # an add-on update or an older revision, written by this Blender build
        here.with_name(here.name.replace(f"r{shader.SHADER_REV}_", f"r{shader.SHADER_REV - 1}_")),
        here.with_name(here.name[: -len("0123456789abcdef.blend")] + "0123456789abcdef.blend"),
    ]
    other_blender = cache / "group_b9_9_9_cafe_r1_0123456789abcdef.blend"
    unrelated = cache / "notes.txt"
    for file in (*superseded, other_blender, unrelated):
        file.write_bytes(b"old")
    assert len(set(superseded)) == 2 and here not in superseded
    shader.ensure_group()
    assert sorted(p.name for p in cache.iterdir()) == sorted(
        [here.name, other_blender.name, unrelated.name]
    )

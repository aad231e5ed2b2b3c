"""Press a curve object's track into a snow mesh and recompute its snow attributes."""

from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np

from ..core import curvature, surface, tracks
from . import mesh

#: vertices whose world normal leans more than this from +Z are walls, not the snow's top
#: (a cover's sides are never pressed)
MIN_UP = 0.3


def curve_polylines(curve: bpy.types.Object) -> list[np.ndarray]:
    """The evaluated curve (its splines at their render resolution, modifiers applied) as
    world-space (k, 3) polylines, one per spline. ValueError names the object if it has none."""
    if curve.type != "CURVE":
        raise ValueError(f"'{curve.name}' is a {curve.type.lower()}, not a curve: pick a curve")
    evaluated = curve.evaluated_get(bpy.context.evaluated_depsgraph_get())
    shown = evaluated.to_mesh()
    try:
        n = len(shown.vertices)
        co = np.empty(n * 3, dtype=np.float32)
        shown.vertices.foreach_get("co", co)
        edges = np.empty(len(shown.edges) * 2, dtype=np.int32)
        shown.edges.foreach_get("vertices", edges)
    finally:
        evaluated.to_mesh_clear()
    m = np.array(curve.matrix_world, dtype=np.float64)
    points = co.reshape(-1, 3).astype(np.float64) @ m[:3, :3].T + m[:3, 3]
    lines = [points[run] for run in tracks.chain_edges(edges.reshape(-1, 2))]
    if not lines:
        raise ValueError(
            f"'{curve.name}' has no points to follow (a curve with a bevel or extrusion is a "
            "surface: remove its Geometry > Bevel / Extrude, the track follows the line)"
        )
    return lines


@dataclass(frozen=True)
class Pressed:
    """One Press Tracks as a snow surface records it, to press it again after a rebuild: the
    curves (None for one removed since), their names when pressed, and the track."""

    curves: tuple
    names: tuple[str, ...]
    track: tracks.TrackSettings = tracks.PRESETS["ski"]


def _pressed_world(target, world, triangles, lines, track, label: str) -> np.ndarray:
    """World vertices after pressing ``track`` along the world-space ``lines`` (scene units)
    into the up-facing ones. ValueError names ``label`` (the curves) and the target."""
    unit = mesh.metres_per_unit(target.users_scene[0] if target.users_scene else None)
    normals = curvature.vertex_normals(world, triangles)
    try:
        pressed = tracks.press(
            world * unit, [p * unit for p in lines], track, mask=normals[:, 2] > MIN_UP
        )
    except ValueError as exc:
        raise ValueError(f"{label} on '{target.name}': {exc}") from None
    return pressed / unit


def _to_local(target, world: np.ndarray) -> np.ndarray:
    m = np.array(target.matrix_world, dtype=np.float64)
    return (world - m[:3, 3]) @ np.linalg.inv(m[:3, :3]).T


def press_tracks(
    target: bpy.types.Object,
    curves: list[bpy.types.Object],
    track: tracks.TrackSettings = tracks.PRESETS["ski"],
    settings: surface.CurvatureSettings = surface.DEFAULT_CURVATURE,
    seed: int = 0,
) -> int:
    """Press the track of every curve of ``curves`` into the mesh ``target`` (vertically in the
    world, metres of the scene's unit scale), then recompute its snow attributes (blender.mesh).
    Returns how many vertices moved. Everything is computed before anything is written: a
    ValueError (naming the object) leaves the mesh unchanged."""
    if target.type != "MESH":
        raise ValueError(f"'{target.name}' is not a mesh: press tracks into a snow surface")
    if not curves:
        raise ValueError(f"no curve to press into '{target.name}': select a curve")
    # evaluating the curves updates the depsgraph: the matrices are current after it
    lines = [p for curve in curves for p in curve_polylines(curve)]
    me = target.data
    local = mesh.read_vertices(me)
    if not len(local):
        raise ValueError(f"'{target.name}' has no vertices")
    world, triangles = mesh.to_world(target, local, mesh.read_triangles(me))
    label = ", ".join(f"'{c.name}'" for c in curves)
    pressed = _pressed_world(target, world, triangles, lines, track, label)
    new_local = _to_local(target, pressed)
    moved = int(np.count_nonzero(np.any(np.abs(pressed - world) > 0, axis=1)))
    me.vertices.foreach_set("co", new_local.astype(np.float32).ravel())
    me.update()
    try:
        mesh.compute_snow_attributes(target, settings, seed)
    except ValueError:
        me.vertices.foreach_set("co", local.astype(np.float32).ravel())
        me.update()
        raise
    return moved


def is_gone(curve: bpy.types.Object | None) -> bool:
    """Whether a recorded track curve was deleted: removed from the file, or in no scene (the
    viewport's Delete unlinks an object that a record still holds)."""
    return curve is None or not curve.users_scene


def press_again(
    target: bpy.types.Object,
    local: np.ndarray,
    triangles: np.ndarray,
    pressed: list[Pressed],
) -> tuple[np.ndarray, list[str]]:
    """``local`` (object-space vertices of ``target``, e.g. a rebuilt surface's, not yet
    written) with the tracks of ``pressed`` pressed in again, in order, each along its curves
    where they are now, as Press Tracks did. Returns (vertices, notes): a deleted curve, or one
    that can no longer be pressed, is left out and named in the notes; nothing raises."""
    notes: list[str] = []
    runs = []
    for press in pressed:
        lines, kept = [], []
        for curve, name in zip(press.curves, press.names, strict=True):
            if is_gone(curve):
                notes.append(f"track curve '{name}' was deleted: its track is left out")
                continue
            try:
                lines += curve_polylines(curve)
            except ValueError as exc:
                notes.append(f"track left out: {exc}")
                continue
            kept.append(curve)
        if lines:
            runs.append((lines, press.track, ", ".join(f"'{c.name}'" for c in kept)))
    if not runs or not len(local):
        return local, notes
    world, triangles = mesh.to_world(target, np.asarray(local, dtype=np.float64), triangles)
    for lines, track, label in runs:
        try:
            world = _pressed_world(target, world, triangles, lines, track, label)
        except ValueError as exc:
            notes.append(f"track left out: {exc}")
    return _to_local(target, world), notes

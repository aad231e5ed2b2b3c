"""Meter a scene's exposure on its snow (core.exposure's rule), from a small test render."""

from __future__ import annotations

import contextlib

import bpy
import numpy as np

from ..core import exposure
from . import scene as snow_scene
from .materials import is_snow_material

#: the metering render: at most this many pixels across, this many samples per pixel
METER_WIDTH = 160
METER_SAMPLES = 4


def is_snow(obj: bpy.types.Object) -> bool:
    """Whether ``obj`` shows snow: a mesh with a snow material in a slot."""
    return obj.type == "MESH" and any(is_snow_material(s.material) for s in obj.material_slots)


@contextlib.contextmanager
def _metering_setup(scene: bpy.types.Scene):
    """The scene set up for a metering render, and set back after: a transparent film (the
    sky drops out), every visible object that is not snow held out (its pixels drop out; its
    shadow stays), linear float output, a small image, few samples."""
    render, image = scene.render, scene.render.image_settings
    kept = {
        "film": render.film_transparent,
        "compositing": render.use_compositing,
        "percent": render.resolution_percentage,
        "media": getattr(image, "media_type", None),
        "format": image.file_format,
        "depth": image.color_depth,
        "mode": image.color_mode,
        "holdout": {o.name: o.is_holdout for o in scene.objects if o.type == "MESH"},
    }
    cycles = render.engine == "CYCLES"
    kept["samples"] = scene.cycles.samples if cycles else scene.eevee.taa_render_samples
    try:
        render.film_transparent, render.use_compositing = True, False  # no bloom in the meter
        render.resolution_percentage = max(1, min(100, 100 * METER_WIDTH // render.resolution_x))
        if kept["media"] is not None:
            image.media_type = "IMAGE"
        image.file_format, image.color_depth, image.color_mode = "OPEN_EXR", "32", "RGBA"
        for obj in scene.objects:
            if obj.type == "MESH" and not is_snow(obj):
                obj.is_holdout = True
        if cycles:
            scene.cycles.samples = min(kept["samples"], METER_SAMPLES)
        else:
            scene.eevee.taa_render_samples = min(kept["samples"], METER_SAMPLES)
        yield
    finally:
        render.film_transparent, render.use_compositing = kept["film"], kept["compositing"]
        render.resolution_percentage = kept["percent"]
        if kept["media"] is not None:
            image.media_type = kept["media"]
        image.file_format, image.color_depth = kept["format"], kept["depth"]
        image.color_mode = kept["mode"]
        for name, held in kept["holdout"].items():
            scene.objects[name].is_holdout = held
        if cycles:
            scene.cycles.samples = kept["samples"]
        else:
            scene.eevee.taa_render_samples = kept["samples"]


def snow_luminance(scene: bpy.types.Scene) -> np.ndarray:
    """Linear luminance (0 EV) of the pixels where the camera sees snow, from a small render
    (:func:`_metering_setup`): the pixels fully covered by snow objects. ValueError when the
    scene has no camera or no snow object."""
    if scene.camera is None:
        raise ValueError(f"scene '{scene.name}' has no camera: add one and make it active")
    if not any(is_snow(o) and o.visible_get() for o in scene.objects):
        raise ValueError("no visible snow object to meter on: apply snow to a mesh first")
    with _metering_setup(scene):
        pixels = snow_scene.render_pixels(scene)
    return exposure.luminance(pixels[pixels[..., 3] > 0.999])


def meter(scene: bpy.types.Scene, compensation: float = exposure.SNOW_COMPENSATION) -> float:
    """The exposure (EV) that puts the snow in view ``compensation`` stops above mid-grey
    (core.exposure.metered_exposure); changes nothing. ValueError says why it cannot."""
    return exposure.metered_exposure(snow_luminance(scene), compensation)

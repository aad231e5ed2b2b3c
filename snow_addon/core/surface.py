"""Everything the shader reads from a mesh, computed from its arrays in one call."""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass

import numpy as np

from . import curvature, glitter
from .names import (
    ATTR_CURVATURE,
    ATTR_GLINT_FACING,
    ATTR_GLINT_RANDOM,
    ATTR_MEAN_CURVATURE,
    ATTR_RELATIVE_HEIGHT,
)

finish = curvature.finish  # runs a stage generator to the end (the callers use it from here)


@dataclass(frozen=True)
class CurvatureSettings:
    """How curvature is computed and normalised (see curvature.mean_curvature / normalise)."""

    method: str = "meyer"
    neighbours: int = 9
    reference_radius: float | None = None  # metres; None: automatic percentile scale
    percentile: float = 99.0


DEFAULT_CURVATURE = CurvatureSettings()

#: Share of the work done after the curvature and after the relative height (the rest is the
#: crystals), measured on a 4M-vertex grid.
_STAGES = {"meyer": (0.35, 0.96), "quadric": (0.7, 0.98)}
_PREPARED = 0.01  # the share done once the mesh is checked and rescaled


def snow_attributes(
    vertices: np.ndarray,
    triangles: np.ndarray,
    settings: CurvatureSettings = DEFAULT_CURVATURE,
    seed: int = 0,
) -> dict[str, np.ndarray]:
    """Point attributes for the snow shader, keyed by their mesh attribute names.

    ``vertices`` in metres (world space, so object scale is respected), ``triangles`` CCW.
    Returns float arrays: snow_mean_curvature (kH, 1/m, > 0 concave), snow_curvature
    (k in [-1, 1]), snow_glint_facing (n, 3 unit, same frame as ``vertices``),
    snow_glint_random ([0, 1)), snow_relative_height (in [-1, 1], > 0 sticks out).
    All finite; invalid arrays or settings raise ValueError (nothing else).
    """
    return finish(snow_attribute_steps(vertices, triangles, settings, seed))


def snow_attribute_steps(
    vertices: np.ndarray,
    triangles: np.ndarray,
    settings: CurvatureSettings = DEFAULT_CURVATURE,
    seed: int = 0,
) -> Generator[float, None, dict[str, np.ndarray]]:
    """:func:`snow_attributes` in steps: yields the share of the work done (0..1] after each
    chunk of work (a fraction of a second each on a million vertices) and returns the
    attributes, so a caller can show progress or stop between any two steps.

    The mesh is checked and rescaled once (the arrays given are not kept after the first
    step); the vertex normals come out of the curvature pass
    and the edge adjacency is shared by the quadric's ring search and the relative height. The
    crystals come last, after the rescaled copy and the adjacency are freed (a lower peak).
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    after_curvature, after_height = _STAGES.get(settings.method, _STAGES["meyer"])
    mesh = curvature.prepare(vertices, triangles)
    del vertices, triangles  # not kept: the caller may free them while this runs
    yield _PREPARED
    kh, normals = yield from curvature.scaled(
        curvature.curvature_steps(mesh, settings.method, settings.neighbours),
        _PREPARED,
        after_curvature,
    )
    height = yield from curvature.scaled(
        curvature.relative_height_steps(mesh, normals, last=True), after_curvature, after_height
    )
    del mesh  # the rescaled copy and the adjacency: the crystals need neither
    scale = np.percentile(np.abs(height), 99.0) if height.size else 0.0
    if scale > 0:
        height /= scale
        np.clip(height, -1.0, 1.0, out=height)
    else:
        height[:] = 0.0
    k = curvature.normalise(kh, settings.reference_radius, settings.percentile)
    yield after_height
    facing, random = glitter.facing_vectors(normals, seed=seed)
    yield 1.0
    return {
        ATTR_MEAN_CURVATURE: kh,
        ATTR_CURVATURE: k,
        ATTR_GLINT_FACING: facing,
        ATTR_GLINT_RANDOM: random,
        ATTR_RELATIVE_HEIGHT: height,
    }

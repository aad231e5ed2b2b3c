"""The model's tunable parameters: one table that the shader, the add-on properties,
the presets and the render CLI are all built from.

Each entry names a node-group input socket (``socket``) and a property/preset key
(``key``). Values are in the units of the socket: angles in radians (``subtype="ANGLE"``;
presets write them in degrees), lengths in metres, densities per square metre.
``default`` is the thesis value where the thesis gives one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Param:
    key: str
    socket: str
    panel: str
    kind: str  # "float" | "color"
    default: float | tuple[float, float, float]
    min: float
    max: float
    soft_min: float
    soft_max: float
    description: str
    subtype: str = "NONE"  # "NONE" | "FACTOR" | "ANGLE" | "DISTANCE" | "COLOR"


def _f(key, socket, panel, default, lo, hi, soft=None, desc="", subtype="NONE"):
    smin, smax = soft if soft else (lo, hi)
    return Param(key, socket, panel, "float", float(default), lo, hi, smin, smax, desc, subtype)


def _c(key, socket, panel, default, desc):
    return Param(key, socket, panel, "color", tuple(default), 0.0, 10.0, 0.0, 1.0, desc, "COLOR")


_DEG = math.radians

PARAMS: tuple[Param, ...] = (
    # -- base shading
    _c("base_color", "Base Color", "Shading", (0.92, 0.94, 0.97), "Diffuse albedo of the snow"),
    _f(
        "rough_diffuse",
        "Rough Diffuse",
        "Shading",
        0.5,
        0.0,
        1.0,
        None,
        "Micro-occlusion of the rough surface (Oren-Nayar roughness): darkens grazing views",
        "FACTOR",
    ),
    _f(
        "roughness_noise",
        "Roughness Noise",
        "Shading",
        0.3,
        0.0,
        1.0,
        None,
        "How much a subdued noise varies the micro-occlusion over the surface",
        "FACTOR",
    ),
    _f(
        "local_height",
        "Local Height",
        "Shading",
        0.0,
        0.0,
        2.0,
        (0.0, 1.0),
        "Brightens crystals that stick out of their neighbourhood (reads snow_relative_height)",
        "FACTOR",
    ),
    # -- in-scattering, concave side (thesis 3.2.3, Figure 17)
    _f(
        "mu",
        "Mu",
        "In-scattering",
        0.5,
        0.01,
        1.0,
        None,
        "Centre of the in-scattering bell curve, in normalised curvature k",
    ),
    _f(
        "sigma",
        "Sigma",
        "In-scattering",
        0.05,
        1e-4,
        1.0,
        (0.005, 0.2),
        "Width of the bell curve (acts as a variance, in k squared)",
    ),
    _f(
        "epsilon",
        "Epsilon",
        "In-scattering",
        -0.4,
        -2.0,
        1.0,
        (-1.0, 0.0),
        "Quadratic suppression of deep valleys; less negative moves the fall-off outwards",
    ),
    _f(
        "floor",
        "Floor",
        "In-scattering",
        0.0,
        0.0,
        1.0,
        None,
        "Lowest in-scattering factor: 0 reproduces the thesis's black pits",
        "FACTOR",
    ),
    _f(
        "relative_suppression",
        "Relative Suppression",
        "In-scattering",
        0.0,
        0.0,
        1.0,
        None,
        "0: absolute suppression (thesis); 1: relative, never below 1 (the thesis's fix)",
        "FACTOR",
    ),
    # -- subsurface translucency, convex side (Figure 18)
    _f(
        "k_ss",
        "K_ss",
        "Subsurface",
        2.0,
        0.0,
        20.0,
        (0.0, 5.0),
        "Strength of the subsurface translucency",
    ),
    _f(
        "beta",
        "Beta",
        "Subsurface",
        6.0,
        0.0,
        64.0,
        (0.5, 16.0),
        "Exponent on (1 - V.L)/2: how tightly the effect needs the sun behind the snow",
    ),
    _f(
        "gamma",
        "Gamma",
        "Subsurface",
        1.0,
        0.0,
        8.0,
        (0.1, 4.0),
        "Exponent on |k|: how much stronger sharp crests are than gentle ones",
    ),
    _c(
        "subsurface_color",
        "Subsurface Color",
        "Subsurface",
        (0.12, 0.05, 0.0),
        "Subtracted from the albedo on convex parts (red and green out, so blue stays)",
    ),
    # -- glitter (thesis 3.2.1)
    _f(
        "glint_angle",
        "Glint Angle",
        "Glitter",
        _DEG(2.0),
        _DEG(0.05),
        _DEG(20.0),
        (_DEG(0.1), _DEG(8.0)),
        "Flatness of an ice facet: the half width of its mirror lobe, degrees (the sun's own "
        "disc widens it further; flatter facets give fewer, brighter sparkles). Thesis "
        "glints: the half-angle of the cone a crystal's facet must be within",
        "ANGLE",
    ),
    _f(
        "glint_intensity",
        "Glint Intensity",
        "Glitter",
        1.0,
        0.0,
        1e4,
        (0.0, 500.0),
        "Lit glints: gain on the ice facets' Fresnel reflection of the lights (1 = ice; the "
        "snow under a sparkle gives up what the facet reflects). Thesis glints: the sparkle's "
        "HDR radiance (far above 1)",
    ),
    _f(
        "crystal_density",
        "Crystal Density",
        "Glitter",
        20000.0,
        0.0,
        1e7,
        (100.0, 2e5),
        "Thesis glints only: crystals per square metre of surface (sparkles count the "
        "facets of the grains, one per grain of Grain Radius)",
    ),
    _f(
        "crystal_lod",
        "Crystal LOD",
        "Glitter",
        1.0,
        0.0,
        16.0,
        (0.0, 4.0),
        "Thesis glints only. Smallest crystal on screen, in pixels: farther crystals merge "
        "into larger ones with "
        "the same sparkles per m^2 and energy, so distant snow neither flickers nor loses its "
        "glitter (0: true size always)",
    ),
    _f(
        "crystal_share",
        "Crystal Share",
        "Glitter",
        1.0,
        0.0,
        1.0,
        None,
        "Share of the ice facets that can sparkle at all (0 to 1)",
        "FACTOR",
    ),
    _f(
        "prism_angle_min",
        "Prism Angle Min",
        "Glitter",
        _DEG(120.0),
        0.0,
        math.pi,
        None,
        "Smallest V-L angle at which crystals act as prisms",
        "ANGLE",
    ),
    _f(
        "prism_angle_max",
        "Prism Angle Max",
        "Glitter",
        _DEG(170.0),
        0.0,
        math.pi,
        None,
        "Largest V-L angle at which crystals act as prisms",
        "ANGLE",
    ),
    _f(
        "prism_share",
        "Prism Share",
        "Glitter",
        1.0,
        0.0,
        1.0,
        None,
        "Share of sparkles in the prism range that take a colour",
        "FACTOR",
    ),
    _f(
        "prism_saturation",
        "Prism Saturation",
        "Glitter",
        0.8,
        0.0,
        1.0,
        None,
        "Saturation of the prism colours",
        "FACTOR",
    ),
    _f(
        "half_vector_rule",
        "Half-Vector Rule",
        "Glitter",
        0.0,
        0.0,
        1.0,
        None,
        "Which facets the glint mask and the Thesis glints pick: 0 the thesis rule (facet "
        "towards the eye); 1 facet along the half vector (sparkles follow the sun). Lit glints "
        "always pick by the half vector of each light",
        "FACTOR",
    ),
    _f(
        "thesis_glints",
        "Thesis Glints",
        "Glitter",
        0.0,
        0.0,
        1.0,
        None,
        "0: lit glints, the lights' reflections in the ice facets (shadowed, any lamp, energy "
        "kept); 1: the thesis's stylised unlit sparkles of constant radiance, also in shadow",
        "FACTOR",
    ),
    # -- micro relief (thesis 3.2.2)
    _f(
        "relief_strength",
        "Relief Strength",
        "Micro relief",
        1.0,
        0.0,
        10.0,
        (0.0, 3.0),
        "Height of the micro relief: 1 = the measured roughness of snow (core.snowfield); "
        "0 turns the relief off, and Cycles then skips it (a faster render)",
    ),
    _f(
        "relief_scale",
        "Relief Scale",
        "Micro relief",
        5.0,
        0.01,
        1e4,
        (0.5, 100.0),
        "1 / longest wave of the micro relief, 1/m, on meshes that carry none of the snow's "
        "texture (a Snow Surface hands its own band over)",
    ),
    _f(
        "displacement",
        "Displacement",
        "Micro relief",
        0.0,
        0.0,
        0.1,
        (0.0, 0.02),
        "RMS height of a true displacement by the relief in metres (Cycles; 0 = bump only)",
        "DISTANCE",
    ),
    # -- physical mode (docs/calibration.md; optics in core/physical.py)
    _f(
        "physical_mode",
        "Physical Mode",
        "Physical",
        0.0,
        0.0,
        1.0,
        None,
        "0: the thesis's empirical model; 1: physically based (subsurface snow, Fresnel ice "
        "facets, prism colours from the dispersion of ice); between: a blend",
        "FACTOR",
    ),
    _c(
        "snow_albedo",
        "Snow Albedo",
        "Physical",
        (0.970, 0.986, 0.998),
        "Albedo of the snowpack (physical mode), linear sRGB of the spectral albedo of fine "
        "grains: 0.997, 0.986, 0.967 at 450, 550, 650 nm",
    ),
    _f(
        "subsurface_radius",
        "Subsurface Radius",
        "Physical",
        0.01,
        0.0,
        0.5,
        (0.0, 0.1),
        "How far light travels inside the snow before it leaves (physical mode, Burley "
        "subsurface), metres: the transport mean free path, millimetres to centimetres",
        "DISTANCE",
    ),
    _f(
        "ice_ior",
        "Ice IOR",
        "Physical",
        1.31,
        1.0,
        2.0,
        (1.2, 1.4),
        "Refractive index of ice: the Fresnel reflectance of the crystal facets (F0 = 0.018 at "
        "1.31) and the snow's specular layer",
    ),
    _f(
        "facet_roughness",
        "Facet Roughness",
        "Physical",
        0.9,
        0.0,
        1.0,
        None,
        "How widely the crystal facets tilt from the surface normal (GGX roughness; alpha = "
        "roughness^2): the mean of the sparkles is the smooth specular lobe of this roughness",
        "FACTOR",
    ),
    _f(
        "wedge_90_share",
        "Wedge 90 Share",
        "Physical",
        0.25,
        0.0,
        1.0,
        None,
        "Share of prism crystals that refract through a 90-degree wedge (colours near a V-L "
        "angle of 134 degrees) instead of a 60-degree one (near 158 degrees)",
        "FACTOR",
    ),
    # -- physical snow (core.snow_optics: radiative transfer of the snowpack)
    _f(
        "grain_radius",
        "Grain Radius",
        "Physical",
        0.1e-3,
        0.02e-3,
        5e-3,
        (0.05e-3, 1.5e-3),
        "Optical radius of the snow grains, metres (3 V / S: 0.05 mm fresh powder to 1.5 mm "
        "old coarse snow); radiative transfer (core.snow_optics) turns it, with the soot and "
        "dust, into the snow's albedo and the sun's directional reflectance",
        "DISTANCE",
    ),
    _f(
        "soot_ppm",
        "Soot PPM",
        "Physical",
        0.0,
        0.0,
        10.0,
        (0.0, 1.0),
        "Black carbon in the snow, ppm by mass (0.01-0.1 clean to polluted, above 0.3 dirty): "
        "greys the albedo at every wavelength",
    ),
    _f(
        "dust_ppm",
        "Dust PPM",
        "Physical",
        0.0,
        0.0,
        10000.0,
        (0.0, 1000.0),
        "Mineral dust in the snow, ppm by mass (spring snow 10-1000): absorbs blue most, "
        "browns the albedo",
    ),
    _f(
        "albedo_from_grains",
        "Albedo From Grains",
        "Physical",
        0.0,
        0.0,
        1.0,
        None,
        "0: the snow colours are Base Color and Snow Albedo; 1: both are the albedo of Grain "
        "Radius, Soot and Dust from radiative transfer (blender.shader_brf); between: a blend",
        "FACTOR",
    ),
    _f(
        "sun_brf",
        "Sun BRF",
        "Physical",
        0.0,
        0.0,
        1.0,
        None,
        "0: the thesis's look (Oren-Nayar micro-occlusion, retro-reflecting); 1: real snow's "
        "reflectance of the sun from radiative transfer (forward scattering, Kokhanovsky and "
        "Breon 2012), both modes; between: a blend",
        "FACTOR",
    ),
)

#: Debug output selector values (socket "Debug Output"): emission of one term.
#: "vl" emits (1 + V.L) / 2; "crystal" emits (glint mask, cell random 1, cell random 2): the
#: randoms identify each crystal (scripts/bench/glints.py tracks sparkles by them); "level"
#: emits the crystal's level of detail (core.lod); "relief" 0.5 + the micro relief's height
#: x 100 /m; "normal" the relief's shading normal n (world) as 0.5 + n / 2.
DEBUG_TERMS: dict[str, int] = {
    "off": 0,
    "k": 1,
    "in_scattering": 2,
    "subsurface": 3,
    "glint": 4,
    "vl": 5,
    "crystal": 6,
    "level": 7,
    "relief": 8,
    "normal": 9,
}

BY_KEY: dict[str, Param] = {p.key: p for p in PARAMS}


def defaults() -> dict[str, float | tuple[float, float, float]]:
    """The thesis defaults of every parameter, by key."""
    return {p.key: p.default for p in PARAMS}


def validate(values: dict) -> dict:
    """Check keys, types and ranges; return a normalised copy, or raise ValueError saying what
    to fix.

    Floats must be finite numbers within [min, max]; colours are three numbers in [0, 10].
    """
    out: dict = {}
    for key, value in values.items():
        p = BY_KEY.get(key)
        if p is None:
            raise ValueError(f"unknown parameter '{key}' (known: {', '.join(sorted(BY_KEY))})")
        if p.kind == "color":
            if (
                not isinstance(value, (list, tuple))
                or len(value) != 3
                or not all(_is_number(c) for c in value)
            ):
                raise ValueError(f"'{key}' must be three numbers (r, g, b), got {value!r}")
            comps = tuple(float(c) for c in value)
            if not all(p.min <= c <= p.max for c in comps):
                raise ValueError(f"'{key}' components must be in [{p.min}, {p.max}], got {value!r}")
            out[key] = comps
        else:
            if not _is_number(value):
                raise ValueError(f"'{key}' must be a number, got {value!r}")
            v = float(value)
            if not (p.min <= v <= p.max):
                raise ValueError(f"'{key}' = {v} is outside [{p.min:g}, {p.max:g}]")
            out[key] = v
    return out


def _is_number(value) -> bool:
    return (
        isinstance(value, (int, float))
        and not isinstance(value, bool)
        and math.isfinite(float(value))
    )

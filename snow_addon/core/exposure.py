"""Exposure metered on the snow, as a photographer meters it.

A reflected-light meter renders whatever it reads as middle grey (18 % reflectance), so a
meter pointed at snow makes it grey: photographers open up 1.5 to 2 stops over the reading
for a snowfield (Luminous Landscape's rule, as summarised at
https://tongfamily.com/2007/12/01/exposure-adjustments-in-snow/: "overexpose by 1.5 to 2
stops"; a spot reading on sunlit snow "should show up as about 2 stops to the plus side",
https://www.naturephotographyadventures.com/article.whiteonwhite1.htm). We read the median
of the snow pixels' luminance (a sparkle is a few pixels: the median ignores them, so the
glints clip and bloom as real ones do) and place it SNOW_COMPENSATION stops above mid-grey.
"""

from __future__ import annotations

import numpy as np

#: scene-linear value that Blender's view transforms show as middle grey (18 % grey card)
MID_GREY = 0.18
#: stops above mid-grey for the snow's median luminance: within the +1.5..+2 EV rule
SNOW_COMPENSATION = 1.7
#: Rec.709 luminance weights (Blender's scene-linear primaries)
LUMINANCE = np.array((0.2126, 0.7152, 0.0722))


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Luminance of linear Rec.709 ``rgb`` (..., 3+; channels past 3 ignored)."""
    return np.asarray(rgb, dtype=np.float64)[..., :3] @ LUMINANCE


def metered_exposure(snow_luminance: np.ndarray, compensation: float = SNOW_COMPENSATION) -> float:
    """Exposure in EV (Blender's Color Management > Exposure: linear values times 2^EV) that
    puts the median of ``snow_luminance`` (linear, the snow pixels at 0 EV) ``compensation``
    stops above MID_GREY. ValueError when no pixel has a positive finite luminance."""
    values = np.asarray(snow_luminance, dtype=np.float64).ravel()
    values = values[np.isfinite(values) & (values > 0.0)]
    if not values.size:
        raise ValueError("no lit snow in the camera's view to meter: aim the camera at the snow")
    return float(np.log2(MID_GREY * 2.0**compensation / np.median(values)))

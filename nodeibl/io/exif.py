"""Camera settings from an image header's EXIF block (read by OpenImageIO, no EXIF parser of our own).

Bracketed photographs carry their exposure time, f-number and ISO; MergeExposures uses the time
when the graph gives none, and HDRLoad reports all three in its stats.
"""

from __future__ import annotations

import math
from typing import Any

# OpenImageIO's names for the three settings (the ISO tag has had several names over the years)
_KEYS = {
    "exposure_time": ("ExposureTime", "Exif:ExposureTime"),
    "f_number": ("FNumber", "Exif:FNumber"),
    "iso": ("Exif:PhotographicSensitivity", "Exif:ISOSpeedRatings", "ISOSpeedRatings", "Exif:ISOSpeed"),
}


def camera_settings(spec: Any) -> dict[str, float]:
    """{exposure_time (s), f_number, iso} for the tags an OpenImageIO ImageSpec has (positive, finite)."""
    out: dict[str, float] = {}
    for name, keys in _KEYS.items():
        for key in keys:
            value = spec.getattribute(key)
            if isinstance(value, (tuple, list)):
                value = value[0] if value else None
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                v = float(value)
                if math.isfinite(v) and v > 0:
                    out[name] = v
                    break
    return out

"""Colour conventions in one place: transfer functions, luminance, grey → RGB, display-referred flag.

Every module that encodes, decodes or weighs colour uses these, so the sRGB curve, its clamping and
the luminance weights cannot drift apart. The GLSL copies (`shaders/color.glsl`) are tested against
these functions (tests/test_color.py).

- Linear values are scene-referred Rec. 709 / sRGB primaries (the probes' primaries).
- `srgb_encode` follows IEC 61966-2-1 and extends the power segment above 1 (no clamp: HDR values
  stay ordered); negative values take the linear segment. Writers clamp to [0, 1] afterwards.
- An image whose `meta["encoding"] == "display"` is display-referred (a tone mapper's or display
  transform's output): writers and the viewer show it as is, without another curve.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

#: Rec. 709 luminance weights (Y of linear sRGB primaries), as Python floats for float64 callers.
REC709_WEIGHTS = (0.2126, 0.7152, 0.0722)

#: The same weights as a float32 vector (float32 pixels @ REC709_Y).
REC709_Y = np.array(REC709_WEIGHTS, np.float32)

#: `meta["encoding"]` value of display-referred images.
DISPLAY_ENCODING = "display"

_SRGB_KNEE_LINEAR = np.float32(0.0031308)
_SRGB_KNEE_ENCODED = np.float32(0.04045)


def srgb_encode(x: np.ndarray) -> np.ndarray:
    """Linear → sRGB code values (IEC 61966-2-1), float32; values above 1 follow the power segment."""
    x = np.asarray(x, np.float32)
    hi = np.float32(1.055) * np.power(np.maximum(x, _SRGB_KNEE_LINEAR), np.float32(1.0 / 2.4)) - np.float32(0.055)
    return np.where(x <= _SRGB_KNEE_LINEAR, x * np.float32(12.92), hi).astype(np.float32)


def srgb_decode(v: np.ndarray, dtype: type = np.float32) -> np.ndarray:
    """sRGB code values → linear (the exact inverse of `srgb_encode`), in float32 unless `dtype` asks
    for float64 (camera-response fitting works in float64)."""
    t = np.dtype(dtype).type
    v = np.asarray(v, t)
    hi = np.power((np.maximum(v, t(0.04045)) + t(0.055)) / t(1.055), t(2.4))
    return np.where(v <= t(0.04045), v / t(12.92), hi).astype(t)


def gamma_encode(x: np.ndarray, gamma: float) -> np.ndarray:
    """x^(1/gamma) of the non-negative part (a pure power curve has no meaning below 0)."""
    return np.power(np.maximum(np.asarray(x, np.float32), 0.0), np.float32(1.0 / gamma)).astype(np.float32)


def gamma_decode(v: np.ndarray, gamma: float) -> np.ndarray:
    """v^gamma of the non-negative part."""
    return np.power(np.maximum(np.asarray(v, np.float32), 0.0), np.float32(gamma)).astype(np.float32)


def as_rgb(pixels: np.ndarray) -> np.ndarray:
    """The first three channels of (..., C) pixels; one- and two-channel (grey, grey+alpha) pixels
    are broadcast from their first channel. Returns a view where it can."""
    px = np.asarray(pixels)
    if px.shape[-1] >= 3:
        return px[..., :3]
    return np.repeat(px[..., :1], 3, axis=-1)


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Rec. 709 luminance of (..., C) linear pixels (grey pixels are their own luminance)."""
    px = np.asarray(rgb, np.float32)
    if px.shape[-1] < 3:
        return px[..., 0].copy()
    return px[..., :3] @ REC709_Y


def is_display_meta(meta: Mapping[str, Any]) -> bool:
    """True when image metadata marks display-referred pixels."""
    return meta.get("encoding") == DISPLAY_ENCODING

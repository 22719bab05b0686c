"""Measurements of images shared by `nodeibl info`, HDRLoad's stats and the editor."""

from __future__ import annotations

import math

import numpy as np

from .color import REC709_Y, as_rgb, luminance

__all__ = ["REC709_Y", "image_stats", "luminance"]


def image_stats(pixels: np.ndarray, dynamic_range: bool = True) -> dict:
    """Size, channels, min/max/mean luminance and dynamic range in stops (of the positive pixels).

    A few linear passes. HDRLoad computes this on every load and skips the dynamic range (the
    smallest positive pixel costs a masked pass); `nodeibl info` reports everything."""
    px = np.asarray(pixels, np.float32)
    rgb = as_rgb(px)
    y = luminance(rgb).ravel()
    lo, hi = (float(y.min()), float(y.max())) if y.size else (0.0, 0.0)
    bad = 0
    if not (math.isfinite(lo) and math.isfinite(hi)):
        finite = np.isfinite(y)
        bad = int((~finite).sum())
        y = y[finite]
        lo, hi = (float(y.min()), float(y.max())) if y.size else (0.0, 0.0)
    out = {
        "width": int(px.shape[1]),
        "height": int(px.shape[0]),
        "channels": int(px.shape[2]),
        "min_luminance": lo,
        "max_luminance": hi,
        "mean_luminance": float(y.mean()) if y.size else 0.0,  # numpy's pairwise float32 sum
        "non_finite_pixels": bad,
    }
    if dynamic_range:
        pos_min = lo if lo > 0 else (float(np.min(y, where=y > 0, initial=np.inf)) if y.size else np.inf)
        out["dynamic_range_stops"] = round(math.log2(hi / pos_min), 3) if hi > 0 and math.isfinite(pos_min) else 0.0
    return out

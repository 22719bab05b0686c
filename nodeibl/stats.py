"""Measurements of images shared by `nodeibl info`, HDRLoad's stats and the editor."""

from __future__ import annotations

import math

import numpy as np

REC709_Y = np.array([0.2126, 0.7152, 0.0722], np.float32)


def luminance(rgb: np.ndarray) -> np.ndarray:
    return np.asarray(rgb[..., :3], np.float32) @ REC709_Y


def image_stats(pixels: np.ndarray) -> dict:
    """Size, channels, min/max/mean luminance and dynamic range in stops (of the positive pixels)."""
    px = np.asarray(pixels, np.float32)
    rgb = px[..., :3] if px.shape[-1] >= 3 else np.repeat(px[..., :1], 3, axis=-1)
    y = luminance(rgb)
    finite = np.isfinite(y)
    yf = y[finite]
    pos = yf[yf > 0]
    stops = float(math.log2(pos.max() / pos.min())) if pos.size else 0.0
    return {
        "width": int(px.shape[1]),
        "height": int(px.shape[0]),
        "channels": int(px.shape[2]),
        "min_luminance": float(yf.min()) if yf.size else 0.0,
        "max_luminance": float(yf.max()) if yf.size else 0.0,
        "mean_luminance": float(yf.mean()) if yf.size else 0.0,
        "dynamic_range_stops": round(stops, 3),
        "non_finite_pixels": int((~finite).sum()),
    }

"""Streak / star glare from bright pixels (the seed's "glare", future work 5.2; its "glow" is Bloom).

The bright part B = I * max(0, 1 - threshold / Y) (Y the luminance: hue kept, smooth at the
threshold) is spread along `streaks` rays at equal angles. Each ray is a one-sided exponential
a^t, t = 0..T-1 pixels (a = exp(-1/length)), normalised to sum 1, and the star kernel K is their mean,
so it sums to 1 too. The result I + strength * (B * K - B) moves a share `strength` of the bright
energy into the streaks: the image's total is unchanged (up to what leaves the frame).

A ray is Kawase's streak filter done exactly: with T = 4^n taps, t = i0 + 4 i1 + 16 i2 + ... in base 4
and a^t = a^i0 (a^4)^i1 ..., so n passes of 4 bilinear taps at spacing 4^k give the whole sum.
"""

from __future__ import annotations

import math

import numpy as np

from ..stats import luminance


def bright_pass(rgb: np.ndarray, threshold: float) -> np.ndarray:
    y = luminance(rgb)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(y > threshold, 1.0 - threshold / np.where(y > 0, y, 1.0), 0.0)
    return (rgb * k[..., None].astype(np.float32)).astype(np.float32)


def _shift(img: np.ndarray, ox: float, oy: float) -> np.ndarray:
    """out[y, x] = img[y + oy, x + ox], bilinear, zero outside."""
    h, w = img.shape[:2]
    x0, y0 = math.floor(ox), math.floor(oy)
    fx, fy = ox - x0, oy - y0
    out = np.zeros_like(img)
    for yy, wy in ((y0, 1 - fy), (y0 + 1, fy)):
        for xx, wx in ((x0, 1 - fx), (x0 + 1, fx)):
            wgt = wy * wx
            if wgt == 0 or abs(yy) >= h or abs(xx) >= w:
                continue
            dst_y = slice(max(0, -yy), min(h, h - yy))
            src_y = slice(max(0, yy), min(h, h + yy))
            dst_x = slice(max(0, -xx), min(w, w - xx))
            src_x = slice(max(0, xx), min(w, w + xx))
            out[dst_y, dst_x] += np.float32(wgt) * img[src_y, src_x]
    return out


def ray_passes(length: float) -> int:
    """Passes n so that T = 4^n taps cover the ray down to e^-5 of its start (at most 5: 1024 taps)."""
    return max(1, min(5, math.ceil(math.log(max(5.0 * length, 4.0), 4))))


def streak(bright: np.ndarray, angle_deg: float, length: float) -> np.ndarray:
    """One ray: sum_t a^t B(p - t d) / sum_t a^t, light travelling from each source along d."""
    a = math.exp(-1.0 / max(length, 1e-6))
    d = (math.cos(math.radians(angle_deg)), -math.sin(math.radians(angle_deg)))  # image y grows down
    out = bright
    for k in range(ray_passes(length)):
        s = 4**k
        acc = np.zeros_like(out)
        for i in range(4):
            acc += np.float32(a ** (s * i)) * _shift(out, -i * s * d[0], -i * s * d[1])
        out = acc
    taps = 4 ** ray_passes(length)
    norm = (1 - a**taps) / (1 - a) if a < 1 else float(taps)
    return out / np.float32(norm)


def star_kernel_sum(length: float) -> float:
    """Sum of one normalised ray's weights (1 by construction; exposed for the tests)."""
    a = math.exp(-1.0 / length)
    taps = 4 ** ray_passes(length)
    return float(sum(a**t for t in range(taps)) / ((1 - a**taps) / (1 - a)))


def glare(rgb: np.ndarray, threshold: float = 1.0, strength: float = 0.1, streaks: int = 4,
          angle: float = 45.0, length: float = 24.0, progress=None) -> tuple[np.ndarray, np.ndarray]:
    """(image with glare, the glare layer B * K) for linear RGB (H, W, 3). `progress(fraction)` is
    called after each ray (it may raise to cancel)."""
    rgb = np.asarray(rgb, np.float32)
    bright = bright_pass(rgb, threshold)
    layer = np.zeros_like(rgb)
    for k in range(streaks):
        layer += streak(bright, angle + 360.0 * k / streaks, length)
        if progress is not None:
            progress((k + 1) / streaks)
    layer /= np.float32(max(streaks, 1))
    return (rgb + np.float32(strength) * (layer - bright)).astype(np.float32), layer

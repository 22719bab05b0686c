"""Tone mapping and post effects on linear float RGB (numpy references of the GL passes).

Seed report 4.5.2-4.5.3: a global S-curve (Naka-Rushton), Rahman's multiscale Retinex, bloom
(the seed's bright-pass + blur + add, and the modern multiscale one), and a display transform.
`nodeibl.algo.tonemap_gl` runs the same definitions as GLSL passes; tests compare the two.

Every function takes sanitised (H, W, 3) float32 RGB (see `sanitize`) and returns float32 RGB.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nodeibl.color import gamma_encode, luminance, srgb_encode

from .blur import (
    blur,
    blur_plan,
    box_pyramid,
    half_size,
    mirror_index,
    pyramid_depth,
    tent_up,
)

MAX_VALUE = 1e30
"""Finite values above this are clamped: 2^20 stops of exposure or bloom on top must stay finite."""
TINY = np.float32(np.finfo(np.float32).tiny)
"""Smallest normal float32; positive values below it are flushed to 0 like the GPU does."""
LOG_AVG_DELTA = 1e-6
"""Reinhard's delta in the log-average luminance exp(mean(log(delta + L)))."""
BRIGHT_EPS = 1e-6
"""Floor of the brightness divided by in the soft-knee threshold (avoids 0/0)."""
RETINEX_SAMPLES = 256
"""Retinex percentiles are estimated on a regular subsample of at most this many texels per side."""
RETINEX_FLAT = 1e-5
"""A Retinex log range narrower than this is flat: the image maps to constant mid-grey."""
"""Rec. 709 luminance weights (linear RGB)."""
BLOOM_METHODS = ("seed", "multiscale")
DISPLAY_TRANSFORMS = ("linear", "srgb", "gamma")
RETINEX_NORMALIZE = ("percentile", "none")


# ----------------------------------------------------------------------------------- sanitising


@dataclass(frozen=True)
class SanitizeReport:
    """How many colour samples `sanitize` changed, by reason."""

    nan: int = 0
    posinf: int = 0
    neginf: int = 0
    negative: int = 0
    large: int = 0
    posinf_value: float = 0.0

    @property
    def total(self) -> int:
        return self.nan + self.posinf + self.neginf + self.negative + self.large

    def stats(self) -> dict[str, float]:
        return {"sanitised_nan": self.nan, "sanitised_posinf": self.posinf,
                "sanitised_neginf": self.neginf, "sanitised_negative": self.negative,
                "sanitised_large": self.large}

    def message(self) -> str:
        parts = []
        if self.nan:
            parts.append(f"{self.nan} NaN -> 0")
        if self.posinf:
            parts.append(f"{self.posinf} +Inf -> {self.posinf_value:g} (largest finite value)")
        if self.neginf:
            parts.append(f"{self.neginf} -Inf -> 0")
        if self.negative:
            parts.append(f"{self.negative} negative -> 0")
        if self.large:
            parts.append(f"{self.large} above {MAX_VALUE:g} -> {MAX_VALUE:g}")
        return "input sanitised: " + ", ".join(parts) if parts else ""


def sanitize(rgb: np.ndarray) -> tuple[np.ndarray, SanitizeReport]:
    """NaN -> 0, -Inf and negatives -> 0, values > MAX_VALUE -> MAX_VALUE, +Inf -> the largest finite
    value left (1 if there is none). Why: one NaN spreads through a blur into a black block.
    Subnormals are flushed to 0 silently (GPUs do so, and the backends must agree)."""
    a = np.asarray(rgb, dtype=np.float32)
    if is_clean(a):
        return a, SanitizeReport()
    finite = np.isfinite(a)
    if finite.all() and (a.size == 0 or (a.min() >= 0.0 and a.max() <= MAX_VALUE)):
        subnormal = (a > 0.0) & (a < TINY)
        if not subnormal.any():
            return a, SanitizeReport()
        return np.where(subnormal, np.float32(0.0), a), SanitizeReport()
    nan = np.isnan(a)
    pinf = np.isposinf(a)
    ninf = np.isneginf(a)
    neg = finite & (a < 0.0)
    large = finite & (a > MAX_VALUE)
    out = np.where(finite, np.clip(a, 0.0, MAX_VALUE), np.float32(0.0)).astype(np.float32)
    out[out < TINY] = 0.0
    peak = float(out.max()) if out.size else 0.0
    fill = peak if peak > 0.0 else 1.0
    out[pinf] = fill
    rep = SanitizeReport(int(nan.sum()), int(pinf.sum()), int(ninf.sum()), int(neg.sum()), int(large.sum()),
                         fill if pinf.any() else 0.0)
    return out, rep


_MAX_BITS = int(np.array(MAX_VALUE, np.float32).view(np.uint32))
_CLEAN_CHUNK = 1 << 16


def is_clean(a: np.ndarray) -> bool:
    """True when `sanitize` would return `a` unchanged (every value +0 or a normal float in
    [TINY, MAX_VALUE]); False may also mean "not sure" (a non-contiguous array, a -0.0): then
    `sanitize` checks the slow way. Why: the node checks every input on each slider move, and three
    reductions over cache-sized chunks of the bit patterns cost a third of isfinite + min + max +
    the subnormal test on the whole array. As unsigned bits, NaN, Inf, negatives and values above
    MAX_VALUE are all above MAX_VALUE's bits; bits - 1 wraps +0 to the top and leaves a subnormal
    below the smallest normal's bits - 1."""
    if a.dtype != np.float32 or not a.flags.c_contiguous:
        return False
    bits = a.reshape(-1).view(np.uint32)
    buf = np.empty(min(_CLEAN_CHUNK, bits.size), np.uint32)
    for s in range(0, bits.size, _CLEAN_CHUNK):
        c = bits[s:s + _CLEAN_CHUNK]
        if int(c.max()) > _MAX_BITS:
            return False
        b = buf[:c.size]
        np.subtract(c, np.uint32(1), out=b)
        if int(b.min()) < 0x7FFFFF:
            return False
    return True


def log_average_luminance(rgb: np.ndarray) -> float:
    """Reinhard's key: exp(mean(log(delta + L))) over the image, in float64."""
    lum = luminance(rgb).astype(np.float64)
    if lum.size == 0:
        return 1.0
    return float(np.exp(np.mean(np.log(LOG_AVG_DELTA + lum))))


# -------------------------------------------------------------------------------------- S-curve


def scurve_sigma(rgb: np.ndarray, sigma: float, exposure: float, adapt: bool) -> float:
    """The semi-saturation actually used: sigma, times the exposed image's log-average if `adapt`."""
    if not adapt:
        return float(sigma)
    return float(sigma) * scurve_key(rgb, exposure)


def scurve_key(rgb: np.ndarray, exposure: float) -> float:
    """The exposed image's log-average luminance (what `adapt` multiplies sigma by)."""
    scale = np.float32(2.0**exposure)
    return log_average_luminance(rgb if scale == 1 else rgb * scale)  # x * 1 == x: no copy


def scurve(rgb: np.ndarray, n: float, sigma: float, exposure: float = 0.0, adapt: bool = False) -> np.ndarray:
    """Naka-Rushton R = I^n / (I^n + sigma^n) per channel, I = rgb * 2^exposure (seed equation 9).

    Evaluated as 1 / (1 + exp(n (log sigma - log I))) so that I = 1e30, n = 2 does not overflow.
    """
    s = scurve_sigma(rgb, sigma, exposure, adapt)
    x = rgb * np.float32(2.0**exposure)
    with np.errstate(divide="ignore"):
        t = np.float32(n) * (np.float32(math.log(max(s, 1e-38))) - np.log(np.maximum(x, 1e-38)))
    r = np.float32(1.0) / (np.float32(1.0) + np.exp(np.clip(t, -80.0, 80.0)))
    return np.where(x > 0.0, r, np.float32(0.0)).astype(np.float32)


# -------------------------------------------------------------------------------------- Retinex


def retinex_weights(scales: int, f: float) -> np.ndarray:
    """w_n = (N - n + 1)^f / sum_m (N - m + 1)^f, n = 1..N (f < 0 favours the wide surrounds)."""
    n = np.arange(1, scales + 1, dtype=np.float64)
    w = (scales - n + 1.0) ** f
    return w / w.sum()


def retinex_sigmas(scales: int, sigma_min: float, sigma_ratio: float) -> list[float]:
    """Surround sigmas sigma_min * ratio^(n-1), full-res pixels."""
    return [float(sigma_min) * float(sigma_ratio) ** i for i in range(scales)]


def retinex_log(rgb: np.ndarray, scales: int, f: float, k: float, sigma_min: float, sigma_ratio: float,
                epsilon: float) -> np.ndarray:
    """sum_n w_n (log I - k log(I * G_n)) per channel (the exponent of seed equation 10)."""
    h, w = rgb.shape[:2]
    sigmas = retinex_sigmas(scales, sigma_min, sigma_ratio)
    depth = max(blur_plan(h, w, s)[0] for s in sigmas)
    pyr = box_pyramid(rgb, depth)
    eps = np.float32(epsilon)
    log_i = np.log(np.maximum(rgb, eps))
    out = np.zeros_like(rgb)
    for wn, s in zip(retinex_weights(scales, f), sigmas, strict=True):
        surround = blur(rgb, s, pyr)
        out += np.float32(wn) * (log_i - np.float32(k) * np.log(np.maximum(surround, eps)))
    return out


def retinex_subsample(h: int, w: int) -> int:
    """Stride of the regular subsample the percentiles are estimated on."""
    return max(1, math.ceil(max(h, w) / RETINEX_SAMPLES))


def retinex_range(log_r: np.ndarray, clip_low: float, clip_high: float) -> tuple[float, float]:
    """The (clip_low, clip_high) percentiles of the log result over a strided subsample, all channels."""
    s = retinex_subsample(*log_r.shape[:2])
    lo, hi = np.percentile(log_r[::s, ::s].astype(np.float64), [clip_low, clip_high])
    return float(lo), float(hi)


def retinex_finish(log_r: np.ndarray, normalize: str, lo: float, hi: float) -> np.ndarray:
    """Display range: 'percentile' maps [lo, hi] of the log result linearly to [0, 1] (clamped; a flat
    range gives 0.5); 'none' returns I_d = exp(log result) as in the equation."""
    if normalize == "none":
        return np.exp(np.minimum(log_r, np.float32(80.0))).astype(np.float32)
    if hi - lo < RETINEX_FLAT:
        return np.full_like(log_r, 0.5)
    out = (log_r - np.float32(lo)) * np.float32(1.0 / (hi - lo))
    return np.clip(out, 0.0, 1.0).astype(np.float32)


def retinex(rgb: np.ndarray, scales: int = 4, f: float = 0.0, k: float = 0.8, sigma_min: float = 5.0,
            sigma_ratio: float = 3.0, epsilon: float = 1e-4, normalize: str = "percentile",
            clip_low: float = 0.5, clip_high: float = 99.5) -> tuple[np.ndarray, tuple[float, float]]:
    """Rahman's multiscale Retinex (seed equation 10) -> (image, (lo, hi) log range used)."""
    log_r = retinex_log(rgb, scales, f, k, sigma_min, sigma_ratio, epsilon)
    lo, hi = retinex_range(log_r, clip_low, clip_high) if normalize == "percentile" else (0.0, 0.0)
    return retinex_finish(log_r, normalize, lo, hi), (lo, hi)


# ---------------------------------------------------------------------------------------- bloom


def brightness(rgb: np.ndarray) -> np.ndarray:
    """What the bloom threshold compares with: the largest channel."""
    return rgb.max(axis=2)


def smoothstep(e0: float, e1: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - np.float32(e0)) / np.float32(e1 - e0), 0.0, 1.0)
    return t * t * (np.float32(3.0) - np.float32(2.0) * t)


def bright_seed(rgb: np.ndarray, threshold: float, knee: float) -> np.ndarray:
    """The seed's bright pass: rgb * smoothstep(threshold, threshold + knee, brightness); knee 0: a step."""
    br = brightness(rgb)
    wgt = smoothstep(threshold, threshold + knee, br) if knee > 0 else (br > threshold).astype(np.float32)
    return rgb * wgt[..., None]


def bright_soft_knee(rgb: np.ndarray, threshold: float, knee: float) -> np.ndarray:
    """Quadratic soft-knee threshold (Unity/UE): rgb * max(soft, br - t) / br; knee 0: hard threshold."""
    br = brightness(rgb)
    t = np.float32(threshold)
    if knee > 0:
        kn = np.float32(knee)
        soft = np.clip(br - t + kn, 0.0, 2.0 * kn)
        soft = soft * soft * np.float32(1.0 / (4.0 * knee))
        contrib = np.maximum(soft, br - t)
    else:
        contrib = np.maximum(br - t, 0.0)
    return rgb * (contrib / np.maximum(br, np.float32(BRIGHT_EPS)))[..., None]


def bloom_seed(rgb: np.ndarray, threshold: float = 1.0, knee: float = 0.0, intensity: float = 0.5,
               radius: float = 10.0) -> np.ndarray:
    """rgb + intensity * blur(bright_seed(rgb), sigma = radius px): the added energy is intensity
    times the bright part's, because the blur's weights sum to 1 and borders reflect."""
    return rgb + np.float32(intensity) * blur(bright_seed(rgb, threshold, knee), radius)


def down13(img: np.ndarray, karis: bool) -> np.ndarray:
    """Jimenez's 13-tap down-sample (five overlapping 2x2-box groups, weights 1/2 and 4 x 1/8); with
    `karis` each group is weighted by 1 / (1 + luma) (partial Karis average) to tame fireflies."""
    h, w = img.shape[:2]
    h2, w2 = half_size(h, w)
    ys = mirror_index(np.arange(-2, 2 * h2 + 2), h)
    xs = mirror_index(np.arange(-2, 2 * w2 + 2), w)
    p = img[ys][:, xs]
    bx = ((p[:-1, :-1] + p[1:, :-1]) + (p[:-1, 1:] + p[1:, 1:])) * np.float32(0.25)

    def box(oy: int, ox: int) -> np.ndarray:  # 2x2 box starting at source texel (2i + oy, 2j + ox)
        return bx[oy + 2:oy + 2 + 2 * h2:2, ox + 2:ox + 2 + 2 * w2:2]

    q = np.float32(0.25)
    centre = ((box(-1, -1) + box(-1, 1)) + (box(1, -1) + box(1, 1))) * q
    e = box(0, 0)
    corners = [((box(-2, -2) + box(-2, 0)) + (box(0, -2) + e)) * q,
               ((box(-2, 0) + box(-2, 2)) + (e + box(0, 2))) * q,
               ((box(0, -2) + e) + (box(2, -2) + box(2, 0))) * q,
               ((e + box(0, 2)) + (box(2, 0) + box(2, 2))) * q]
    groups = [centre, *corners]
    gw = [np.float32(0.5)] + [np.float32(0.125)] * 4
    if not karis:
        return groups[0] * gw[0] + ((groups[1] + groups[2]) + (groups[3] + groups[4])) * gw[1]
    ws = [g_w / (np.float32(1.0) + luminance(g))[..., None] for g, g_w in zip(groups, gw, strict=True)]
    num = sum(wi * g for wi, g in zip(ws, groups, strict=True))
    return num / sum(ws)


def bloom_levels(h: int, w: int, levels: int) -> int:
    """Down-sample levels actually used: at most until the image is 1x1, at least one."""
    return max(1, min(int(levels), pyramid_depth(h, w)))


def bloom_multiscale_raw(rgb: np.ndarray, threshold: float, knee: float, levels: int, karis: bool
                         ) -> tuple[np.ndarray, np.ndarray]:
    """(bright part, glow): the glow is the mean of the tent-upsampled chain levels, before
    renormalisation."""
    h, w = rgb.shape[:2]
    nlev = bloom_levels(h, w, levels)
    bright = bright_soft_knee(rgb, threshold, knee)
    downs = [down13(bright, karis)]
    for _ in range(nlev - 1):
        downs.append(down13(downs[-1], False))
    up = downs[-1]
    for d in reversed(downs[:-1]):
        up = d + tent_up(up, *d.shape[:2])
    return bright, tent_up(up, h, w) * np.float32(1.0 / nlev)


def energy_factor(bright_sum: float, glow_sum: float) -> float:
    """Scale making the glow's total equal the bright part's (0 when there is no glow)."""
    return bright_sum / glow_sum if glow_sum > 0.0 else 0.0


def bloom_multiscale(rgb: np.ndarray, threshold: float = 1.0, knee: float = 0.5, intensity: float = 0.5,
                     levels: int = 6, karis: bool = True) -> np.ndarray:
    """Modern bloom: soft knee, 13-tap down chain (Karis on the first level), tent up chain summing
    every level, averaged. The glow is then rescaled so its total equals the bright part's: the added
    energy is exactly intensity times the bright energy. Why: at sizes not divisible by 2^levels the
    levels overhang the image and up to ~20% of the glow would be lost, and Karis removes firefly
    energy by design (at divisible sizes without Karis the factor is 1 to float precision)."""
    bright, glow = bloom_multiscale_raw(rgb, threshold, knee, levels, karis)
    factor = energy_factor(float(bright.sum(dtype=np.float64)), float(glow.sum(dtype=np.float64)))
    return rgb + np.float32(intensity * factor) * glow


def bloom(rgb: np.ndarray, method: str, threshold: float, knee: float, intensity: float, radius: float,
          levels: int, karis: bool = True) -> np.ndarray:
    if method == "seed":
        return bloom_seed(rgb, threshold, knee, intensity, radius)
    if method == "multiscale":
        return bloom_multiscale(rgb, threshold, knee, intensity, levels, karis)
    raise ValueError(f"bloom method must be one of {BLOOM_METHODS}, got {method!r}")


def bright_part(rgb: np.ndarray, method: str, threshold: float, knee: float) -> np.ndarray:
    """The part of the image a bloom method spreads (for energy checks)."""
    return bright_seed(rgb, threshold, knee) if method == "seed" else bright_soft_knee(rgb, threshold, knee)


# -------------------------------------------------------------------------------------- display


def display(rgb: np.ndarray, exposure: float = 0.0, transform: str = "srgb", gamma: float = 2.2,
            clamp: bool = False) -> np.ndarray:
    """rgb * 2^exposure, then encoded: 'linear' (none), 'srgb', or 'gamma' (x^(1/gamma))."""
    x = rgb * np.float32(2.0**exposure)
    if transform == "srgb":
        x = srgb_encode(x)
    elif transform == "gamma":
        x = gamma_encode(x, gamma)
    elif transform != "linear":
        raise ValueError(f"display transform must be one of {DISPLAY_TRANSFORMS}, got {transform!r}")
    if clamp:
        x = np.clip(x, 0.0, 1.0)
    return x.astype(np.float32)

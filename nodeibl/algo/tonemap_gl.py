"""The tone-mapping passes on the engine's GL context (same definitions as nodeibl.algo.tonemap).

Functions named `*_tex` take and return textures inside a `GpuPasses` scope so passes can be chained
without read-backs; the array functions (`scurve`, `retinex`, `bloom`, `display`, `blur`) upload,
run and read back. Inputs must already be sanitised RGB (tonemap.sanitize).
"""

from __future__ import annotations

import math

import moderngl
import numpy as np

from . import tonemap as ref
from .blur import MAX_RADIUS, blur_plan, gaussian_half_kernel, half_size
from .gpu_image import GpuPasses

Tex = moderngl.Texture


def _size(tex: Tex) -> tuple[int, int]:
    return tex.size


def _weights(half: np.ndarray) -> np.ndarray:
    out = np.zeros(MAX_RADIUS + 1, np.float32)
    out[: len(half)] = half
    return out


# --------------------------------------------------------------------------------------- blurs


def box_down_tex(g: GpuPasses, tex: Tex) -> Tex:
    w, h = _size(tex)
    h2, w2 = half_size(h, w)
    return g.run("box_down.frag", (w2, h2), {"src": tex})


def gaussian_tex(g: GpuPasses, tex: Tex, sigma: float) -> Tex:
    """Separable Gaussian of `sigma` texels at this level (x then y), reflected borders."""
    half = gaussian_half_kernel(sigma)
    wts = _weights(half)
    r = len(half) - 1
    x = g.run("blur_gauss.frag", _size(tex), {"src": tex}, {"axis": (1, 0), "radius": r, "weights": wts})
    y = g.run("blur_gauss.frag", _size(tex), {"src": x}, {"axis": (0, 1), "radius": r, "weights": wts})
    g.free(x)
    return y


def pyramid_tex(g: GpuPasses, tex: Tex, levels: int) -> list[Tex]:
    out = [tex]
    for _ in range(levels):
        out.append(box_down_tex(g, out[-1]))
    return out


def blurred_level_tex(g: GpuPasses, pyr: list[Tex], sigma: float) -> tuple[Tex, float]:
    """The blurred pyramid level standing for a Gaussian of `sigma` full-res px, and its scale 2^k."""
    w, h = _size(pyr[0])
    k, sk = blur_plan(h, w, sigma)
    return gaussian_tex(g, pyr[k], sk), 2.0**k


def upsample_tex(g: GpuPasses, small: Tex, scale: float, size: tuple[int, int], weight: float = 1.0,
                 base: Tex | None = None) -> Tex:
    texs = {"small": small} if base is None else {"small": small, "base": base}
    return g.run("upsample_add.frag", size, texs, {"scale": float(scale), "up_weight": float(weight)},
                 {"HAS_BASE": int(base is not None), "SAME_SIZE": int(scale == 1.0 and small.size == size)})


def blur_tex(g: GpuPasses, tex: Tex, sigma: float) -> Tex:
    """Pyramid Gaussian (nodeibl.algo.blur.blur) of `sigma` full-res pixels."""
    w, h = _size(tex)
    k, _ = blur_plan(h, w, sigma)
    pyr = pyramid_tex(g, tex, k)
    level, scale = blurred_level_tex(g, pyr, sigma)
    if k == 0:
        return level
    return upsample_tex(g, level, scale, (w, h))


# --------------------------------------------------------------------------------------- passes


def scurve_tex(g: GpuPasses, tex: Tex, n: float, sigma: float, exposure: float = 0.0) -> Tex:
    """S-curve with an already adapted `sigma` (see tonemap.scurve_sigma)."""
    return g.run("scurve.frag", _size(tex), {"src": tex},
                 {"exposure_scale": float(2.0**exposure), "n": float(n),
                  "log_sigma": float(math.log(max(sigma, 1e-38)))})


def display_tex(g: GpuPasses, tex: Tex, exposure: float, transform: str, gamma: float, clamp: bool) -> Tex:
    if transform not in ref.DISPLAY_TRANSFORMS:
        raise ValueError(f"display transform must be one of {ref.DISPLAY_TRANSFORMS}, got {transform!r}")
    return g.run("display.frag", _size(tex), {"src": tex},
                 {"exposure_scale": float(2.0**exposure), "inv_gamma": float(1.0 / gamma),
                  "clamp_output": int(clamp)},
                 {"TRANSFORM": ref.DISPLAY_TRANSFORMS.index(transform)})


def retinex_log_tex(g: GpuPasses, tex: Tex, scales: int, f: float, k: float, sigma_min: float,
                    sigma_ratio: float, epsilon: float) -> Tex:
    w, h = _size(tex)
    sigmas = ref.retinex_sigmas(scales, sigma_min, sigma_ratio)
    depth = max(blur_plan(h, w, s)[0] for s in sigmas)
    pyr = pyramid_tex(g, tex, depth)
    levels = [blurred_level_tex(g, pyr, s) for s in sigmas]
    for t in pyr[1:]:
        g.free(t)
    out = g.run("retinex_log.frag", (w, h), {"src": tex, "blurs": [t for t, _ in levels]},
                {"level_scale": np.array([s for _, s in levels], np.float32),
                 "wn": ref.retinex_weights(scales, f).astype(np.float32), "k": float(k),
                 "eps": float(epsilon)},
                {"SCALES": scales})
    for t, _ in levels:
        g.free(t)
    return out


def retinex_tex(g: GpuPasses, tex: Tex, scales: int = 4, f: float = 0.0, k: float = 0.8,
                sigma_min: float = 5.0, sigma_ratio: float = 3.0, epsilon: float = 1e-4,
                normalize: str = "percentile", clip_low: float = 0.5, clip_high: float = 99.5
                ) -> tuple[Tex, tuple[float, float]]:
    """Retinex; the percentiles come from a strided subsample read back (<= 256^2 texels)."""
    if normalize not in ref.RETINEX_NORMALIZE:
        raise ValueError(f"retinex normalize must be one of {ref.RETINEX_NORMALIZE}, got {normalize!r}")
    w, h = _size(tex)
    log_r = retinex_log_tex(g, tex, scales, f, k, sigma_min, sigma_ratio, epsilon)
    lo = hi = 0.0
    if normalize == "percentile":
        s = ref.retinex_subsample(h, w)
        sub = g.run("retinex_sample.frag", (-(-w // s), -(-h // s)), {"src": log_r}, {"stride": s})
        lo, hi = ref.retinex_range(g.read(sub, 3), clip_low, clip_high)
        g.free(sub)
    flat = hi - lo < ref.RETINEX_FLAT
    out = g.run("retinex_map.frag", (w, h), {"src": log_r},
                {"lo": float(lo), "inv_range": 0.0 if flat else float(1.0 / (hi - lo)), "flat_range": int(flat)},
                {"NORMALIZE": ref.RETINEX_NORMALIZE.index(normalize)})
    g.free(log_r)
    return out, (lo, hi)


def bloom_seed_tex(g: GpuPasses, tex: Tex, threshold: float, knee: float, intensity: float,
                   radius: float) -> Tex:
    w, h = _size(tex)
    bright = g.run("bloom_bright.frag", (w, h), {"src": tex}, {"threshold": float(threshold), "knee": float(knee)})
    k, _ = blur_plan(h, w, radius)
    pyr = pyramid_tex(g, bright, k)
    level, scale = blurred_level_tex(g, pyr, radius)
    for t in pyr:
        g.free(t)
    out = upsample_tex(g, level, scale, (w, h), intensity, base=tex)
    g.free(level)
    return out


def total_tex(g: GpuPasses, tex: Tex, bright: bool = False, threshold: float = 0.0, knee: float = 0.0) -> float:
    """Sum of all RGB texels (of their soft-knee bright part if `bright`): a 2x2-sum pyramid down to
    <= 16x16 texels, read back and summed in float64."""
    src = tex
    first = True
    while first or max(_size(src)) > 16:
        w, h = _size(src)
        h2, w2 = half_size(h, w)
        nxt = g.run("sum_down.frag", (w2, h2), {"src": src}, {"threshold": float(threshold), "knee": float(knee)},
                    {"BRIGHT": int(bright and first)})
        if not first:
            g.free(src)
        src, first = nxt, False
    total = float(g.read(src, 3).sum(dtype=np.float64))
    g.free(src)
    return total


def bloom_multiscale_tex(g: GpuPasses, tex: Tex, threshold: float, knee: float, intensity: float,
                         levels: int, karis: bool = True) -> Tex:
    w, h = _size(tex)
    nlev = ref.bloom_levels(h, w, levels)
    downs: list[Tex] = []
    src = tex
    for i in range(nlev):
        sw, sh = _size(src)
        h2, w2 = half_size(sh, sw)
        src = g.run("bloom_down13.frag", (w2, h2), {"src": src},
                    {"threshold": float(threshold), "knee": float(knee)},
                    {"BRIGHT": int(i == 0), "KARIS": int(i == 0 and karis)})
        downs.append(src)
    up = downs[-1]
    for d in reversed(downs[:-1]):
        nxt = g.run("bloom_up.frag", _size(d), {"small": up, "base": d}, {"up_weight": 1.0}, {"HAS_BASE": 1})
        g.free(up)
        g.free(d)
        up = nxt
    glow = g.run("bloom_up.frag", (w, h), {"small": up}, {"up_weight": float(1.0 / nlev)}, {"HAS_BASE": 0})
    g.free(up)
    factor = ref.energy_factor(total_tex(g, tex, True, threshold, knee), total_tex(g, glow))
    out = upsample_tex(g, glow, 1.0, (w, h), intensity * factor, base=tex)
    g.free(glow)
    return out


def bloom_tex(g: GpuPasses, tex: Tex, method: str, threshold: float, knee: float, intensity: float,
              radius: float, levels: int, karis: bool = True) -> Tex:
    if method == "seed":
        return bloom_seed_tex(g, tex, threshold, knee, intensity, radius)
    if method == "multiscale":
        return bloom_multiscale_tex(g, tex, threshold, knee, intensity, levels, karis)
    raise ValueError(f"bloom method must be one of {ref.BLOOM_METHODS}, got {method!r}")


# ------------------------------------------------------------------------------ array wrappers


def _on_gpu(rgb: np.ndarray, fn, *args, **kwargs) -> np.ndarray:
    with GpuPasses() as g:
        out = fn(g, g.upload(rgb), *args, **kwargs)
        if isinstance(out, tuple):
            out = out[0]
        return g.read(out, 3)


def blur(rgb: np.ndarray, sigma: float) -> np.ndarray:
    return _on_gpu(rgb, blur_tex, sigma)


def scurve(rgb: np.ndarray, n: float, sigma: float, exposure: float = 0.0, adapt: bool = False) -> np.ndarray:
    """GL S-curve; the log-average for `adapt` is a float64 reduction on the CPU (tonemap.scurve_sigma)."""
    return _on_gpu(rgb, scurve_tex, n, ref.scurve_sigma(rgb, sigma, exposure, adapt), exposure)


def display(rgb: np.ndarray, exposure: float = 0.0, transform: str = "srgb", gamma: float = 2.2,
            clamp: bool = False) -> np.ndarray:
    return _on_gpu(rgb, display_tex, exposure, transform, gamma, clamp)


def retinex(rgb: np.ndarray, **params: float | int | str) -> tuple[np.ndarray, tuple[float, float]]:
    with GpuPasses() as g:
        out, rng = retinex_tex(g, g.upload(rgb), **params)  # type: ignore[arg-type]
        return g.read(out, 3), rng


def bloom(rgb: np.ndarray, method: str, threshold: float, knee: float, intensity: float, radius: float,
          levels: int, karis: bool = True) -> np.ndarray:
    return _on_gpu(rgb, bloom_tex, method, threshold, knee, intensity, radius, levels, karis)

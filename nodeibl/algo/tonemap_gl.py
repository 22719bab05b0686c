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
from .blur import blur_plan, gaussian_half_kernel, half_size
from .gpu_image import GpuPasses

Tex = moderngl.Texture


def _size(tex: Tex) -> tuple[int, int]:
    return tex.size


# --------------------------------------------------------------------------------------- blurs


def box_down_tex(g: GpuPasses, tex: Tex, bright_threshold: float | None = None, knee: float = 0.0) -> Tex:
    """Next pyramid level; with `bright_threshold` of the seed bloom's bright part of `tex`."""
    w, h = _size(tex)
    h2, w2 = half_size(h, w)
    if bright_threshold is None:
        return g.run("box_down.frag", (w2, h2), {"src": tex}, defines={"BRIGHT": 0})
    return g.run("box_down.frag", (w2, h2), {"src": tex}, {"threshold": float(bright_threshold), "knee": float(knee)},
                 {"BRIGHT": 1})


def gaussian_tex(g: GpuPasses, tex: Tex, sigma: float) -> Tex:
    """Separable Gaussian of `sigma` texels at this level (x then y), reflected borders."""
    half = gaussian_half_kernel(sigma)
    r = len(half) - 1
    w, h = _size(tex)
    x = g.run("blur_gauss.frag", (w, h), {"src": tex}, {"weights": half},
              {"AXIS": 0, "RADIUS": r, "REFLECT_ONCE": int(r <= w)})
    y = g.run("blur_gauss.frag", (w, h), {"src": x}, {"weights": half},
              {"AXIS": 1, "RADIUS": r, "REFLECT_ONCE": int(r <= h)})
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


def retinex_surrounds_tex(g: GpuPasses, tex: Tex, scales: int, sigma_min: float, sigma_ratio: float
                          ) -> list[tuple[Tex, float]]:
    """The blurred pyramid level (and its scale 2^k) standing for each surround Gaussian G_n."""
    w, h = _size(tex)
    sigmas = ref.retinex_sigmas(scales, sigma_min, sigma_ratio)
    depth = max(blur_plan(h, w, s)[0] for s in sigmas)
    pyr = pyramid_tex(g, tex, depth)
    levels = [blurred_level_tex(g, pyr, s) for s in sigmas]
    for t in pyr[1:]:
        g.free(t)
    return levels


def _retinex_pass(g: GpuPasses, tex: Tex, levels: list[tuple[Tex, float]], size: tuple[int, int], mode: int,
                  f: float, k: float, epsilon: float, **uniforms: float | int) -> Tex:
    scales = len(levels)
    wn = ref.retinex_weights(scales, f).astype(np.float32)
    equal = bool(np.all(wn == wn[0])) and epsilon >= np.finfo(np.float32).tiny
    weights = {"w_equal": float(wn[0])} if equal else {"wn": wn}
    return g.run("retinex_log.frag", size, {"src": tex, "blurs": [t for t, _ in levels]},
                 {"uv_scale": np.array([1.0 / s for _, s in levels], np.float32),
                  "k": float(k), "eps": float(epsilon), **weights, **uniforms},
                 {"SCALES": scales, "MODE": mode, "EQUAL_WEIGHTS": int(equal)},
                 filters={"blurs": "linear"})


def retinex_tex(g: GpuPasses, tex: Tex, scales: int = 4, f: float = 0.0, k: float = 0.8,
                sigma_min: float = 5.0, sigma_ratio: float = 3.0, epsilon: float = 1e-4,
                normalize: str = "percentile", clip_low: float = 0.5, clip_high: float = 99.5
                ) -> tuple[Tex, tuple[float, float]]:
    """Retinex. The percentiles come from the exponent evaluated on a strided subsample (<= 256^2
    texels, read back); the full-resolution pass then computes the exponent and maps it in one go."""
    if normalize not in ref.RETINEX_NORMALIZE:
        raise ValueError(f"retinex normalize must be one of {ref.RETINEX_NORMALIZE}, got {normalize!r}")
    w, h = _size(tex)
    levels = retinex_surrounds_tex(g, tex, scales, sigma_min, sigma_ratio)
    lo = hi = 0.0
    if normalize == "percentile":
        s = ref.retinex_subsample(h, w)
        sub = _retinex_pass(g, tex, levels, (-(-w // s), -(-h // s)), 0, f, k, epsilon, stride=s)
        lo, hi = ref.retinex_range(g.read(sub, 3), clip_low, clip_high)
        g.free(sub)
        flat = hi - lo < ref.RETINEX_FLAT
        out = _retinex_pass(g, tex, levels, (w, h), 1, f, k, epsilon, lo=float(lo),
                            inv_range=0.0 if flat else float(1.0 / (hi - lo)), flat_range=int(flat))
    else:
        out = _retinex_pass(g, tex, levels, (w, h), 2, f, k, epsilon)
    for t, _ in levels:
        g.free(t)
    return out, (lo, hi)


def bloom_seed_tex(g: GpuPasses, tex: Tex, threshold: float, knee: float, intensity: float,
                   radius: float) -> Tex:
    """The bright pass is fused into the first box down-sample (no full-resolution bright image) unless the
    radius is blurred at full resolution."""
    w, h = _size(tex)
    k, _ = blur_plan(h, w, radius)
    if k == 0:
        bright = g.run("bloom_bright.frag", (w, h), {"src": tex}, {"threshold": float(threshold), "knee": float(knee)})
        pyr = [bright]
    else:
        pyr = [tex, box_down_tex(g, tex, threshold, knee)]
        for _ in range(k - 1):
            pyr.append(box_down_tex(g, pyr[-1]))
    level, scale = blurred_level_tex(g, pyr, radius)
    for t in pyr if k == 0 else pyr[1:]:
        g.free(t)
    out = upsample_tex(g, level, scale, (w, h), intensity, base=tex)
    g.free(level)
    return out


def bloom_sums_tex(g: GpuPasses, first: Tex, up: Tex, size: tuple[int, int]) -> Tex:
    """1x1 texture (r: bright part's total, g: total of tent(up) at `size`): 2x2-sum passes down to one
    texel (pairwise float32 sums), so the energy rescale needs no read-back."""
    w, h = _size(first)
    h2, w2 = half_size(h, w)
    src = g.run("bloom_sums.frag", (w2, h2), {"level": first, "up": up}, {"out_size": size})
    while _size(src) != (1, 1):
        w, h = _size(src)
        h2, w2 = half_size(h, w)
        nxt = g.run("sum_down.frag", (w2, h2), {"src": src})
        g.free(src)
        src = nxt
    return src


def down13_tex(g: GpuPasses, src: Tex, bright: bool, threshold: float, knee: float, karis: bool) -> Tex:
    """One 13-tap down-sample: the even and odd 2x2-box grids in one pass (shaders/bloom_boxes.frag),
    then their combination (shaders/bloom_down13.frag); 9 + 13 taps per output instead of 36."""
    sw, sh = _size(src)
    h2, w2 = half_size(sh, sw)
    even, odd = g.run_multi("bloom_boxes.frag", (w2 + 2, h2 + 2), 2, {"src": src},
                            {"threshold": float(threshold), "knee": float(knee)}, {"BRIGHT": int(bright)})
    out = g.run("bloom_down13.frag", (w2, h2), {"even": even, "odd": odd}, None,
                {"BRIGHT": int(bright), "KARIS": int(bright and karis)})
    g.free(even)
    g.free(odd)
    return out


def tent_up_tex(g: GpuPasses, small: Tex, base: Tex, sums: Tex | None = None, intensity: float = 1.0) -> Tex:
    """base + tent(small) at base's size, x half then y half (shaders/bloom_up_rows.frag, bloom_up.frag);
    with `sums` the tent is scaled by intensity * bright / W (the final step)."""
    w, h = _size(base)
    final = sums is not None
    texs = {"small": small, "sums": sums} if final else {"small": small}
    rows = g.run("bloom_up_rows.frag", (w, _size(small)[1]), texs, {"intensity": float(intensity)},
                 {"FINAL": int(final)})
    out = g.run("bloom_up.frag", (w, h), {"rows": rows, "base": base}, {"up_weight": 1.0}, {"FINAL": int(final)})
    g.free(rows)
    return out


def bloom_multiscale_tex(g: GpuPasses, tex: Tex, threshold: float, knee: float, intensity: float,
                         levels: int, karis: bool = True) -> Tex:
    """The first down-sample applies the bright pass and also writes the bright part's box sums; the up
    chain stops at the first level, and one full-resolution step adds tent(up) * intensity * bright / W."""
    w, h = _size(tex)
    nlev = ref.bloom_levels(h, w, levels)
    downs: list[Tex] = []
    src = tex
    for i in range(nlev):
        src = down13_tex(g, src, i == 0, threshold, knee, karis)
        downs.append(src)
    up = downs[-1]
    for d in reversed(downs[1:-1] if nlev > 1 else []):
        nxt = tent_up_tex(g, up, d)
        g.free(up)
        g.free(d)
        up = nxt
    first = downs[0]
    if nlev > 1:
        nxt = tent_up_tex(g, up, first)
        g.free(up)
        up = nxt
    sums = bloom_sums_tex(g, first, up, (w, h))
    if up is not first:
        g.free(first)
    out = tent_up_tex(g, up, tex, sums, intensity)
    g.free(up)
    g.free(sums)
    return out


def bloom_tex(g: GpuPasses, tex: Tex, method: str, threshold: float, knee: float, intensity: float,
              radius: float, levels: int, karis: bool = True) -> Tex:
    if method == "seed":
        return bloom_seed_tex(g, tex, threshold, knee, intensity, radius)
    if method == "multiscale":
        return bloom_multiscale_tex(g, tex, threshold, knee, intensity, levels, karis)
    raise ValueError(f"bloom method must be one of {ref.BLOOM_METHODS}, got {method!r}")


# ------------------------------------------------------------------------------ array wrappers


def _on_gpu(rgb: np.ndarray, fn, *args, read_channels: int = 3, **kwargs) -> np.ndarray:
    with GpuPasses() as g:
        out = fn(g, g.upload(rgb), *args, **kwargs)
        if isinstance(out, tuple):
            out = out[0]
        return g.read(out, read_channels)


BAND_TEXELS = 1 << 21
"""Per-texel passes run in bands of about this many texels (whole rows): 2 Mpx is a 1024² image in
one go, an 8192x4096 probe in 16 bands. Why: the GL copies of a whole 8K image (an upload, an RGBA
target) were 2.3x the image on top of input and output; a band's fit the textures kept between
scopes (gpu_image.KEEP_BYTES), so the bands reuse them."""


def pointwise(src: np.ndarray, fn, *args, read_channels: int = 3) -> np.ndarray:
    """`fn(g, texture, *args)` (a pass reading each texel's .rgb only) over `src` band by band, read back
    straight into the result's rows: the numbers are those of one whole-image pass."""
    h, w = src.shape[:2]
    out = np.empty((h, w, read_channels), np.float32)
    rows = max(1, BAND_TEXELS // max(w, 1))
    for r0 in range(0, h, rows):
        with GpuPasses() as g:
            band = g.upload(np.ascontiguousarray(src[r0:r0 + rows]))
            g.read(fn(g, band, *args), read_channels, out=out[r0:r0 + rows])
    return out


def blur(rgb: np.ndarray, sigma: float) -> np.ndarray:
    return _on_gpu(rgb, blur_tex, sigma)


def scurve(rgb: np.ndarray, n: float, sigma: float, exposure: float = 0.0, adapt: bool = False,
           read_channels: int = 3) -> np.ndarray:
    """GL S-curve; the log-average for `adapt` is a float64 reduction on the CPU (tonemap.scurve_sigma).
    `rgb` may have a 4th channel (ignored: the pass reads .rgb); `read_channels` 4 reads RGBA back
    (alpha undefined, for the caller to fill) because a 3-channel read-back converts on llvmpipe."""
    return pointwise(rgb, scurve_tex, n, ref.scurve_sigma(rgb, sigma, exposure, adapt), exposure,
                     read_channels=read_channels)


def display(rgb: np.ndarray, exposure: float = 0.0, transform: str = "srgb", gamma: float = 2.2,
            clamp: bool = False, read_channels: int = 3) -> np.ndarray:
    """GL display transform; `rgb` and `read_channels` as for `scurve`."""
    return pointwise(rgb, display_tex, exposure, transform, gamma, clamp, read_channels=read_channels)


def retinex(rgb: np.ndarray, **params: float | int | str) -> tuple[np.ndarray, tuple[float, float]]:
    with GpuPasses() as g:
        out, rng = retinex_tex(g, g.upload(rgb), **params)  # type: ignore[arg-type]
        return g.read(out, 3), rng


def bloom(rgb: np.ndarray, method: str, threshold: float, knee: float, intensity: float, radius: float,
          levels: int, karis: bool = True, read_channels: int = 3) -> np.ndarray:
    """GL bloom. Every pass reads only .rgb of the input, so `rgb` may have a 4th channel (ignored) and
    `read_channels` 4 reads RGBA back (alpha undefined), as for `scurve`: on a 1024^2 render the RGB
    slice copy, the 3-channel read-back and putting alpha back cost a third of the node."""
    return _on_gpu(rgb, bloom_tex, method, threshold, knee, intensity, radius, levels, karis,
                   read_channels=read_channels)

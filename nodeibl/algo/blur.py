"""Fast wide blurs on float images: a box pyramid, a short separable Gaussian, bilinear upsampling.

Why a pyramid: Retinex surrounds and bloom need sigmas of tens to hundreds of pixels; a direct
kernel costs O(sigma) per pixel per axis (too slow on llvmpipe and in numpy). `blur` instead blurs
at the coarsest box-pyramid level where the remaining sigma is still >= SIGMA_LEVEL_MIN texels and
bilinearly upsamples the result, which costs O(1) per output pixel. The GL passes
(shaders/box_down.frag, blur_gauss.frag, upsample_add.frag) implement exactly these definitions,
so this module is their reference.

Borders: every index is reflected half-sample symmetrically (like GL_MIRRORED_REPEAT), so nothing
outside the image is ever read, and a symmetric kernel keeps the image's total energy.
Images are (H, W, C) float32; level j of the pyramid has size ceil(H / 2^j) x ceil(W / 2^j).
"""

from __future__ import annotations

import math

import numpy as np

SIGMA_LEVEL_MIN = 2.0
"""Smallest Gaussian sigma (in level texels) `blur` runs at a coarse level; below it goes one level finer."""
MAX_RADIUS = 64
"""Longest half-kernel (taps each side) of the separable Gaussian; the GL shader has this array size."""


def mirror_index(i: np.ndarray, n: int) -> np.ndarray:
    """Reflect integer indices into [0, n): ... 1 0 | 0 1 ... n-1 | n-1 n-2 ... (period 2n)."""
    i = np.where(i < 0, -1 - i, i)
    m = i % (2 * n)
    return np.where(m >= n, 2 * n - 1 - m, m)


def half_size(h: int, w: int) -> tuple[int, int]:
    """Size of the next pyramid level (ceil halves, never below 1)."""
    return max(1, (h + 1) // 2), max(1, (w + 1) // 2)


def pyramid_depth(h: int, w: int) -> int:
    """Number of halvings until the level is 1x1."""
    n = 0
    while h > 1 or w > 1:
        h, w = half_size(h, w)
        n += 1
    return n


def box_down(img: np.ndarray) -> np.ndarray:
    """2x2 box average into the next level; the odd last row/column is reflected (= repeated)."""
    h, w = img.shape[:2]
    h2, w2 = half_size(h, w)
    ys = mirror_index(np.arange(2 * h2), h)
    xs = mirror_index(np.arange(2 * w2), w)
    a = img[ys][:, xs]
    return ((a[0::2, 0::2] + a[1::2, 0::2]) + (a[0::2, 1::2] + a[1::2, 1::2])) * np.float32(0.25)


def box_pyramid(img: np.ndarray, levels: int) -> list[np.ndarray]:
    """[img, level 1, ..., level `levels`]."""
    out = [np.ascontiguousarray(img, dtype=np.float32)]
    for _ in range(levels):
        out.append(box_down(out[-1]))
    return out


def blur_plan(h: int, w: int, sigma: float) -> tuple[int, float]:
    """(level k, sigma in level-k texels) that together approximate a Gaussian of `sigma` full-res pixels.

    The box chain to level k adds variance (4^k - 1)/12 and the bilinear upsample by s = 2^k adds
    s^2/6 (a tent of half-width s); the Gaussian at level k supplies the rest.
    """
    if sigma <= 0.0:
        return 0, 0.0
    k = int(math.floor(math.log2(sigma / SIGMA_LEVEL_MIN))) if sigma > SIGMA_LEVEL_MIN else 0
    k = min(max(k, 0), pyramid_depth(h, w))
    s = 2.0**k
    var = sigma * sigma - (4.0**k - 1.0) / 12.0 - (s * s / 6.0 if k > 0 else 0.0)
    return k, math.sqrt(max(var, 0.0)) / s


def gaussian_half_kernel(sigma: float) -> np.ndarray:
    """Normalised weights w[0..r] of a symmetric kernel (w[0] is the centre), float32, r <= MAX_RADIUS."""
    if sigma < 1e-3:
        return np.ones(1, np.float32)
    r = min(int(math.ceil(4.0 * sigma)), MAX_RADIUS)
    x = np.arange(r + 1, dtype=np.float64)
    g = np.exp(-0.5 * (x / sigma) ** 2)
    g /= g[0] + 2.0 * g[1:].sum()
    return g.astype(np.float32)


def gauss_1d(img: np.ndarray, half: np.ndarray, axis: int) -> np.ndarray:
    """Separable Gaussian along one axis (0 = rows/y, 1 = columns/x) with reflected borders."""
    r = len(half) - 1
    if r == 0:
        return img.copy()
    n = img.shape[axis]
    idx = mirror_index(np.arange(-r, n + r), n)
    p = np.take(img, idx, axis=axis)

    def sl(a: int) -> np.ndarray:
        return p[a:a + n] if axis == 0 else p[:, a:a + n]

    out = sl(r) * half[0]
    for j in range(1, r + 1):
        out += (sl(r - j) + sl(r + j)) * half[j]
    return out


def gaussian_blur(img: np.ndarray, sigma: float) -> np.ndarray:
    """Direct separable Gaussian (x then y) of `sigma` texels at this resolution."""
    half = gaussian_half_kernel(sigma)
    return gauss_1d(gauss_1d(img, half, 1), half, 0)


def _lerp_axis(img: np.ndarray, coords: np.ndarray, axis: int) -> np.ndarray:
    """Linear interpolation along `axis` at texel-index coordinates (clamped to the level)."""
    n = img.shape[axis]
    c = np.clip(coords, 0.0, n - 1).astype(np.float32)
    i0 = np.floor(c).astype(np.int64)
    i1 = np.minimum(i0 + 1, n - 1)
    t = (c - i0).astype(np.float32)
    a = np.take(img, i0, axis=axis)
    b = np.take(img, i1, axis=axis)
    shape = [1] * img.ndim
    shape[axis] = len(coords)
    t = t.reshape(shape)
    return a * (np.float32(1.0) - t) + b * t


def level_coords(n_out: int, scale: float, offset: float = 0.0) -> np.ndarray:
    """Texel-index coordinates in a level `scale` times coarser of the n_out output texel centres."""
    return ((np.arange(n_out, dtype=np.float32) + np.float32(0.5)) / np.float32(scale)
            - np.float32(0.5) + np.float32(offset))


def bilinear_up(img: np.ndarray, h: int, w: int, scale: float) -> np.ndarray:
    """Bilinear upsample of a level `scale` times coarser to (h, w) (x then y, coordinates clamped)."""
    if scale == 1.0 and img.shape[:2] == (h, w):
        return img.copy()
    a = _lerp_axis(img, level_coords(w, scale), 1)
    return _lerp_axis(a, level_coords(h, scale), 0)


def tent_up(img: np.ndarray, h: int, w: int) -> np.ndarray:
    """3x3 tent of bilinear taps one destination texel apart, upsampling a level 2x coarser to (h, w).

    This is the multiscale bloom's up-sample filter (Jimenez 2014): weights (1 2 1)x(1 2 1)/16.
    """

    def axis_pass(a: np.ndarray, n: int, axis: int) -> np.ndarray:
        taps = [_lerp_axis(a, level_coords(n, 2.0, d), axis) for d in (-0.5, 0.0, 0.5)]
        return (taps[0] + taps[2]) * np.float32(0.25) + taps[1] * np.float32(0.5)

    return axis_pass(axis_pass(img, w, 1), h, 0)


def blur(img: np.ndarray, sigma: float, pyramid: list[np.ndarray] | None = None) -> np.ndarray:
    """Gaussian-like blur of `sigma` full-res pixels in O(1) per pixel (see `blur_plan`).

    `pyramid` (from `box_pyramid`) may be passed to share the box levels between several sigmas.
    """
    h, w = img.shape[:2]
    k, sk = blur_plan(h, w, sigma)
    if pyramid is None or len(pyramid) <= k:
        pyramid = box_pyramid(img, k)
    level = gaussian_blur(pyramid[k], sk)
    if k == 0:
        return level
    return bilinear_up(level, h, w, 2.0**k)

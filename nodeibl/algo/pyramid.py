"""Energy-preserving lat-long pyramid: how every node that reads a big probe minifies it.

A lat-long pixel's solid angle depends on its row only, so a k x k block's mean radiance weighted by
solid angle is a per-row weighted mean of rows followed by a plain mean of columns; its solid angle
is the block's sum. The reduced image is again a lat-long map (rows uniform in polar angle), so
every lat-long routine accepts it, and sum L dw over the map is unchanged (to float32 rounding).

One pass over the input (row bands on a few threads, each band a batched BLAS product) makes a
level that MedianCut's overlay, its irradiance check and the statistics read instead of the
full-size image, so their cost follows their output, not the probe.

CrossToCube's `area` filter is `splat_latlong`: the exact solid-angle box average (each source
pixel into the texel containing its centre), computed in one banded O(input) pass from separable
tables and per-row runs instead of a direction per pixel. A block-reduced level is not used there:
splatting or bilinear-sampling a reduced level differs from the exact average by 2 % to over 10 %
relative RMS on the real probes (their small bright lights land in the neighbouring texel or between the
samples), while the exact pass costs about one reduction more. Each band adds its runs into float64
totals over its own short range of texels (`_polar_rank`), so the pass allocates nothing the size of
its runs and ends with one gather, not a serial bincount over every run.
"""

from __future__ import annotations

import threading

import numpy as np

from . import kernels
from .cube_conventions import (
    _face_directions,
    _texel_solid_angles,
    direction_to_latlong_uv,
    face_directions,
    latlong_directions,
)
from .cube_sample import _pool, resample_cube, sample_latlong

_BAND_BYTES = 8 << 20  # rows of input per task: ~8 MiB, so a band's product stays in cache


def row_solid_angles(height: int, width: int) -> np.ndarray:
    """(height,) exact solid angle of one pixel of each lat-long row."""
    edges = np.cos(np.linspace(0.0, np.pi, height + 1))
    return (edges[:-1] - edges[1:]) * (2.0 * np.pi / width)


def block_factor(width: int, height: int, want: int) -> int:
    """The largest k <= want dividing both sides (so every block is k x k pixels)."""
    for k in range(max(1, int(want)), 0, -1):
        if width % k == 0 and height % k == 0:
            return k
    return 1


def block_row_weights(height: int, width: int, k: int) -> np.ndarray:
    """(height,) float32 weights of `reduce_latlong`'s k-level: each block's row solid angles
    normalised to sum 1/k (so they include the 1/k column mean)."""
    rw = row_solid_angles(height, width).reshape(height // k, k)
    return (rw / rw.sum(axis=1, keepdims=True) / k).astype(np.float32).ravel()


def reduce_latlong(image: np.ndarray, k: int) -> np.ndarray:
    """(H/k, W/k, C) float32 solid-angle-weighted k x k block means of a lat-long image (H, W, C).

    k must divide H and W. Row weights are the exact per-row solid angles, normalised per block,
    so a constant map stays constant and sum L dw is preserved.
    """
    image = np.asarray(image)
    if image.ndim == 2:
        image = image[:, :, None]
    h, w, c = image.shape
    if k < 1 or h % k or w % k:
        raise ValueError(f"block size {k} must divide the image size {w}x{h}")
    if k == 1:
        return np.ascontiguousarray(image, dtype=np.float32)
    ho, wo = h // k, w // k
    rw = block_row_weights(h, w, k).reshape(ho, k)
    if kernels.available() and image.dtype == np.float32 and image.flags.c_contiguous:
        return kernels.reduce_latlong(image, k, rw.ravel())
    out = np.empty((ho, wo, c), np.float32)
    band = max(1, _BAND_BYTES // max(1, k * w * c * 4))
    starts = list(range(0, ho, band))

    def work(r0: int) -> None:
        r1 = min(r0 + band, ho)
        # a band at a time: a strided view (RGB of RGBA) or float16 is copied one band, not whole
        src = np.ascontiguousarray(image[r0 * k:r1 * k], dtype=np.float32).reshape(r1 - r0, k, w * c)
        rows = np.matmul(rw[r0:r1, None, :], src)  # (B, 1, W*C)
        np.sum(rows.reshape(r1 - r0, wo, k, c), axis=2, out=out[r0:r1])

    if len(starts) == 1:
        work(0)
    else:
        list(_pool().map(work, starts))
    return out


class _IndexTables:
    """Per-column and per-row tables of `_texel_index` for one (width, height, face size)."""

    def __init__(self, w: int, h: int, n: int) -> None:
        phi = (2.0 * (np.arange(w) + 0.5) / w - 1.0) * np.pi
        theta = (np.arange(h) + 0.5) / h * np.pi
        a, b = np.sin(phi), -np.cos(phi)  # x and z over sin(theta)
        use_x = np.abs(a) >= np.abs(b)
        m = np.where(use_x, np.abs(a), np.abs(b))
        face = np.where(use_x, np.where(a >= 0, 0, 1), np.where(b >= 0, 4, 5))
        sc = np.select([face == 0, face == 1, face == 4], [-b, b, a], default=-a) / m
        col = np.clip(np.floor((0.5 + 0.5 * sc) * n), 0, n - 1)
        self.n = n
        self.side_base = ((face * n) * n + col).astype(np.int32)
        self.m = m
        self.g = (0.5 * n / m).astype(np.float32)  # t*n = n/2 - cot * g
        self.na, self.nb = (0.5 * n * a).astype(np.float32), (0.5 * n * b).astype(np.float32)
        self.cot = np.cos(theta) / np.sin(theta)
        self.tan = np.sin(theta) / np.maximum(np.abs(np.cos(theta)), 1e-300)
        self.m_min, self.m_max = float(m.min()), float(m.max())


def _texel_index(tab: _IndexTables, r0: int, r1: int) -> np.ndarray:
    """(r1 - r0, w) int32 flat texel index (face*n + row)*n + col of lat-long pixel centres.

    Separable: x = sin(theta) sin(phi), y = cos(theta), z = -sin(theta) cos(phi). On the four side
    faces the face and the column depend on phi only and t = 1/2 - cot(theta) / (2 max(|sin phi|,
    |cos phi|)); a pixel is on a cap where |cot theta| exceeds that max. So a row costs a few
    float32 vector operations instead of a general direction -> face lookup. Agrees with
    `cubemap.direction_to_face_st` except on exact ties and texel edges within float32 rounding.
    """
    n = tab.n
    w = len(tab.side_base)
    out = np.empty((r1 - r0, w), np.int32)
    tn = np.empty(w, np.float32)
    for k, i in enumerate(range(r0, r1)):
        cot = tab.cot[i]
        row = out[k]
        if abs(cot) < tab.m_max:  # some side-face pixels
            np.multiply(tab.g, np.float32(-cot), out=tn)
            tn += np.float32(n / 2)
            np.maximum(tn, 0, out=tn)
            np.copyto(row, tn, casting="unsafe")
            np.minimum(row, n - 1, out=row)
            row *= n
            row += tab.side_base
        if abs(cot) > tab.m_min:  # some cap pixels
            cap = slice(None) if abs(cot) >= tab.m_max else np.abs(cot) > tab.m
            up = cot > 0
            tan = np.float32(tab.tan[i])
            cs = np.floor(tab.na[cap] * tan + np.float32(n / 2))
            rs = np.floor(tab.nb[cap] * (tan if up else -tan) + np.float32(n / 2))
            cs = np.clip(cs, 0, n - 1).astype(np.int32)
            rs = np.clip(rs, 0, n - 1).astype(np.int32)
            row[cap] = ((2 if up else 3) * n + rs) * n + cs
    return out


_SPLAT_BAND = 1 << 18  # pixels per task


def _polar_rank(n: int, h: int) -> np.ndarray:
    """(6 n n,) int32 position of each texel in an order by the lat-long row of its centre.

    Why: a band of lat-long rows lands in texels whose centres lie in about the same rows, so in
    this order a band's texels are one short contiguous range, and the band is accumulated with a
    bincount over that range only (no array the size of the cube per band, no global pass over
    every run at the end). Any order would be exact; this one keeps the ranges short."""
    y = _face_directions(n, np.float32)[..., 1].ravel()
    key = (np.arccos(np.clip(y, -1.0, 1.0)) * np.float32(h / np.pi)).astype(np.int32)
    perm = np.argsort(key, kind="stable")
    rank = np.empty(perm.size, np.int32)
    rank[perm] = np.arange(perm.size, dtype=np.int32)
    return rank


def splat_latlong(image: np.ndarray, size: int, progress=None) -> np.ndarray:
    """Exact `area` splat of a lat-long (H, W, C) into faces (6, size, size, C): each pixel, weighted
    by its solid angle, into the texel containing its centre; texels that got none are bilinear.

    The same result as `cubemap.latlong_to_cube_exact` (to float rounding) in one banded pass over
    the input, on a few threads: per band of rows the texel index comes from separable tables
    (`_texel_index`), runs of a row's consecutive pixels in one texel are summed with one reduceat
    over all channels, and the runs are added (float64, one bincount per channel) over the band's
    short range of texels in `_polar_rank` order into float64 totals. With the compiled kernels
    built (`kernels.splat_faces`), the same per-pixel texel choice runs in C, a face per task.
    `progress(fraction)` is called in this thread as bands (faces) complete; an exception it raises
    (a cancel) stops the pass.
    """
    image = np.asarray(image)
    if image.ndim == 2:
        image = image[:, :, None]
    h, w, c = image.shape
    n = int(size)
    tab = _IndexTables(w, h, n)
    rows = row_solid_angles(h, w)
    if kernels.available() and image.dtype == np.float32 and image.flags.c_contiguous:  # else: bands, no copy
        out, empty = kernels.splat_faces(image, n, tab, rows, progress)
        if empty.any():
            flat = out.reshape(-1, c)
            dirs = face_directions(n, np.float32).reshape(-1, 3)[empty]
            flat[empty] = sample_few(np.asarray(image, np.float32), dirs)
        return out
    count = 6 * n * n
    rank = _polar_rank(n, h)
    band = max(1, _SPLAT_BAND // w)
    totals = np.zeros((c + 1, count), np.float64)  # [weight, weighted channel sums...] in rank order
    lock = threading.Lock()

    stop = threading.Event()  # set when progress raises: queued bands then return at once

    def work(r0: int) -> None:
        if stop.is_set():
            return
        r1 = min(r0 + band, h)
        index = _texel_index(tab, r0, r1).ravel()
        change = np.empty(index.size, bool)
        change[0] = True
        np.not_equal(index[1:], index[:-1], out=change[1:])
        change[::w] = True  # runs stay within a row (one solid angle per row)
        starts = np.flatnonzero(change)
        px = image[r0:r1].reshape(-1, c)
        if px.dtype != np.float32:
            px = px.astype(np.float32)
        sums = np.add.reduceat(px, starts, axis=0)
        run_w = rows[r0 + starts // w]
        where = rank[index[starts]]
        lo = int(where.min())
        where -= lo
        span = int(where.max()) + 1
        part = np.empty((c + 1, span), np.float64)
        part[0] = np.bincount(where, weights=np.diff(np.append(starts, index.size)) * run_w, minlength=span)
        for ch in range(c):
            part[ch + 1] = np.bincount(where, weights=sums[:, ch] * run_w, minlength=span)
        with lock:
            totals[:, lo:lo + span] += part

    starts = range(0, h, band)
    try:
        for i, _ in enumerate(map(work, starts) if len(starts) == 1 else _pool().map(work, starts)):
            if progress is not None:
                progress((i + 1) / len(starts))
    except BaseException:
        stop.set()
        raise
    den = totals[0][rank]
    out = np.empty((count, c), np.float32)
    with np.errstate(invalid="ignore", divide="ignore"):
        for ch in range(c):
            out[:, ch] = totals[ch + 1][rank] / den
    empty = den <= 0
    if empty.any():
        dirs = face_directions(n, np.float32).reshape(-1, 3)[empty]
        out[empty] = sample_few(np.asarray(image, np.float32), dirs)
    return out.reshape(6, n, n, c)


def sample_few(image: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Bilinear lat-long lookup (wraps in u, clamps at the poles) for a few directions (K, 3): no
    padded copy of the whole image, unlike `cubemap.sample_latlong`."""
    h, w, _ = image.shape
    u, v = direction_to_latlong_uv(dirs)
    x = np.asarray(u) * w - 0.5
    y = np.asarray(v) * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    c0, c1 = x0.astype(np.int64) % w, (x0.astype(np.int64) + 1) % w
    r0, r1 = np.clip(y0.astype(np.int64), 0, h - 1), np.clip(y0.astype(np.int64) + 1, 0, h - 1)
    top = image[r0, c0] * (1 - fx) + image[r0, c1] * fx
    bottom = image[r1, c0] * (1 - fx) + image[r1, c1] * fx
    return (top * (1 - fy) + bottom * fy).astype(np.float32)


def area_to_cube(image: np.ndarray, size: int, progress=None) -> np.ndarray:
    """CrossToCube's `area` filter: the exact solid-angle splat (`splat_latlong`)."""
    return splat_latlong(image, size, progress)


def width_factor(width: int, height: int, max_width: int) -> int | None:
    """`reduce_to_width`'s block factor: 1 when the image is narrow enough, the smallest k >= W /
    max_width dividing both sides within 2x of it, or None (then it resamples)."""
    if width <= max_width:
        return 1
    want = -(-width // max_width)
    return next((k for k in range(want, 2 * want + 1) if width % k == 0 and height % k == 0), None)


def reduce_to_width(image: np.ndarray, max_width: int) -> tuple[np.ndarray, float]:
    """A copy of a lat-long at most `max_width` wide, and its scale (its width over the image's).

    Normally a pyramid level: the smallest block factor k >= W / max_width that divides both sides
    (scale 1/k). When no such k is within 2x of W / max_width (awkward sizes, e.g. a prime height),
    the image is bilinearly resampled to max_width x max_width/2 instead (display use only).
    """
    image = np.asarray(image)
    h, w = image.shape[:2]
    k = width_factor(w, h, max_width)
    if k == 1:
        return image, 1.0
    if k is not None:
        return reduce_latlong(image, k), 1.0 / k
    width = max(2, int(max_width) - int(max_width) % 2)
    dirs = latlong_directions(width, width // 2, np.float32)
    return sample_latlong(image, dirs).astype(np.float32), width / w


def reduce_cube(faces: np.ndarray, size: int) -> np.ndarray:
    """Cube (6, n, n, C) -> (6, size, size, C) float32 solid-angle-weighted block means when size
    divides n (one float32 pass: what the statistics read), else `cubemap.resample_cube` `area`."""
    faces = np.asarray(faces)
    n = faces.shape[1]
    if size >= n:
        return np.asarray(faces, np.float32)
    if n % size:
        return resample_cube(faces, size, "area").astype(np.float32)
    k = n // size
    wts = _texel_solid_angles(n)[0].astype(np.float32)
    c = faces.shape[3]
    num = (faces * wts[None, :, :, None]).reshape(6, size, k, size, k, c).sum(axis=(2, 4))
    den = wts.reshape(size, k, size, k).sum(axis=(1, 3))
    return (num / den[None, :, :, None]).astype(np.float32)

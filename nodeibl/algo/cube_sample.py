"""Sampling of cube maps and lat-long images: seamless bilinear taps, the threaded gather, the
area (box) splat and cube-to-cube resampling; the filter names and the `auto` rule.

`bilinear_gather` is the one inner loop every resampling shares; the plans here give it a base index
and weights into a padded copy of the source (`pad_faces`, `pad_latlong`).
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor
from functools import lru_cache

import numpy as np

from .cube_conventions import (
    _FACE_TABLE,
    _texel_centres,
    direction_to_face_st,
    direction_to_latlong_uv,
    face_directions,
    face_point,
    texel_solid_angles,
)

FILTERS = ("nearest", "bilinear")


@lru_cache(maxsize=8)
def _border_table(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where each border texel of a 1-texel padded face comes from (seamless filtering).

    Returns (face, row, col) source indices, each (6, n+2, n+2) int; the four corners are -1 (they
    are the average of the three texels meeting at the cube corner, as GL/D3D seamless filtering does).
    A border texel at (row -1, col j) of face A is the texel of the neighbouring face that touches the
    shared edge at the same position along it: found by projecting the edge point onto the neighbour.
    """
    m = n + 2
    src_f = np.full((6, m, m), -1, np.int64)
    src_r = np.full((6, m, m), -1, np.int64)
    src_c = np.full((6, m, m), -1, np.int64)
    idx = np.arange(n)
    for f in range(6):
        src_f[f, 1:-1, 1:-1] = f
        src_r[f, 1:-1, 1:-1] = idx[:, None]
        src_c[f, 1:-1, 1:-1] = idx[None, :]
        centres = _texel_centres(n)
        edges = (  # (rows, cols of the padded border, sc, tc of the edge point)
            (np.zeros(n, int), idx + 1, centres, np.full(n, -1.0)),  # row -1: t = 0 edge
            (np.full(n, m - 1), idx + 1, centres, np.full(n, 1.0)),  # row n
            (idx + 1, np.zeros(n, int), np.full(n, -1.0), centres),  # col -1
            (idx + 1, np.full(n, m - 1), np.full(n, 1.0), centres),  # col n
        )
        major = _FACE_TABLE[f][0]
        for rows, cols, sc, tc in edges:
            p = face_point(f, sc, tc)  # on the edge: two coordinates are +-1
            # the neighbour's axis is the other coordinate at +-1 (not this face's major axis)
            other = [a for a in range(3) if a != major and np.all(np.abs(np.abs(p[:, a]) - 1) < 1e-12)]
            a = other[0]
            sign = np.sign(p[0, a])
            g = [k for k in range(6) if _FACE_TABLE[k][0] == a and _FACE_TABLE[k][1] == sign][0]
            _, gs, gt = _project(g, p)
            src_f[f, rows, cols] = g
            src_c[f, rows, cols] = np.clip(np.floor(gs * n), 0, n - 1).astype(np.int64)
            src_r[f, rows, cols] = np.clip(np.floor(gt * n), 0, n - 1).astype(np.int64)
    return src_f, src_r, src_c


def _project(face: int, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """s, t of points p (..., 3) on a given face (no face selection)."""
    major, _, (sa, ss), (ta, ts) = _FACE_TABLE[face]
    ma = np.abs(p[..., major])
    return np.full(p.shape[:-1], face), ss * p[..., sa] / ma * 0.5 + 0.5, ts * p[..., ta] / ma * 0.5 + 0.5


def pad_faces(faces: np.ndarray) -> np.ndarray:
    """(6, n+2, n+2, C): every face with a one-texel border taken from its neighbours (seamless)."""
    faces = np.asarray(faces)
    n = faces.shape[1]
    sf, sr, sc = _border_table(n)
    corner = sf < 0
    out = faces[np.where(corner, 0, sf), np.where(corner, 0, sr), np.where(corner, 0, sc)]
    m = n + 2
    for r, c, dr, dc in ((0, 0, 1, 1), (0, m - 1, 1, -1), (m - 1, 0, -1, 1), (m - 1, m - 1, -1, -1)):
        out[:, r, c] = (out[:, r + dr, c] + out[:, r, c + dc] + out[:, r + dr, c + dc]) / 3.0
    return out


def sample_cube(faces: np.ndarray, dirs: np.ndarray, filter: str = "bilinear") -> np.ndarray:
    """Sample a cube map (6, n, n, C) in directions (..., 3) -> (..., C), like GL's samplerCube.

    `nearest` reads the texel containing (s, t); `bilinear` filters seamlessly across face edges
    (GL_TEXTURE_CUBE_MAP_SEAMLESS; at a cube corner the missing fourth texel is the mean of the three).
    """
    faces = np.asarray(faces)
    if faces.ndim != 4 or faces.shape[0] != 6 or faces.shape[1] != faces.shape[2]:
        raise ValueError(f"cube faces must be (6, N, N, C), got shape {faces.shape}")
    if filter not in FILTERS:
        raise ValueError(f"cube filter must be one of {', '.join(FILTERS)}; got {filter!r}")
    n = faces.shape[1]
    dirs = np.asarray(dirs)
    shape = dirs.shape[:-1]
    f, s, t = direction_to_face_st(dirs.reshape(-1, 3))
    if filter == "nearest":
        col = np.clip(np.floor(s * n).astype(np.int64), 0, n - 1)
        row = np.clip(np.floor(t * n).astype(np.int64), 0, n - 1)
        return faces[f, row, col].reshape(*shape, faces.shape[3])
    m = n + 2
    base, fx, fy = _cube_plan(f, s, t, n)
    out = bilinear_gather(pad_faces(faces).reshape(6 * m * m, -1), base, m, fx, fy)
    return out.astype(faces.dtype, copy=False).reshape(*shape, faces.shape[3])


def _cube_plan(f: np.ndarray, s: np.ndarray, t: np.ndarray, n: int):
    """Bilinear taps into the padded faces (6, n+2, n+2): base index of the top-left tap and weights."""
    m = n + 2
    x = (s * n + 0.5).astype(np.float32)  # padded coordinate: texel j's centre is at j + 1
    y = (t * n + 0.5).astype(np.float32)
    x0 = np.clip(np.floor(x), 0, n)
    y0 = np.clip(np.floor(y), 0, n)
    base = (f * m + y0.astype(np.intp)) * m + x0.astype(np.intp)
    return base, (x - x0).astype(np.float32), (y - y0).astype(np.float32)


_CHUNK = 1 << 16
_POOL: ThreadPoolExecutor | None = None


def _pool() -> ThreadPoolExecutor:
    global _POOL
    if _POOL is None:
        _POOL = ThreadPoolExecutor(max(1, min(4, os.cpu_count() or 1)), thread_name_prefix="nodeibl-bilinear")
    return _POOL


def bilinear_gather(flat: np.ndarray, base: np.ndarray, stride: int, fx: np.ndarray, fy: np.ndarray,
                    ) -> np.ndarray:
    """Bilinear blend of the 2x2 taps base, base+1, base+stride, base+stride+1 of `flat` (K, C).

    The one inner loop of every resampling here. It runs in cache-sized chunks on a few threads
    (numpy releases the GIL in take and arithmetic), which is what makes it several times faster
    than a whole-array formulation; the weights are copied to every channel per chunk, because
    numpy multiplies (K, 3) by (K, 3) several times faster than by (K, 1).
    """
    k = len(base)
    ch = flat.shape[1]
    # the blend is float32: convert a float64 source once here, not in every chunk's four takes (a
    # take that casts into a float32 buffer also reports floating-point flags left by earlier work
    # on its worker thread as a spurious "invalid value encountered in cast")
    flat = np.asarray(flat, np.float32)
    out = np.empty((k, ch), np.float32)
    local = threading.local()

    def work(lo: int) -> None:
        sl = slice(lo, min(lo + _CHUNK, k))
        m = sl.stop - lo
        if getattr(local, "size", None) != m:
            local.size = m
            local.bufs = [np.empty((m, ch), np.float32) for _ in range(5)]
        a, c, d, wx, wy = local.bufs
        b = base[sl]
        _channels(fx[sl], wx)
        _channels(fy[sl], wy)
        np.take(flat, b, axis=0, out=a, mode="clip")
        np.take(flat, b + 1, axis=0, out=d, mode="clip")
        d -= a
        d *= wx
        a += d
        np.take(flat, b + stride, axis=0, out=c, mode="clip")
        np.take(flat, b + (stride + 1), axis=0, out=d, mode="clip")
        d -= c
        d *= wx
        c += d
        c -= a
        c *= wy
        np.add(a, c, out=out[sl])

    starts = range(0, k, _CHUNK)
    if k <= 2 * _CHUNK:
        for lo in starts:
            work(lo)
    else:
        list(_pool().map(work, starts))
    return out


# ------------------------------------------------------------------------------------------ lat-long


def _channels(a: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Weights a (...) copied to every channel of out (..., C): numpy multiplies (K, 3) by (K, 3)
    several times faster than by (K, 1)."""
    for k in range(out.shape[-1]):
        out[..., k] = a
    return out


def sample_latlong(image: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Bilinear lookup of a lat-long image (H, W, C) in directions (..., 3) -> (..., C); wraps in u."""
    image = np.asarray(image)
    if image.ndim == 2:
        image = image[:, :, None]
    h, w, c = image.shape
    dirs = np.asarray(dirs)
    shape = dirs.shape[:-1]
    u, v = direction_to_latlong_uv(dirs.reshape(-1, 3))
    base, fx, fy = _latlong_plan(u, v, w, h)
    return bilinear_gather(pad_latlong(image), base, w + 1, fx, fy).astype(image.dtype, copy=False).reshape(
        *shape, c)


def pad_latlong(image: np.ndarray) -> np.ndarray:
    """(H+2)*(W+1) x C flat copy: column 0 repeated after the last (u wraps), rows clamped top/bottom."""
    h, w, c = image.shape
    p = np.empty((h + 2, w + 1, c), np.float32)
    p[1:-1, :w] = image
    p[1:-1, w] = image[:, 0]
    p[0] = p[1]
    p[-1] = p[-2]
    return p.reshape(-1, c)


def _latlong_plan(u: np.ndarray, v: np.ndarray, w: int, h: int):
    """Bilinear taps into `pad_latlong`'s layout for lat-long coordinates u, v."""
    x = (u * w - 0.5).astype(np.float32)
    y = (v * h - 0.5).astype(np.float32)
    x0 = np.floor(x)
    y0 = np.clip(np.floor(y), -1, h - 1)
    fx = x - x0
    fy = np.clip(y - y0, 0, 1)
    xi = x0.astype(np.intp)
    xi[xi < 0] = w - 1  # u just below 0: the taps are the last column and (padded) column 0
    base = (y0.astype(np.intp) + 1) * (w + 1) + xi
    return base, fx.astype(np.float32), fy.astype(np.float32)


AREA_MIN_RATIO = 3.0
"""`auto` uses area averaging from this linear minification (target texel / source pixel) up."""


def latlong_minification(width: int, size: int) -> float:
    """Linear size of a face-centre texel (2/size rad) over a lat-long equator pixel (2*pi/width)."""
    return width / (np.pi * size)


def resolve_filter(filter: str, ratio: float) -> str:
    """`auto` -> `area` when minifying by at least AREA_MIN_RATIO, else `bilinear`."""
    if filter not in ("auto", "bilinear", "area"):
        raise ValueError(f"filter must be auto, bilinear or area; got {filter!r}")
    if filter == "auto":
        return "area" if ratio >= AREA_MIN_RATIO else "bilinear"
    return filter


def _as_hwc(image: np.ndarray) -> np.ndarray:
    image = np.asarray(image)
    if image.ndim == 2:
        image = image[:, :, None]
    if image.ndim != 3:
        raise ValueError(f"image must be (H, W, C), got shape {image.shape}")
    return image


def _accumulate(values: np.ndarray, weights: np.ndarray, index: np.ndarray, count: int) -> np.ndarray:
    """Weighted mean of `values` (K, C) per bin; bins that got nothing are NaN."""
    den = np.bincount(index, weights=weights, minlength=count)
    out = np.empty((count, values.shape[1]), np.float32)
    with np.errstate(invalid="ignore", divide="ignore"):
        for ch in range(values.shape[1]):
            out[:, ch] = np.bincount(index, weights=weights * values[:, ch], minlength=count) / den
    out[den <= 0] = np.nan
    return out


def _fill_empty(out: np.ndarray, dirs: np.ndarray, fallback) -> np.ndarray:
    empty = np.isnan(out[:, 0])
    if empty.any():
        out[empty] = fallback(dirs[empty])
    return out


def splat_to_cube(values: np.ndarray, dirs: np.ndarray, weights: np.ndarray, size: int, fallback) -> np.ndarray:
    """Box-filter samples (K, C) at directions (K, 3) with solid angles (K,) into cube texels."""
    f, s, t = direction_to_face_st(dirs)
    col = np.clip((s * size).astype(np.int64), 0, size - 1)
    row = np.clip((t * size).astype(np.int64), 0, size - 1)
    out = _accumulate(values, weights, (f * size + row) * size + col, 6 * size * size)
    out = _fill_empty(out, face_directions(size, np.float32).reshape(-1, 3), fallback)
    return out.reshape(6, size, size, values.shape[1])


def resample_cube(faces: np.ndarray, size: int, filter: str = "bilinear") -> np.ndarray:
    """Cube (6, n, n, C) -> (6, size, size, C): a copy, an exact solid-angle-weighted box reduction
    when n is a multiple of size, area splatting or seamless bilinear otherwise."""
    faces = np.asarray(faces)
    n = faces.shape[1]
    if size == n:
        return faces.copy()
    mode = resolve_filter(filter, n / size)
    if mode == "area" and n % size == 0:
        k = n // size
        wts = texel_solid_angles(n)[..., None]
        c = faces.shape[3]
        num = (faces * wts).reshape(6, size, k, size, k, c).sum(axis=(2, 4))
        den = wts.reshape(6, size, k, size, k, 1).sum(axis=(2, 4))
        return (num / den).astype(faces.dtype)
    if mode == "area":
        src = faces.reshape(-1, faces.shape[3])
        dirs = face_directions(n, np.float32).reshape(-1, 3)
        return splat_to_cube(src, dirs, texel_solid_angles(n).astype(np.float32).ravel(), size,
                           fallback=lambda d: sample_cube(faces, d))
    return sample_cube(faces, face_directions(size, np.float32))

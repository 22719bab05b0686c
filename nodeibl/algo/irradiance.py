"""Exact diffuse irradiance: the full clamped-cosine integral, as one chunked matrix product.

E(n) = sum_i max(0, n . w_i) L_i dw_i over every texel i of a down-sampled source. The source is
box-filtered *by solid angle* (sum L dw of the children / dw of the parent), so no energy is lost
and the only approximation is the cosine's variation inside one source texel. This is the
reference `sh9` is measured against, and at 32^2 output faces it runs in well under a second,
against the 1536 s HDRShop needed for the seed report's 252x127 map.
"""

from __future__ import annotations

import math

import numpy as np

from . import cubemap

#: bytes of the (out chunk x sources) cosine matrix held at once
CHUNK_BYTES = 48 * 1024 * 1024


def irradiance(src_dirs: np.ndarray, src_power: np.ndarray, out_dirs: np.ndarray,
               chunk_bytes: int = CHUNK_BYTES) -> np.ndarray:
    """E at unit normals out_dirs (..., 3) from point sources (M, 3) of power L*dw (M, C) -> (..., C).

    float32 products (BLAS sgemm) keep it fast; the sums are over at most ~10^5 terms, so the
    relative rounding error stays near 1e-6.
    """
    sd = np.ascontiguousarray(np.asarray(src_dirs, dtype=np.float32).reshape(-1, 3).T)  # (3, M)
    sp = np.asarray(src_power, dtype=np.float32)
    sp = np.ascontiguousarray(sp.reshape(-1, sp.shape[-1]))
    od = np.asarray(out_dirs, dtype=np.float32)
    shape = od.shape[:-1]
    od = od.reshape(-1, 3)
    out = np.empty((len(od), sp.shape[1]), dtype=np.float64)
    rows = max(1, chunk_bytes // (4 * max(1, sd.shape[1])))
    for a in range(0, len(od), rows):
        cos = od[a:a + rows] @ sd
        np.maximum(cos, 0.0, out=cos)
        out[a:a + rows] = cos @ sp
    return out.reshape(*shape, sp.shape[1])


def cube_source(faces: np.ndarray, src_size: int) -> tuple[np.ndarray, np.ndarray]:
    """(dirs (M, 3), power L*dw (M, C)) of a cube box-filtered by solid angle to at most src_size.

    `cubemap.resample_cube(..., "area")` is an exact reduction when N is a multiple of src_size and
    an area splat otherwise; either way sum(L dw) is kept, so no energy is lost.
    """
    n = faces.shape[1]
    s = min(int(src_size), n)
    small = np.asarray(faces, dtype=np.float32) if s == n else cubemap.resample_cube(faces, s, "area")
    dirs = cubemap.face_directions(s).reshape(-1, 3)
    dw = cubemap.texel_solid_angles(s).reshape(-1, 1)
    return dirs, small.reshape(-1, small.shape[-1]) * dw


def downsample_latlong(image: np.ndarray, height: int) -> np.ndarray:
    """Solid-angle-weighted box filter of a lat-long (H, W, C) by the largest factor that divides
    both H and W and leaves at least `height` rows (factor 1: unchanged)."""
    h, w = image.shape[:2]
    k = max(d for d in range(1, max(1, h // max(1, height)) + 1) if h % d == 0 and w % d == 0)
    if k == 1:
        return np.asarray(image, dtype=np.float32)
    dw = cubemap.latlong_solid_angles(w, h).astype(np.float64)
    c = image.shape[2]
    p = np.asarray(image, dtype=np.float64) * dw[..., None]
    power = p.reshape(h // k, k, w // k, k, c).sum(axis=(1, 3))
    area = dw.reshape(h // k, k, w // k, k).sum(axis=(1, 3))
    return (power / area[..., None]).astype(np.float32)


def latlong_source(image: np.ndarray, src_height: int) -> tuple[np.ndarray, np.ndarray]:
    """(dirs (M, 3), power L*dw (M, C)) of a lat-long map box-filtered toward src_height rows."""
    small = downsample_latlong(image, src_height)
    h, w = small.shape[:2]
    dirs = cubemap.latlong_directions(w, h).reshape(-1, 3)
    dw = cubemap.latlong_solid_angles(w, h).reshape(-1, 1)
    return dirs, small.reshape(-1, small.shape[-1]) * dw


def exact_cube(faces: np.ndarray, size: int = 32, src_size: int = 64) -> np.ndarray:
    """E/pi of a cube source on a (6, size, size, C) cube, float32 (radiance units)."""
    dirs, power = cube_source(faces, src_size)
    e = irradiance(dirs, power, cubemap.face_directions(size))
    return (e / math.pi).astype(np.float32)


def exact_latlong(image: np.ndarray, size: int = 32, src_height: int = 128) -> np.ndarray:
    """E/pi of a lat-long source on a (6, size, size, C) cube, float32 (radiance units)."""
    dirs, power = latlong_source(image, src_height)
    e = irradiance(dirs, power, cubemap.face_directions(size))
    return (e / math.pi).astype(np.float32)


def relative_rms(estimate: np.ndarray, reference: np.ndarray, weights: np.ndarray | None = None) -> float:
    """sqrt(sum w |a - b|^2 / sum w |b|^2) over all samples and channels (w: e.g. texel solid angles)."""
    a = np.asarray(estimate, dtype=np.float64)
    b = np.asarray(reference, dtype=np.float64)
    w = np.ones(a.shape[:-1]) if weights is None else np.asarray(weights, dtype=np.float64)
    num = float(np.sum(w[..., None] * (a - b) ** 2))
    den = float(np.sum(w[..., None] * b ** 2))
    return math.sqrt(num / den) if den > 0 else (0.0 if num == 0 else math.inf)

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

from nodeibl.color import REC709_WEIGHTS

from . import cubemap

#: bytes of the (out chunk x sources) cosine matrix held at once
CHUNK_BYTES = 48 * 1024 * 1024


def irradiance(src_dirs: np.ndarray, src_power: np.ndarray, out_dirs: np.ndarray,
               chunk_bytes: int = CHUNK_BYTES, progress=None) -> np.ndarray:
    """E at unit normals out_dirs (..., 3) from point sources (M, 3) of power L*dw (M, C) -> (..., C).

    `progress(fraction)` is called after each block of output directions (it may raise to cancel).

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
        if progress is not None:
            progress(min(a + rows, len(od)) / len(od))
    return out.reshape(*shape, sp.shape[1])


def _luma(values: np.ndarray) -> np.ndarray:
    """Non-negative luminance-like weight of (..., C) values (Rec. 709 Y for RGB, the mean otherwise)."""
    if values.shape[-1] >= 3:
        wr, wg, wb = REC709_WEIGHTS
        y = values[..., 0] * wr + values[..., 1] * wg + values[..., 2] * wb
    else:
        y = values.mean(axis=-1)
    return np.maximum(y, 0.0)


def _reduce_blocks(values: np.ndarray, dirs: np.ndarray, dw: np.ndarray, blocked: tuple[int, ...],
                   axes: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Merge fine texels into blocks: power sum(L dw) and the block's energy-centroid direction.

    `blocked` is the shape that splits the texel axes into (coarse, k) pairs and `axes` the two k
    axes. The centroid is why a coarse source is still accurate: sum_i (n . w_i) P_i equals
    n . sum_i P_i w_i exactly wherever the cosine is not clamped, so a bright sun inside a block
    lights the normals as if it were at its true position, not at the block centre.
    """
    c = values.shape[-1]
    w = dw[..., None].astype(np.float64)
    power = (values.astype(np.float64) * w).reshape(*blocked, c).sum(axis=axes)
    weight = _luma(values.astype(np.float64))[..., None] * w
    v = (weight * dirs).reshape(*blocked, 3).sum(axis=axes)
    g = (w * dirs).reshape(*blocked, 3).sum(axis=axes)  # geometric centroid, for black blocks
    vn = np.linalg.norm(v, axis=-1, keepdims=True)
    gn = np.linalg.norm(g, axis=-1, keepdims=True)
    use_v = vn > 1e-12 * np.maximum(gn, 1e-300) * np.maximum(weight.max(), 1e-300)
    d = np.where(use_v, v / np.where(vn > 0, vn, 1.0), g / np.where(gn > 0, gn, 1.0))
    return d.reshape(-1, 3), power.reshape(-1, c)


def cube_source(faces: np.ndarray, src_size: int = 32) -> tuple[np.ndarray, np.ndarray]:
    """(dirs (M, 3), power L*dw (M, C)) of a cube merged into (6, s, s) blocks, s <= src_size.

    s divides N (the largest divisor not above src_size, if at least half of it); for an awkward N
    the cube is first up-sampled (bilinear, so nothing is lost to aliasing) to a multiple of s.
    """
    faces = np.asarray(faces, dtype=np.float32)
    n = faces.shape[1]
    s = min(int(src_size), n)
    div = max(d for d in range(1, s + 1) if n % d == 0)
    if div * 2 >= s:
        s = div
    else:
        faces = cubemap.resample_cube(faces, s * math.ceil(n / s), "bilinear")
        n = faces.shape[1]
    k = n // s
    return _reduce_blocks(faces, cubemap.face_directions(n), cubemap.texel_solid_angles(n),
                          (6, s, k, s, k), (2, 4))


def latlong_source(image: np.ndarray, src_height: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """(dirs (M, 3), power L*dw (M, C)) of a lat-long map merged into k x k blocks.

    k is the largest common divisor of H and W leaving at least src_height rows; when that leaves
    more than twice src_height rows (awkward sizes), the map is first up-sampled (bilinear) to
    (2 k src_height, k src_height).
    """
    img = np.asarray(image, dtype=np.float32)
    if img.ndim != 3:
        raise ValueError(f"lat-long image must be (H, W, C), got shape {img.shape}")
    h, w = img.shape[:2]
    t = max(1, min(int(src_height), h))
    k = max(d for d in range(1, h // t + 1) if h % d == 0 and w % d == 0)
    if h // k > 2 * t:
        # bounded working size: never more rows than the source has, nor more than half its width
        # (a 4x8192 strip would otherwise be up-sampled to 16384x8192)
        k = max(1, math.ceil(min(h, max(1, w // 2)) / t))
        h, w = k * t, 2 * k * t
        img = cubemap.sample_latlong(img, cubemap.latlong_directions(w, h, np.float32))
    return _reduce_latlong(img, k)


def _reduce_latlong(img: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """`_reduce_blocks` for k x k lat-long blocks, done separably: solid angle depends on the row only
    and w = (sin t sin p, cos t, -sin t cos p), so every sum is a column pass then a weighted row
    pass (a 2048x1024 probe in tens of milliseconds instead of half a second)."""
    h, w, c = img.shape
    hb, wb = h // k, w // k
    dw = cubemap.latlong_solid_angles(1, h)[:, 0] / w
    theta = math.pi * (np.arange(h) + 0.5) / h
    phi = math.pi * (2.0 * (np.arange(w) + 0.5) / w - 1.0)
    st, ct = np.sin(theta), np.cos(theta)
    # column pass: sums over each block's k columns
    lc = img.reshape(h, wb, k, c).sum(axis=2, dtype=np.float64)  # (H, Wb, C)
    y = _luma(img.astype(np.float32, copy=False)).reshape(h, wb, k)
    fp = np.stack([np.sin(phi), -np.cos(phi), np.ones(w)], axis=0).reshape(3, wb, k).astype(np.float32)
    yc = np.einsum("rbk,jbk->rbj", y, fp, dtype=np.float64)  # (H, Wb, 3): Y sin p, Y -cos p, Y
    # row pass, weighted by each row's solid angle (and sin t / cos t for the direction)
    power = np.einsum("ar,arbc->abc", dw.reshape(hb, k), lc.reshape(hb, k, wb, c))
    wr = np.stack([dw * st, dw * ct, dw * st], axis=0).reshape(3, hb, k)
    ycr = yc.reshape(hb, k, wb, 3)
    v = np.stack([np.einsum("ar,arb->ab", wr[0], ycr[..., 0]), np.einsum("ar,arb->ab", wr[1], ycr[..., 2]),
                  np.einsum("ar,arb->ab", wr[2], ycr[..., 1])], axis=-1)  # (Hb, Wb, 3)
    gp = fp.astype(np.float64).sum(axis=2)  # (3, Wb): sum over the block's columns of sin p, -cos p, 1
    g = np.stack([np.outer(wr[0].sum(1), gp[0]), np.outer(wr[1].sum(1), gp[2]),
                  np.outer(wr[2].sum(1), gp[1])], axis=-1)
    vn = np.linalg.norm(v, axis=-1, keepdims=True)
    gn = np.linalg.norm(g, axis=-1, keepdims=True)
    use_v = vn > 1e-12 * gn * max(float(y.max()), 1e-300)
    d = np.where(use_v, v / np.where(vn > 0, vn, 1.0), g / np.where(gn > 0, gn, 1.0))
    return d.reshape(-1, 3), power.reshape(-1, c)


def exact_cube(faces: np.ndarray, size: int = 32, src_size: int = 32) -> np.ndarray:
    """E/pi of a cube source on a (6, size, size, C) cube, float32 (radiance units)."""
    dirs, power = cube_source(faces, src_size)
    e = irradiance(dirs, power, cubemap.face_directions(size))
    return (e / math.pi).astype(np.float32)


def exact_latlong(image: np.ndarray, size: int = 32, src_height: int = 64) -> np.ndarray:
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

"""Order-2 (nine-coefficient) spherical harmonics of radiance, after Ramamoorthi & Hanrahan 2001.

Why SH9: irradiance is the radiance convolved with a clamped cosine, whose SH spectrum falls off so
fast that bands 0..2 reproduce E(n) to a few percent on real probes (R&H 2001). Projection is one
pass over the map; reconstruction is nine multiply-adds per direction.

Rows of a (9, 3) coefficient array, in this order (`ORDER`), with R&H's eq. 3 basis evaluated on the
*world* direction (x, y, z) — right-handed, +Y up, -Z forward; no axis swap (R&H's z is our z)::

    0 L00   0.282095                1 L1-1  0.488603 y        2 L10  0.488603 z
    3 L11   0.488603 x              4 L2-2  1.092548 xy       5 L2-1 1.092548 yz
    6 L20   0.315392 (3z^2 - 1)     7 L21   1.092548 xz       8 L22  0.546274 (x^2 - y^2)

L_lm = integral of L(w) Y_lm(w) dw (orthonormal real SH, radiance units). Irradiance is
E(n) = sum_lm A_l L_lm Y_lm(n) with A_0 = pi, A_1 = 2 pi / 3, A_2 = pi / 4 (R&H eq. 7-9).
"""

from __future__ import annotations

import math

import numpy as np

from . import cubemap

ORDER = ("L00", "L1-1", "L10", "L11", "L2-2", "L2-1", "L20", "L21", "L22")
#: band l of every row
BAND = np.array([0, 1, 1, 1, 2, 2, 2, 2, 2])
#: A_l of R&H: the clamped-cosine kernel's SH coefficients per band (times sqrt(4 pi / (2l + 1)))
A_L = np.array([math.pi, 2.0 * math.pi / 3.0, math.pi / 4.0])

_C0 = math.sqrt(1.0 / (4.0 * math.pi))  # 0.282095
_C1 = math.sqrt(3.0 / (4.0 * math.pi))  # 0.488603
_C2 = math.sqrt(15.0 / (4.0 * math.pi))  # 1.092548
_C3 = math.sqrt(5.0 / (16.0 * math.pi))  # 0.315392
_C4 = math.sqrt(15.0 / (16.0 * math.pi))  # 0.546274

NORMALISATION = (
    "orthonormal real spherical harmonics as in Ramamoorthi & Hanrahan 2001 eq. 3 "
    "(Y00=0.282095, Y1m=0.488603*(y,z,x), Y2-2=1.092548*xy, Y2-1=1.092548*yz, "
    "Y20=0.315392*(3z^2-1), Y21=1.092548*xz, Y22=0.546274*(x^2-y^2)); "
    "coefficients L_lm = integral of radiance L(w)*Y_lm(w) dw; irradiance "
    "E(n) = sum A_l*L_lm*Y_lm(n) with A_0=pi, A_1=2pi/3, A_2=pi/4"
)
AXES = (
    "world: right-handed, +Y up, -Z forward (lat-long centre); Y_lm evaluated on the world unit "
    "direction (x, y, z) exactly as written above, no axis swap"
)


def basis(dirs: np.ndarray) -> np.ndarray:
    """The nine basis functions at unit directions (..., 3) -> (..., 9), float64, rows in `ORDER`."""
    d = np.asarray(dirs, dtype=np.float64)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    return np.stack(
        [
            np.full_like(x, _C0),
            _C1 * y,
            _C1 * z,
            _C1 * x,
            _C2 * x * y,
            _C2 * y * z,
            _C3 * (3.0 * z * z - 1.0),
            _C2 * x * z,
            _C4 * (x * x - y * y),
        ],
        axis=-1,
    )


def project(dirs: np.ndarray, radiance: np.ndarray, solid_angles: np.ndarray) -> np.ndarray:
    """L_lm = sum of Y_lm(w_i) L_i dw_i over samples: dirs (..., 3), radiance (..., C), dw (...) -> (9, C)."""
    y = basis(dirs).reshape(-1, 9)
    rad = np.asarray(radiance, dtype=np.float64)
    rad = rad.reshape(-1, rad.shape[-1])
    w = np.asarray(solid_angles, dtype=np.float64).reshape(-1, 1)
    return y.T @ (rad * w)


def project_cube(faces: np.ndarray) -> np.ndarray:
    """SH9 of a cube map (6, N, N, C) with exact texel solid angles -> (9, C); one face at a time
    so a 512^2 cube does not need a (6N^2, 9) float64 basis all at once."""
    n = faces.shape[1]
    dirs = cubemap.face_directions(n)
    dw = cubemap.texel_solid_angles(n)
    return sum(project(dirs[f], faces[f], dw[f]) for f in range(6))


def _phi_integrals(width: int) -> np.ndarray:
    """(6, W): integrals over every lat-long column of 1, cos, sin, cos^2, sin cos, sin^2 of azimuth.

    Azimuth phi = atan2(x, -z) = pi (2u - 1), so x = sin(theta) sin(phi), z = -sin(theta) cos(phi),
    y = cos(theta) (docs/conventions.md).
    """
    e = math.pi * (2.0 * np.arange(width + 1) / width - 1.0)
    a, b = e[:-1], e[1:]
    d = b - a
    s2 = (np.sin(2.0 * b) - np.sin(2.0 * a)) / 4.0
    return np.stack([d, np.sin(b) - np.sin(a), np.cos(a) - np.cos(b), d / 2.0 + s2,
                     (np.cos(2.0 * a) - np.cos(2.0 * b)) / 4.0, d / 2.0 - s2])


def _theta_weights(height: int) -> np.ndarray:
    """(9, H, 6): weight of each row's six azimuth integrals in each L_lm.

    Every entry is an exact integral over the row's band of a function of the polar angle t times
    sin(t) dt (in mu = cos t: the integral of 1, mu, sqrt(1 - mu^2), ...), so a map that is constant
    over each pixel is projected exactly (a uniform map gives L_lm = 0 for l > 0 to rounding).
    """
    mu = np.cos(math.pi * np.arange(height + 1) / height)
    m0, m1 = mu[:-1], mu[1:]

    def prim_s(x: np.ndarray) -> np.ndarray:  # integral of sqrt(1 - mu^2)
        return 0.5 * (x * np.sqrt(np.maximum(0.0, 1.0 - x * x)) + np.arcsin(np.clip(x, -1.0, 1.0)))

    def prim_sc(x: np.ndarray) -> np.ndarray:  # integral of mu sqrt(1 - mu^2)
        return -np.maximum(0.0, 1.0 - x * x) ** 1.5 / 3.0

    i1 = m0 - m1
    ic = (m0 * m0 - m1 * m1) / 2.0
    icc = (m0 ** 3 - m1 ** 3) / 3.0
    iss = i1 - icc
    i_s = prim_s(m0) - prim_s(m1)
    isc = prim_sc(m0) - prim_sc(m1)
    m = np.zeros((9, height, 6))
    m[0, :, 0] = _C0 * i1
    m[1, :, 0] = _C1 * ic
    m[2, :, 1] = -_C1 * i_s
    m[3, :, 2] = _C1 * i_s
    m[4, :, 2] = _C2 * isc
    m[5, :, 1] = -_C2 * isc
    m[6, :, 3] = 3.0 * _C3 * iss
    m[6, :, 0] = -_C3 * i1
    m[7, :, 4] = -_C2 * iss
    m[8, :, 5] = _C4 * iss
    m[8, :, 0] = -_C4 * icc
    return m


def project_latlong(image: np.ndarray) -> np.ndarray:
    """SH9 of a lat-long map (H, W, C) -> (9, C), separably and exactly per pixel.

    Every Y_lm is a product of a function of latitude and one of {1, cos, sin, cos^2, sin cos, sin^2}
    of azimuth, so one batched (6, W) @ (W, C) product per row does all the per-pixel work (that is
    what makes a 2048x1024 probe take milliseconds), and the basis is integrated exactly over each
    pixel instead of sampled at its centre.
    """
    img = np.asarray(image)
    if img.ndim != 3:
        raise ValueError(f"lat-long image must be (H, W, C), got shape {img.shape}")
    h, w = img.shape[:2]
    if img.dtype not in (np.float32, np.float64):
        img = img.astype(np.float32)
    f = _phi_integrals(w).astype(img.dtype)
    moments = np.matmul(f[None], img).astype(np.float64)  # (H, 6, C)
    return np.einsum("khj,hjc->kc", _theta_weights(h), moments)


def radiance(coefficients: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """The band-limited radiance sum L_lm Y_lm at directions (..., 3) -> (..., C)."""
    return basis(dirs) @ np.asarray(coefficients, dtype=np.float64)


def irradiance(coefficients: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Irradiance E(n) = sum A_l L_lm Y_lm(n) at unit normals (..., 3) -> (..., C) (not divided by pi)."""
    c = np.asarray(coefficients, dtype=np.float64) * A_L[BAND][:, None]
    return basis(dirs) @ c


def irradiance_cube(coefficients: np.ndarray, size: int) -> np.ndarray:
    """E/pi on a cube (6, size, size, C) float32: radiance units, usable directly as a diffuse colour."""
    return (irradiance(coefficients, cubemap.face_directions(size)) / math.pi).astype(np.float32)


def sh_to_json(sh: object) -> dict:
    """The content of `sh.json`: coefficients in `ORDER`, with their normalisation and axes spelled out."""
    c = np.asarray(getattr(sh, "coefficients", sh), dtype=np.float64)
    if c.shape != (9, 3):
        raise ValueError(f"SH coefficients must be (9, 3), got {c.shape}")
    return {
        "coefficients": [[float(v) for v in row] for row in c],
        "order": list(ORDER),
        "normalisation": NORMALISATION,
        "axes": AXES,
    }


def sinc_window(band: int, cutoff: float) -> float:
    """Filament cmgen's SH window for band l: (sin x / x)^4, x = pi l / cutoff (1 at l = 0, 0 past the
    cutoff). A zonal filter, so it scales every coefficient of a band alike; smaller cutoff, more blur."""
    if band == 0:
        return 1.0
    if band >= cutoff:
        return 0.0
    x = math.pi * band / cutoff
    return float((math.sin(x) / x) ** 4)


def windowed(coefficients: np.ndarray, cutoff: float) -> np.ndarray:
    """Coefficients with every band scaled by `sinc_window`."""
    w = np.array([sinc_window(int(b), cutoff) for b in BAND])
    return np.asarray(coefficients, np.float64) * w[:, None]


def auto_window(coefficients: np.ndarray, size: int = 16, steps: int = 24) -> tuple[np.ndarray, float]:
    """(windowed coefficients, cutoff) as cmgen's automatic windowing: start at cutoff 4 * 3 + 1 = 13 (a
    mild window) and, for every channel whose irradiance still goes negative somewhere on a size^2 cube,
    bisect the largest cutoff (least blur) in [1, 13] that keeps it non-negative; the smallest over the
    channels is used for all of them, so the colour's bands are scaled alike."""
    dirs = cubemap.face_directions(size).reshape(-1, 3)
    c = np.asarray(coefficients, np.float64)

    def low(cut: float) -> np.ndarray:
        return irradiance(windowed(c, cut), dirs).min(axis=0)

    cut = 13.0
    if np.any(low(cut) < 0.0):
        lo, hi = 1.0, cut  # cutoff 1 keeps band 0 only: never negative for a non-negative mean
        for _ in range(steps):
            mid = 0.5 * (lo + hi)
            if np.all(low(mid) >= 0.0):
                lo = mid
            else:
                hi = mid
        cut = lo
    return windowed(c, cut), cut

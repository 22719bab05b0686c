"""pbr `quality = accurate`: filtered importance sampling of the environment with visible-normal GGX samples,
one decorrelated sample set per pixel (object.frag `fisSpecular`, sample for sample).

Why each part (issue 13, measured against PathTrace; README "Ground truth"):

- visible normals (Heitz 2018) in a frame whose tangent follows the view: every sample lands where the
  lobe really is at grazing views, and the set is symmetric about the plane of incidence. With plain
  D(h) n.h samples in a per-normal frame, a fixed set drew a pinwheel around the frame's pole;
- a per-pixel Cranley-Patterson shift of the Hammersley set (`pixel_shift`: an integer hash of the
  pixel, identical in GLSL and numpy) turns the aliasing of a small bright window (ennis, grace) into
  noise that neighbouring pixels and supersampling average out;
- each sample reads the box mips at the level whose texel covers its share of the lobe's solid angle,
  1 / (K pdf), pdf = G1(v) D(h) / (4 n.v), `LOD_BIAS` finer: blur is what leaked the window into dark
  pixels (every bias > -1 raised the error); GGX-prefiltered levels read at a reduced roughness were worse
  still (their heavy tails, 100 % RMS and more on ennis and grace with 8-32 taps);
- the sum is normalised by the samples' own weights F G2 / G1(v) and scaled by the DFG table's
  F0 A + B: the energy is the table's (a white furnace is exact for any sample count), only the
  lobe's shape comes from the samples.
"""

from __future__ import annotations

import math

import numpy as np

from . import specular
from .cubemap import sample_cube

LOD_BIAS = -1.0  # levels finer than the sample's footprint (measured: see the module doc)


def view_frames(n: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tangents (t, b) of unit normals n with t along v's projection on the surface (head-on views,
    where it vanishes, fall back to Duff et al.'s frame)."""
    t = v - n * np.sum(n * v, axis=-1, keepdims=True)
    ln = np.linalg.norm(t, axis=-1, keepdims=True)
    t0, _ = specular.tangent_frames(n)
    t = np.where(ln > 1e-5, t / np.maximum(ln, 1e-30), t0)
    return t, np.cross(n, t)


def _wang(s: np.ndarray) -> np.ndarray:
    m = np.uint64(0xFFFFFFFF)
    s = (s ^ np.uint64(61)) ^ (s >> np.uint64(16))
    s = (s * np.uint64(9)) & m
    s = s ^ (s >> np.uint64(4))
    s = (s * np.uint64(0x27D4EB2D)) & m
    return s ^ (s >> np.uint64(15))


def pixel_shift(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(..., 2) Cranley-Patterson shifts in [0, 1) of the pixels at integer window coordinates x, y
    (GL's gl_FragCoord, y up): Wang hashes, 24 bits each, exactly as object.frag's `pixelShift`.
    (Interleaved sampling, the 64 points of a stratified set over each 8 x 8 tile, was worse: its shifts
    and the Hammersley set share the 1/64 grid, so their sums fall on 64 values.)"""
    x = np.asarray(x, np.uint64)
    y = np.asarray(y, np.uint64)
    h1 = _wang((x * np.uint64(1973) + y * np.uint64(9277) + np.uint64(26699)) & np.uint64(0xFFFFFFFF))
    h2 = _wang(h1)
    return np.stack([(h1 >> np.uint64(8)).astype(np.float64), (h2 >> np.uint64(8)).astype(np.float64)],
                    axis=-1) / 16777216.0


def sample_table(samples: int) -> np.ndarray:
    """(samples, 4) float32 for object.frag's `fisU`: Hammersley (u1, cos 2 pi u2, sin 2 pi u2, 0); the
    per-pixel shift of u2 is then a rotation, so the shader evaluates no cos / sin a sample."""
    u = specular.hammersley(samples)
    phi = 2.0 * math.pi * u[:, 1]
    return np.stack([u[:, 0], np.cos(phi), np.sin(phi), np.zeros(samples)], axis=1).astype(np.float32)


def vndf(v: np.ndarray, alpha: float, q: np.ndarray, shift: np.ndarray) -> np.ndarray:
    """Tangent-space GGX visible normals (Heitz 2018) for tangent-space views v (..., 3), z = n, from one
    `sample_table` row q shifted by `shift` (..., 2): u1 + shift.x (mod 1), u2 + shift.y."""
    vh = np.stack([alpha * v[..., 0], alpha * v[..., 1], v[..., 2]], axis=-1)
    vh /= np.linalg.norm(vh, axis=-1, keepdims=True)
    lensq = vh[..., 0] ** 2 + vh[..., 1] ** 2
    inv = 1.0 / np.sqrt(np.maximum(lensq, 1e-14))
    t1 = np.where((lensq > 1e-14)[..., None],
                  np.stack([-vh[..., 1] * inv, vh[..., 0] * inv, np.zeros_like(lensq)], axis=-1),
                  np.array([1.0, 0.0, 0.0]))
    t2 = np.cross(vh, t1)
    r = np.sqrt((float(q[0]) + shift[..., 0]) % 1.0)
    cs, sn = np.cos(2.0 * math.pi * shift[..., 1]), np.sin(2.0 * math.pi * shift[..., 1])
    p1 = r * (float(q[1]) * cs - float(q[2]) * sn)
    s = 0.5 * (1.0 + vh[..., 2])
    p2 = (1.0 - s) * np.sqrt(np.maximum(0.0, 1.0 - p1 * p1)) + s * (r * (float(q[2]) * cs + float(q[1]) * sn))
    p3 = np.sqrt(np.maximum(0.0, 1.0 - p1 * p1 - p2 * p2))
    nh = p1[..., None] * t1 + p2[..., None] * t2 + p3[..., None] * vh
    h = np.stack([alpha * nh[..., 0], alpha * nh[..., 1], np.maximum(nh[..., 2], 1e-6)], axis=-1)
    return h / np.linalg.norm(h, axis=-1, keepdims=True)


def sample_levels(chain: list[np.ndarray], dirs: np.ndarray, lod: np.ndarray) -> np.ndarray:
    """Lookup (..., 3) of a mip chain at a per-direction lod: bilinear in the nearest level (GL's
    LINEAR_MIPMAP_NEAREST, the chain texture's filter: 1.5x faster on llvmpipe than trilinear, and the
    samples' lods spread anyway)."""
    lvl = np.clip(np.ceil(np.asarray(lod) + 0.5) - 1.0, 0, len(chain) - 1).astype(np.int64)
    out = np.zeros(dirs.shape[:-1] + (3,))
    for k in np.unique(lvl):
        sel = lvl == k
        out[sel] = sample_cube(chain[k], dirs[sel])[..., :3].astype(np.float64)
    return out


def lod_constant(samples: int, size0: int, bias: float | None = None) -> float:
    """The view-independent part of a sample's lod, 0.5 log2(1 / (K Omega_p)) + bias (object.frag
    `fisLod0`; bias None: `LOD_BIAS`); the lod is that - 0.5 log2(pdf)."""
    bias = LOD_BIAS if bias is None else bias
    omega_p = 4.0 * math.pi / (6.0 * size0 * size0)
    return 0.5 * math.log2(1.0 / (samples * omega_p)) + bias


def fis_specular(chain: list[np.ndarray], n: np.ndarray, v: np.ndarray, f0: np.ndarray, roughness: float,
                 energy: np.ndarray, samples: int, shift: np.ndarray | None = None,
                 bias: float | None = None) -> np.ndarray:
    """GGX specular radiance (..., 3) at unit normals n toward unit views v (surface -> eye) from the box
    `chain`: `samples` visible-normal samples shifted by `shift` (..., 2) (None: unshifted), normalised
    by their weights and scaled by `energy` (..., 3), the DFG table's F0 A + B."""
    alpha = max(float(roughness) ** 2, 1e-4)
    a2 = alpha * alpha
    t, b = view_frames(n, v)
    vl = np.stack([np.sum(v * t, -1), np.sum(v * b, -1), np.maximum(np.sum(v * n, -1), 1e-4)], axis=-1)
    vl /= np.linalg.norm(vl, axis=-1, keepdims=True)
    nov = vl[..., 2]
    lam_v = 0.5 * (np.sqrt(1.0 + a2 * (1.0 - nov * nov) / (nov * nov)) - 1.0)
    c0 = lod_constant(samples, chain[0].shape[1], bias)
    acc = np.zeros(n.shape[:-1] + (3,))
    wsum = np.zeros(n.shape[:-1] + (3,))
    shift = np.zeros(n.shape[:-1] + (2,)) if shift is None else shift
    for q in sample_table(samples).astype(np.float64):
        h = vndf(vl, alpha, q, shift)
        voh = np.sum(vl * h, -1)
        ll = 2.0 * voh[..., None] * h - vl
        ok = ll[..., 2] > 0.0
        nol = np.maximum(ll[..., 2], 1e-6)
        lam_l = 0.5 * (np.sqrt(1.0 + a2 * (1.0 - nol * nol) / (nol * nol)) - 1.0)
        g = np.where(ok, (1.0 + lam_v) / (1.0 + lam_v + lam_l), 0.0)  # G2 / G1(v)
        d = h[..., 2] ** 2 * (a2 - 1.0) + 1.0
        pdf = (a2 / (math.pi * d * d)) / ((1.0 + lam_v) * 4.0 * nov)
        lod = c0 - 0.5 * np.log2(np.maximum(pdf, 1e-30))
        x = 1.0 - np.clip(voh, 0.0, 1.0)
        w = g[..., None] * (f0 + (1.0 - f0) * (x ** 5)[..., None])
        lw = ll[..., :1] * t + ll[..., 1:2] * b + ll[..., 2:] * n
        acc += w * sample_levels(chain, lw, lod)
        wsum += w
    return energy * acc / np.maximum(wsum, 1e-30)

"""GGX prefiltered environment (split-sum, Karis 2013) and its DFG lookup table.

Prefiltered chain: level i has face size max(1, size >> i) and perceptual roughness
r_i = i / (levels - 1) (linear in the mip level, level 0 = the source at r = 0); the GGX width is
alpha = r^2 (Burley / Filament). A shader picks lod = roughness * (levels - 1); with the `filament`
level mapping level i has r = 1 - sqrt(1 - i / (levels - 1)), Filament's lod = r (2 - r) (levels - 1).

Each texel of level i > 0 is sum_k L(l_k) (n.l_k) / sum_k (n.l_k) over `level_samples(samples, i)`
(samples * 4^(i - 1), capped at 2048: each level has 1/4 the texels, so each costs about level 1) Hammersley GGX
half-vectors h_k around n (with Karis's n = v = r assumption), which converges to
integral L (n.l) D(h) dl / integral (n.l) D(h) dl. Every sample is read from a mip of the source
chosen from its PDF (GPU Gems 3 ch. 20 / Filament cmgen): lod = 0.5 log2(Omega_s / Omega_p) + LOD_BIAS,
Omega_s = 1 / (samples pdf), Omega_p = 4 pi / (6 N^2); with n = v, pdf = D(h) / 4 depends only on
the sample, so one vectorised (trilinear, seamless) lookup serves all texels of a level per sample.
LOD_BIAS is 0, not GPU Gems' +1: against the brute-force integral (`prefilter_reference`) the +1
over-blurs, with about 3x the error at 32..256 samples (e.g. 5.2% vs 1.5% rel. RMS at roughness
0.4, 64 samples, on pisa).

DFG LUT: GGX with Smith *height-correlated* visibility (Heitz 2014; Filament's choice), giving the
split-sum scale and bias f0 * scale + bias. Columns are n.v in (0, 1], rows perceptual roughness,
both at texel centres; row 0 is roughness ~0.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from . import cubemap

LUT_SAMPLES = 1024
LOD_BIAS = 0.0
MAX_LEVEL_SAMPLES = 2048


LEVEL_MAPPINGS = ("linear", "filament")


def level_roughness(levels: int, mapping: str = "linear") -> list[float]:
    """Perceptual roughness of every level, 0 at level 0 and 1 at the last.

    linear: r_i = i / (levels - 1) (a shader picks lod = r (levels - 1));
    filament: r_i = 1 - sqrt(1 - i / (levels - 1)), the inverse of Filament's
    perceptualRoughnessToLod lod = r (2 - r) (levels - 1) (shaders/src/light_indirect.fs; cmgen and
    IBLPrefilterContext's lodToPerceptualRoughness): more levels for smooth surfaces, where the
    lobe changes fastest, so a Filament shader sampling the chain gets the lobe it expects."""
    if levels < 1:
        raise ValueError(f"levels must be >= 1, got {levels}")
    if mapping not in LEVEL_MAPPINGS:
        raise ValueError(f"level mapping must be one of {', '.join(LEVEL_MAPPINGS)}, got {mapping!r}")
    if levels == 1:
        return [0.0]
    lods = [i / (levels - 1) for i in range(levels)]
    if mapping == "linear":
        return lods
    return [0.0 if t == 0 else min(1.0, max(0.0, 1.0 - math.sqrt(max(0.0, 1.0 - t)))) for t in lods]


def level_samples(samples: int, level: int) -> int:
    """GGX samples per texel of level `level` >= 1: samples * 4^(level - 1), at most
    max(samples, MAX_LEVEL_SAMPLES).

    Each level has a quarter of the texels of the one before, so every level costs at most what
    level 1 costs (the cap keeps the GPU pass at 256^2 within its 1 s). The wide lobes need it: with
    one Hammersley set for every texel, a bright window in a lobe's tail is hit by a few samples read
    from coarse mips, and texels in dark directions next to it came out up to 2x too bright at 128
    samples (ennis, roughness 0.4 on 32^2 from 128^2, against `prefilter_reference`). The error falls
    with the sample count (dark-half RMS 0.28, 0.14, 0.056, 0.035 at 128, 256, 512, 1024), so it is
    sampling error, not a mip-selection bias: LOD_BIAS +0.5 or +1, or clamping the source lod to
    the output texel's footprint, made it worse."""
    if level < 1:
        raise ValueError(f"level must be >= 1, got {level}")
    return int(min(samples * 4 ** (level - 1), max(samples, MAX_LEVEL_SAMPLES)))


def hammersley(n: int) -> np.ndarray:
    """(n, 2) Hammersley points: (i + 0.5) / n and the radical inverse of i in base 2."""
    i = np.arange(n, dtype=np.uint32)
    b = i.copy()
    b = ((b << 16) | (b >> 16)) & 0xFFFFFFFF
    b = ((b & 0x55555555) << 1) | ((b & 0xAAAAAAAA) >> 1)
    b = ((b & 0x33333333) << 2) | ((b & 0xCCCCCCCC) >> 2)
    b = ((b & 0x0F0F0F0F) << 4) | ((b & 0xF0F0F0F0) >> 4)
    b = ((b & 0x00FF00FF) << 8) | ((b & 0xFF00FF00) >> 8)
    return np.stack([(i + 0.5) / n, b.astype(np.float64) / 2.0 ** 32], axis=1)


def ggx_d(noh: np.ndarray, alpha: float) -> np.ndarray:
    """GGX / Trowbridge-Reitz normal distribution D(n.h), normalised: integral D (n.h) dh = 1."""
    a2 = alpha * alpha
    d = noh * noh * (a2 - 1.0) + 1.0
    return a2 / (math.pi * d * d)


def ggx_half_vectors(u: np.ndarray, alpha: float) -> np.ndarray:
    """Tangent-space half vectors (..., 3) (z = n) distributed as D(h) (n.h), from u (..., 2) in [0,1)."""
    a2 = alpha * alpha
    cos_t = np.sqrt((1.0 - u[..., 0]) / (1.0 + (a2 - 1.0) * u[..., 0]))
    sin_t = np.sqrt(np.maximum(0.0, 1.0 - cos_t * cos_t))
    phi = 2.0 * math.pi * u[..., 1]
    return np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t], axis=-1)


def smith_ggx_correlated(nov: np.ndarray, nol: np.ndarray, alpha: float) -> np.ndarray:
    """Height-correlated Smith visibility V = G2 / (4 n.v n.l) (Heitz 2014, Filament's form)."""
    a2 = alpha * alpha
    gv = nol * np.sqrt(nov * nov * (1.0 - a2) + a2)
    gl = nov * np.sqrt(nol * nol * (1.0 - a2) + a2)
    return 0.5 / np.maximum(gv + gl, 1e-300)


def tangent_frames(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal tangents (t, b) of unit normals (..., 3), branch-free (Duff et al. 2017)."""
    x, y, z = n[..., 0], n[..., 1], n[..., 2]
    sign = np.where(z >= 0.0, 1.0, -1.0)
    a = -1.0 / (sign + z)
    b = x * y * a
    t = np.stack([1.0 + sign * x * x * a, sign * b, -sign * x], axis=-1)
    bt = np.stack([b, sign + y * y * a, -y], axis=-1)
    return t, bt


def source_chain(faces: np.ndarray) -> list[np.ndarray]:
    """Box-filtered mips of a cube (N, N/2, ..., 1; solid-angle weighted, exact when N halves evenly;
    float32 passes: `box_mips.halve_cube`, else `pyramid.reduce_cube`)."""
    from .box_mips import halve_cube
    from .pyramid import reduce_cube

    chain = [np.asarray(faces, dtype=np.float32)]
    while chain[-1].shape[1] > 1:
        n = chain[-1].shape[1]
        chain.append(halve_cube(chain[-1]) if n % 2 == 0 else reduce_cube(chain[-1], max(1, n // 2)))
    return chain


def level_zero(chain: list[np.ndarray], size: int) -> np.ndarray:
    """Level 0 (roughness 0): the source at `size`; a mip of the chain when one has that size (the
    same solid-angle box average `resample_cube` computes), else resampled."""
    for faces in chain:
        if faces.shape[1] == size:
            return faces.copy() if faces is chain[0] else faces
    return cubemap.resample_cube(chain[0], size, "auto").astype(np.float32)


def sample_chain(chain: list[np.ndarray], dirs: np.ndarray, lod: float) -> np.ndarray:
    """Trilinear seamless lookup of a mip chain at one fractional lod for all dirs (..., 3)."""
    lod = min(max(lod, 0.0), len(chain) - 1.0)
    lo = int(math.floor(lod))
    f = lod - lo
    a = cubemap.sample_cube(chain[lo], dirs)
    if f <= 1e-6 or lo + 1 >= len(chain):
        return a
    return a * (1.0 - f) + cubemap.sample_cube(chain[lo + 1], dirs) * f


def prefilter_level(chain: list[np.ndarray], size: int, roughness: float, samples: int,
                    progress=None) -> np.ndarray:
    """One GGX-prefiltered level (6, size, size, C) from a source mip chain (see module doc)."""
    alpha = roughness * roughness
    n = cubemap.face_directions(size).reshape(-1, 3)
    if alpha <= 0.0:
        return cubemap.sample_cube(chain[0], n).reshape(6, size, size, -1).astype(np.float32)
    t, b = tangent_frames(n)
    h = ggx_half_vectors(hammersley(samples), alpha)
    nol = 2.0 * h[:, 2] ** 2 - 1.0  # n = v: l = 2 (v.h) h - v, so n.l = 2 (n.h)^2 - 1
    pdf = ggx_d(h[:, 2], alpha) / 4.0
    omega_p = 4.0 * math.pi / (6.0 * chain[0].shape[1] ** 2)
    lods = 0.5 * np.log2(1.0 / (samples * pdf) / omega_p) + LOD_BIAS
    acc = np.zeros((len(n), chain[0].shape[3]), dtype=np.float64)
    total = 0.0
    for k in np.nonzero(nol > 0.0)[0]:
        hx, hy, hz = h[k]
        l = 2.0 * hz * (hx * t + hy * b + hz * n) - n
        acc += nol[k] * sample_chain(chain, l.astype(np.float32), float(lods[k]))
        total += nol[k]
        if progress is not None:
            progress(k / samples)
    return (acc / total).reshape(6, size, size, -1).astype(np.float32)


def prefilter(faces: np.ndarray, size: int = 128, levels: int = 6, samples: int = 128,
              progress=None, mapping: str = "linear") -> tuple[list[np.ndarray], list[float]]:
    """The prefiltered chain: (levels as (6, s, s, C) arrays with s = max(1, size >> i), roughness);
    `samples` is level 1's sample count, level i takes `level_samples(samples, i)`."""
    if size < 1:
        raise ValueError(f"size must be >= 1, got {size}")
    if samples < 1:
        raise ValueError(f"samples must be >= 1, got {samples}")
    max_levels = int(math.log2(size)) + 1
    if not 1 <= levels <= max_levels:
        raise ValueError(f"levels must be in 1..{max_levels} for size {size}, got {levels}")
    rough = level_roughness(levels, mapping)
    chain = source_chain(faces)
    out = [level_zero(chain, size)]
    for i in range(1, levels):
        sub = None if progress is None else (lambda f, i=i: progress((i - 1 + f) / (levels - 1)))
        out.append(prefilter_level(chain, max(1, size >> i), rough[i], level_samples(samples, i), sub))
    return out, rough


def prefilter_reference(faces: np.ndarray, normals: np.ndarray, roughness: float) -> np.ndarray:
    """Brute-force integral L (n.l) D(h) dl / integral (n.l) D(h) dl over every texel (tests only)."""
    n_src = faces.shape[1]
    src = cubemap.face_directions(n_src).reshape(-1, 3)
    dw = cubemap.texel_solid_angles(n_src).reshape(-1)
    rad = np.asarray(faces, dtype=np.float64).reshape(-1, faces.shape[3])
    nrm = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    alpha = roughness * roughness
    nol = nrm @ src.T
    hvec = nrm[:, None, :] + src[None, :, :]
    noh = np.einsum("kj,kmj->km", nrm, hvec) / np.maximum(np.linalg.norm(hvec, axis=-1), 1e-12)
    w = np.where(nol > 0.0, nol * ggx_d(noh, alpha) * dw, 0.0)
    return (w @ rad) / w.sum(axis=1, keepdims=True)


def dfg_lut(size: int = 64, samples: int = LUT_SAMPLES) -> np.ndarray:
    """(size, size, 2) float32 split-sum table: [row roughness, col n.v] -> (scale, bias).

    scale + bias is the lobe's directional albedo with F = 1, at most 1; where the sampled estimate
    overshoots it (grazing n.v, by up to 0.5 %) both are scaled back, so a white furnace never gains energy.
    A pure function of its arguments (~0.8 s to build), so it is computed once per process."""
    return _dfg_lut(int(size), int(samples)).copy()


@lru_cache(maxsize=4)
def _dfg_lut(size: int, samples: int) -> np.ndarray:
    nov = (np.arange(size) + 0.5) / size
    rough = (np.arange(size) + 0.5) / size
    u = hammersley(samples)
    out = np.empty((size, size, 2), dtype=np.float64)
    for r, pr in enumerate(rough):
        out[r] = _dfg_row(nov, float(pr), u)
    out /= np.maximum(out.sum(axis=-1, keepdims=True), 1.0)
    out = out.astype(np.float32)
    out.setflags(write=False)
    return out


def _dfg_row(nov: np.ndarray, roughness: float, u: np.ndarray) -> np.ndarray:
    """Importance-sampled (scale, bias) for every n.v of one roughness: (len(nov), 2)."""
    alpha = roughness * roughness
    h = ggx_half_vectors(u, alpha)  # (S, 3), n = z
    v = np.stack([np.sqrt(1.0 - nov * nov), np.zeros_like(nov), nov], axis=1)  # (V, 3)
    voh = v @ h.T  # (V, S)
    noh = h[:, 2][None, :]
    nol = 2.0 * voh * noh - v[:, 2:3]
    ok = (nol > 0.0) & (voh > 0.0)
    nol_c = np.where(ok, nol, 0.0)
    vis = smith_ggx_correlated(nov[:, None], nol_c, alpha)
    g = np.where(ok, vis * 4.0 * nol_c * voh / noh, 0.0)
    fc = (1.0 - np.clip(voh, 0.0, 1.0)) ** 5
    return np.stack([((1.0 - fc) * g).mean(axis=1), (fc * g).mean(axis=1)], axis=1)


def dfg_reference(nov: float, roughness: float, n_theta: int = 1024, n_phi: int = 1024) -> tuple[float, float]:
    """(scale, bias) by plain midpoint quadrature of D V (n.l) over the hemisphere of l (tests only):
    scale = integral D V (1 - Fc) (n.l) dl, bias = integral D V Fc (n.l) dl, Fc = (1 - v.h)^5."""
    alpha = roughness * roughness
    th = (np.arange(n_theta) + 0.5) * (0.5 * math.pi / n_theta)
    ph = (np.arange(n_phi) + 0.5) * (2.0 * math.pi / n_phi)
    st, ct = np.sin(th)[:, None], np.cos(th)[:, None]
    l = np.stack(np.broadcast_arrays(st * np.cos(ph)[None], st * np.sin(ph)[None], ct), axis=-1)
    v = np.array([math.sqrt(max(0.0, 1.0 - nov * nov)), 0.0, nov])
    hv = l + v
    hv /= np.linalg.norm(hv, axis=-1, keepdims=True)
    noh, voh, nol = hv[..., 2], hv @ v, l[..., 2]
    f = ggx_d(noh, alpha) * smith_ggx_correlated(nov, nol, alpha) * nol
    fc = (1.0 - np.clip(voh, 0.0, 1.0)) ** 5
    dl = st * (0.5 * math.pi / n_theta) * (2.0 * math.pi / n_phi)
    return float(np.sum(f * (1.0 - fc) * dl)), float(np.sum(f * fc * dl))

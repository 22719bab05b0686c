"""The environment's few very bright regions as point lights, for pbr (issue 13).

A lat-long probe's window or sun holds most of its energy in a few texels. Sampling the GGX lobe (the
split sum's one prefiltered read, or `accurate`'s few dozen samples) either blurs that energy into dark
pixels or misses it; the path tracer samples the emitter directly. So pbr splits the environment:

    L = min(L, T) + sum_i E_i delta(l_i)        (plus what the first `count` clusters leave over)

T = `threshold` x the mean luminance; every texel's excess over T joins the nearest of up to `count`
clusters (greedy: seeded at the brightest unassigned excess, gathering excess within `radius` degrees),
each a point light with the cluster's energy E_i (excess radiance x solid angle, summed) at its
energy-weighted mean direction. The lights are shaded with the full, view-dependent GGX BRDF; what the
split sum or the samples see is the residual, with a small dynamic range. Realtime (`residual_prefilter`)
reads the residual's own GGX level at exactly the material's roughness, with a lower threshold and more,
smaller lights than accurate; near a mirror (under the chain's level 1) it takes the lights' share out of
the chain's levels instead (`realtime_lights`, `take_out`).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from . import specular
from .cubemap import face_directions, texel_solid_angles

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
MAX_LIGHTS = 64  # object.frag's `envLight` arrays (MAX_ENV_LIGHTS)
THRESHOLD = 1.0  # over the mean luminance (realtime on ennis: 8, 4, 2, 1 left 137-168, 52, 39-48, 30-39 % RMS)
RADIUS = 8.0  # degrees, realtime (4 or 12: uffizi / pisa 11-18 % RMS against 3-9 %)
MIN_SHARE = 0.005  # lights below this share of the environment's energy stay in the residual
ACCURATE_MIN_ROUGHNESS = 0.2  # below: no lights in accurate (lobe narrower than RADIUS_ACCURATE)
RADIUS_ACCURATE = 4.0  # degrees: accurate's samples see the rest, so the lights can be tighter (8: pisa 5-6 %)
THRESHOLD_OWN = 0.35  # realtime on the residual's own level: lower, more of the energy in exact-BRDF lights
MIN_SHARE_OWN = 0.001  # (ennis metal 0.3 / 0.6: 25 / 21 % RMS at 1 x mean and 0.5 %; 12 / 11 % here)
RESIDUAL_SAMPLES = 128  # realtime: GGX samples a texel of the residual's own level (256: RMS within 0.3 %, 2x the time)
RESIDUAL_PITCH = 0.125  # the residual level's face-centre texel (radians) over the perceptual roughness
_RESIDUAL_CACHE: dict[tuple, tuple] = {}  # (id(level 0), count, roughness) -> (level 0, result): keeps the id live
_RESIDUAL_CACHE_SIZE = 8  # each entry pins a level-0 array; a roughness drag reuses the same one


def extract(faces: np.ndarray, count: int = MAX_LIGHTS, threshold: float | None = None,
            radius: float | None = None, min_share: float | None = None
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(directions (k, 3), energies (k, 3), residual faces) of a cube (6, n, n, C >= 3); threshold,
    radius and min_share None: `THRESHOLD`, `RADIUS`, `MIN_SHARE`."""
    threshold = THRESHOLD if threshold is None else threshold
    radius = RADIUS if radius is None else radius
    min_share = MIN_SHARE if min_share is None else min_share
    f = np.asarray(faces[..., :3], np.float64)
    n = f.shape[1]
    rgb = f.reshape(-1, 3)
    dw = texel_solid_angles(n).reshape(-1)
    y = rgb @ LUMINANCE
    mean = float((y * dw).sum() / dw.sum())
    t = threshold * mean
    idx = np.flatnonzero(y > t)
    if mean <= 0 or not len(idx):
        return np.zeros((0, 3)), np.zeros((0, 3)), faces
    # only the texels over T: the loop below reads these compact arrays, never the whole cube
    excess = rgb[idx] * (1.0 - t / np.maximum(y[idx], 1e-30))[:, None]  # keep the colour, clamp the luminance
    e_dw = excess * dw[idx, None]  # each texel's excess energy
    ex_y = (excess @ LUMINANCE) * dw[idx]
    d = face_directions(n).reshape(-1, 3)[idx]
    cos_r = math.cos(math.radians(radius))
    floor = min_share * mean * 4.0 * math.pi  # a light's least share of the environment's energy
    dirs, energies = [], []
    free, taken = np.ones(len(idx), bool), np.zeros(len(idx), bool)
    # seeds in falling excess (stable: ties go to the lower index, as an argmax over the free texels)
    order = np.argsort(-ex_y, kind="stable")
    free_sorted, rank = np.ones(len(idx), bool), np.empty(len(idx), np.intp)
    rank[order] = np.arange(len(idx))
    at = 0
    for _ in range(count):
        at += int(np.argmax(free_sorted[at:]))
        if not free_sorted[at]:
            break
        member = np.flatnonzero((d @ d[order[at]] >= cos_r) & free)
        free[member] = False
        free_sorted[rank[member]] = False
        w = ex_y[member]
        if w.sum() < floor:  # too weak to pay for its shading: it stays in the residual
            continue
        c = (d[member] * w[:, None]).sum(axis=0)
        dirs.append(c / max(float(np.linalg.norm(c)), 1e-30))
        energies.append(e_dw[member].sum(axis=0))
        taken[member] = True
    if not dirs:
        return np.zeros((0, 3)), np.zeros((0, 3)), faces
    out = np.array(faces, np.float32, order="C")  # the residual: the input but where a light took its excess
    flat = out.reshape(-1, out.shape[-1])
    flat[idx[taken], :3] = rgb[idx[taken]] - excess[taken]
    return np.array(dirs), np.array(energies), out


@lru_cache(maxsize=64)
def prefilter_weight(roughness: float, samples: int = 4096) -> float:
    """W(alpha) = E[max(n.l, 0)] over the prefilter's GGX samples (n = v): a point light of energy E at l
    adds E (n.l) D(h) / (4 W) to a prefiltered level read along n (`specular.prefilter_level`'s estimator)."""
    alpha = max(float(roughness) ** 2, 1e-4)
    h = specular.ggx_half_vectors(specular.hammersley(samples), alpha)
    return float(np.maximum(2.0 * h[:, 2] ** 2 - 1.0, 0.0).mean())


def ggx_light(n: np.ndarray, v: np.ndarray, l: np.ndarray, f0: np.ndarray, roughness: float) -> np.ndarray:
    """(..., 3) f(v, l) (n.l) of the pbr GGX (height-correlated Smith, Schlick F) for a unit point light."""
    alpha = max(float(roughness) ** 2, 1e-4)
    nol = np.sum(n * l, axis=-1)
    nov = np.clip(np.sum(n * v, axis=-1), 1e-4, 1.0)
    h = v + l
    h = h / np.maximum(np.linalg.norm(h, axis=-1, keepdims=True), 1e-30)
    noh = np.sum(n * h, axis=-1)
    voh = np.clip(np.sum(v * h, axis=-1), 0.0, 1.0)
    nol_c = np.maximum(nol, 1e-8)
    vis = specular.smith_ggx_correlated(nov, nol_c, alpha)
    f = f0 + (1.0 - f0) * ((1.0 - voh) ** 5)[..., None]
    return np.where((nol > 0)[..., None], f * (specular.ggx_d(noh, alpha) * vis * nol_c)[..., None], 0.0)


def kernel_constants(level_roughness, lo: int, hi: int) -> tuple[float, float, float, float]:
    """object.frag's `preKernel`: (alpha, 1 / (4 W)) of the prefiltered levels lo and hi."""
    out = []
    for i in (lo, hi):
        r = float(level_roughness[i]) if level_roughness else 0.0
        out += [max(r * r, 1e-4), 1.0 / (4.0 * prefilter_weight(r))]
    return tuple(out)


def direct(n: np.ndarray, v: np.ndarray, dirs: np.ndarray, energies: np.ndarray, f0: np.ndarray,
           roughness: float) -> np.ndarray:
    """(..., 3) the lights' GGX reflection toward v (object.frag's `direct`)."""
    out = np.zeros(n.shape[:-1] + (3,))
    for d, e in zip(dirs, energies, strict=True):
        out += e * ggx_light(n, v, np.broadcast_to(d, n.shape), f0, roughness)
    return out


def take_out(pre: np.ndarray, r: np.ndarray, dirs: np.ndarray, energies: np.ndarray,
             consts: tuple[float, float, float, float], t: float) -> np.ndarray:
    """The prefiltered read `pre` (..., 3) along r with the lights' share taken out (clamped at 0)."""
    a_lo, w_lo, a_hi, w_hi = consts
    for d, e in zip(dirs, energies, strict=True):
        rol = np.sum(r * d, axis=-1)
        h = r + d
        noh = np.sum(r * h, axis=-1) / np.maximum(np.linalg.norm(h, axis=-1), 1e-30)
        k = (1 - t) * specular.ggx_d(noh, a_lo) * w_lo + t * specular.ggx_d(noh, a_hi) * w_hi
        pre = pre - e * np.where(rol > 0, rol * k, 0.0)[..., None]
    return np.maximum(pre, 0.0)


def realtime_lights(cube, count: int, roughness: float):
    """(directions, energies, `preKernel` constants, share) of realtime pbr on a prefiltered chain `cube`
    (lights from its level 0, the unfiltered source), or None: no lights asked for, or a single-level cube
    (no prefilter whose share could be taken out). Between the unfiltered level 0 and level 1 (roughness
    under level 1's) only the filtered level's part, the blend weight `share`, becomes lights: level 0
    keeps its light texels (no kernel takes them out of a mirror), so the lights fade out toward a mirror
    instead of doubling its sun."""
    from .material import prefilter_levels

    n_levels = cube.level_count
    if count <= 0 or n_levels <= 1:
        return None
    rough = list(cube.roughness) or [i / (n_levels - 1) for i in range(n_levels)]
    lo, hi, t = prefilter_levels(rough, n_levels, roughness)
    share = 1.0
    consts = list(kernel_constants(rough, lo, hi))
    if rough[lo] <= 0.0:
        share = t if hi != lo else 0.0
        consts[1] = 0.0
    if share <= 0.0:
        return None
    dirs, energies, _ = extract(cube.faces, count)
    return dirs, energies, tuple(consts), share


def accurate_lights(faces: np.ndarray, count: int, roughness: float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(directions, energies, residual faces) of `accurate` pbr's power-of-two source faces; none under
    `ACCURATE_MIN_ROUGHNESS`, whose lobes are narrower than a light's cluster (a point light's highlight
    would shrink below a pixel and the sun vanish from a near-mirror; the samples see it there)."""
    if count <= 0 or roughness < ACCURATE_MIN_ROUGHNESS:
        return np.zeros((0, 3)), np.zeros((0, 3)), faces
    return extract(faces, count, radius=RADIUS_ACCURATE)


def residual_prefilter(cube, count: int, roughness: float, ctx=None):
    """(directions, energies, residual level) of realtime pbr on a prefiltered chain `cube`: the lights
    from its level 0 (the unfiltered source; `THRESHOLD_OWN`, `MIN_SHARE_OWN`) and the residual (level 0
    without them) prefiltered at exactly `roughness` (`specular.prefilter_level`, at the size of the
    chain's level below it), read in place of the chain. Taking the lights' analytic share out of the
    chain's levels (`take_out`) missed the filtered importance sampling's wider tails and blended two
    levels' kernels (ennis metal 0.3: 43 % RMS against 34 % with the residual's own levels, 24 % at the
    exact roughness; 12 % with the lower threshold). None where the old path stays: no lights asked for or
    found, a single-level cube, or a roughness under level 1's (toward a mirror the lights fade out,
    `realtime_lights`). Cached: the prefilter is numpy work when the material or environment changes."""
    from .material import prefilter_levels

    n_levels = cube.level_count  # the chain's levels themselves are never read here (they may be deferred)
    if count <= 0 or n_levels <= 1:
        return None
    rough = list(cube.roughness) or [i / (n_levels - 1) for i in range(n_levels)]
    lo = prefilter_levels(rough, n_levels, roughness)[0]
    if rough[lo] <= 0.0:
        return None
    top = cube.faces
    key = (id(top), int(count), float(roughness))
    hit = _RESIDUAL_CACHE.get(key)
    if hit is not None and hit[0] is top:
        return hit[1]
    dirs, energies, residual = extract(top, count, THRESHOLD_OWN, min_share=MIN_SHARE_OWN)
    out = None
    if len(dirs):
        chain = specular.source_chain(np.asarray(residual[..., :3], np.float32))
        level = _prefilter(chain, residual_size(cube.level_size(lo), roughness), float(roughness), ctx)
        out = (dirs, energies, level)
    if len(_RESIDUAL_CACHE) >= _RESIDUAL_CACHE_SIZE:
        _RESIDUAL_CACHE.pop(next(iter(_RESIDUAL_CACHE)))
    _RESIDUAL_CACHE[key] = (top, out)
    return out


def residual_size(chain_size: int, roughness: float) -> int:
    """Face size of the residual's own level: the chain's level below the roughness, at most the power of two
    whose face-centre texel (2 / n radians) is `RESIDUAL_PITCH` x the perceptual roughness (n >= 16 / r).

    Why: the level's size came from the chain's, so a 256^2 chain put r 0.3's level at 128^2, four times the
    texels (and llvmpipe time: ~0.15 s of the issue-10 chain's render) of the 64^2 a 128^2 chain gives, for
    0.00-0.03 points of RMS against the path tracer (`docs/make_accuracy.py --specular-size 256`, the five
    probes). The cap never bites on a 128^2 six-level chain (the node's default, where every accuracy figure
    is measured: its level below any r is at most 16 / r), so those images are unchanged."""
    r = max(float(roughness), 1e-3)
    cap = 1 << max(0, math.ceil(math.log2(2.0 / (RESIDUAL_PITCH * r))))
    return int(max(1, min(int(chain_size), cap)))


def _prefilter(chain: list[np.ndarray], size: int, roughness: float, ctx) -> np.ndarray:
    """The residual's level: the GPU pass where a GL context is given and the chain is a power of two
    (same samples and lods as numpy's, equal to ~1e-7; a roughness drag then costs ~20 ms instead of
    0.2-0.6 s of numpy a move), else `specular.prefilter_level`. Only the mips some sample reads are
    uploaded (as `specular_gl.prefilter_gl` does): at roughness 0.3 from a 256^2 source every lod is
    over 2, so the 256^2 and 128^2 levels, 15/16 of the upload, were written and never read."""
    n = chain[0].shape[1]
    if ctx is not None and n & (n - 1) == 0:
        from .specular_gl import ChainTexture, _run_level, sample_table

        table, total = sample_table(RESIDUAL_SAMPLES, roughness, n)
        base = first_read_level(table, len(chain))
        table[:, 3] -= base  # lods relative to the first uploaded mip; GL clamps at the chain's end as before
        with ChainTexture(ctx, chain[base:]) as env:
            return _run_level(env, size, table, total)
    return specular.prefilter_level(chain, size, roughness, RESIDUAL_SAMPLES)


def first_read_level(table: np.ndarray, levels: int) -> int:
    """The finest mip a prefilter sample table (K, 4: half vector, lod) reads: trilinear at lod L reads
    levels floor(L) and floor(L) + 1, and lods under 0 read level 0."""
    if not len(table):
        return 0
    return int(min(max(0.0, math.floor(float(table[:, 3].min()))), levels - 1))

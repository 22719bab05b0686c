"""Bracketed exposures to one HDR image: camera response recovery and weighted merging.

Debevec & Malik 1997 ("Recovering High Dynamic Range Radiance Maps from Photographs") solve, in
the least-squares sense, g(Z_ij) = ln E_i + ln t_j for the log inverse response g over the code
values, with a hat weighting w(z) and a smoothness term lambda * g''(z). Robertson, Borman &
Stevenson 1999 iterate E_i = sum_j w t_j I(Z_ij) / sum_j w t_j^2 and I(m) = mean of E_i t_j over
the samples with code m. Both curves are known only up to a scale; they are pinned so that the
middle code value means the exposure an sRGB camera would give it, so an sRGB camera's recovered
curve lands on the `srgb` one.

Everything works on code values z in [0, 1] quantised to `LEVELS` bins (8-bit brackets exactly,
16-bit ones binned for the recovery and interpolated for the merge).
"""

from __future__ import annotations

import math
import re
from fractions import Fraction

import numpy as np

from nodeibl.color import luminance, srgb_decode

RESPONSES = ("debevec", "robertson", "srgb", "linear")
WEIGHTINGS = ("auto", "hat", "gaussian", "uniform")
LEVELS = 256
MID = (LEVELS - 1) / 2


_ANCHOR = float(srgb_decode(np.array(0.5), np.float64))  # exposure an sRGB camera records as code 0.5


def parse_times(text: str) -> list[float]:
    """'1/60, 1/15, 0.25, 1' -> seconds. ValueError names the bad entry."""
    out = []
    for part in re.split(r"[,\s;]+", text.strip()):
        if not part:
            continue
        try:
            v = float(Fraction(part)) if "/" in part else float(part)
        except (ValueError, ZeroDivisionError):
            raise ValueError(f"cannot read exposure time {part!r} (seconds, e.g. 0.5 or 1/60)") from None
        if not math.isfinite(v) or v <= 0:
            raise ValueError(f"exposure time {part!r} must be a positive number of seconds")
        out.append(v)
    return out


def weights(weighting: str = "hat", levels: int = LEVELS, response: str = "debevec") -> np.ndarray:
    """w(z) per level, 0 at both ends (clipped codes): Debevec's hat (z - zmin or zmax - z), the Gaussian
    bump Robertson et al. use (OpenCV's form: exp(-4 (2z/zmax - 1)^2), shifted and scaled to 0 at the
    ends, 1 in the middle) or flat. `auto`: gaussian for robertson (its iteration drifts with the hat),
    hat otherwise."""
    if weighting not in WEIGHTINGS:
        raise ValueError(f"weighting must be one of {', '.join(WEIGHTINGS)}; got {weighting!r}")
    if weighting == "auto":
        weighting = "gaussian" if response == "robertson" else "hat"
    z = np.arange(levels, dtype=np.float64)
    if weighting == "hat":
        w = np.minimum(z, levels - 1 - z)
    elif weighting == "gaussian":
        e4 = math.exp(4.0)
        w = (np.exp(-4.0 * (2.0 * z / (levels - 1) - 1.0) ** 2) * e4 - 1.0) / (e4 - 1.0)
    else:
        w = np.ones(levels)
    w[0] = w[-1] = 0.0
    return w


def to_levels(z: np.ndarray, levels: int = LEVELS) -> np.ndarray:
    """Code values in [0, 1] -> nearest bin index."""
    return np.clip(np.rint(np.asarray(z, np.float64) * (levels - 1)), 0, levels - 1).astype(np.int64)


def choose_samples(zi: np.ndarray, log_t: np.ndarray, count: int) -> np.ndarray:
    """Pixel indices whose radiance is evenly spaced in log over the whole recoverable range.

    zi is (P, N) bins. A rough log radiance (mean of ln(z) - ln t over the unclipped brackets, as if
    the camera were linear) only orders the pixels; even spacing in it gives the dark and bright
    ends as many samples as the common middle (sampling by rank starves them and bends the curve)."""
    levels_max = LEVELS - 1
    ok = (zi > 0) & (zi < levels_max)
    lz = np.log(np.maximum(zi, 1) / levels_max) - log_t[:, None]
    rough = np.where(ok, lz, 0.0).sum(axis=0) / np.maximum(ok.sum(axis=0), 1)
    good = np.flatnonzero(ok.any(axis=0))
    if good.size == 0:
        good = np.arange(zi.shape[1])
    r = rough[good]
    order = np.argsort(r, kind="stable")
    targets = np.linspace(r[order[0]], r[order[-1]], min(count, good.size))
    idx = np.searchsorted(r[order], targets).clip(0, order.size - 1)
    return good[order[np.unique(idx)]]


def debevec_response(zi: np.ndarray, log_t: np.ndarray, smoothness: float, w: np.ndarray) -> np.ndarray:
    """Least-squares g (LEVELS,) from samples zi (P, N) of N pixels at P exposures, g(MID) = 0.

    Unknowns: g(0..L-1) and ln E of each sample. Rows: w(z) (g(z) - ln E_i) = w(z) ln t_j per sample
    and exposure, one row pinning g at the middle code, and lam w(z) g''(z) = 0 for the inner codes.
    Every row has at most three non-zeros, so the normal equations are accumulated directly."""
    p_count, n = zi.shape
    levels = w.size
    z = zi.reshape(-1)
    wij = w[z]
    data_cols = np.stack([z, levels + np.tile(np.arange(n), p_count), np.zeros_like(z)], axis=1)
    data_vals = np.stack([wij, -wij, np.zeros_like(wij)], axis=1)
    lam = float(smoothness)  # Debevec & Malik (and OpenCV) scale the g'' rows by lambda itself
    zz = np.arange(1, levels - 1)
    smooth_cols = np.stack([zz - 1, zz, zz + 1], axis=1)
    smooth_vals = lam * w[zz][:, None] * np.array([1.0, -2.0, 1.0])
    pin_cols = np.array([[int(MID), int(MID) + 1, 0]])  # g between the two middle codes is 0
    pin_vals = np.array([[0.5, 0.5, 0.0]])
    cols = np.concatenate([data_cols, smooth_cols, pin_cols])
    vals = np.concatenate([data_vals, smooth_vals, pin_vals])
    rhs = np.concatenate([wij * np.repeat(log_t, n), np.zeros(levels - 2), [0.0]])
    size = levels + n
    ata = np.zeros((size, size))
    atb = np.zeros(size)
    for k in range(3):
        np.add.at(atb, cols[:, k], vals[:, k] * rhs)
        for m in range(3):
            np.add.at(ata, (cols[:, k], cols[:, m]), vals[:, k] * vals[:, m])
    # the ln E block is diagonal (a sample only meets itself): eliminate it (Schur complement)
    d = np.diag(ata)[levels:]
    if np.all(d > 0):
        c = ata[:levels, levels:]
        g = np.linalg.solve(ata[:levels, :levels] - (c / d) @ c.T, atb[:levels] - c @ (atb[levels:] / d))
    else:  # a sample with no weighted code: the minimum-norm least squares of the whole system
        g = np.linalg.lstsq(ata, atb, rcond=None)[0][:levels]
    return _monotone(g)


def robertson_response(zi: np.ndarray, times: np.ndarray, w: np.ndarray, iterations: int = 30) -> np.ndarray:
    """Robertson's iteration on (P, N) bins; returns ln I (LEVELS,) with ln I(MID) = 0."""
    levels = w.size
    curve = np.linspace(0.0, 2.0, levels)  # linear start, I(MID) = 1
    t = times[:, None]
    wz = w[zi]
    den = (wz * t * t).sum(axis=0)
    den = np.where(den > 0, den, 1.0)
    counts = np.bincount(zi.ravel(), minlength=levels)
    filled = counts > 0
    for _ in range(iterations):
        e = (wz * t * curve[zi]).sum(axis=0) / den
        sums = np.bincount(zi.ravel(), weights=(e[None, :] * t).ravel(), minlength=levels)
        new = np.where(filled, sums / np.maximum(counts, 1), 0.0)
        new = np.interp(np.arange(levels), np.flatnonzero(filled), new[filled])
        mid = np.interp(MID, np.arange(levels), new)
        if mid <= 0:
            break
        curve = new / mid
    return _monotone(np.log(np.maximum(curve, 1e-12)))


def _monotone(g: np.ndarray) -> np.ndarray:
    """A response is monotone: repair small non-monotone wiggles at the poorly sampled ends."""
    mid = int(MID)
    out = g.copy()
    out[mid:] = np.maximum.accumulate(out[mid:])
    out[: mid + 1] = np.minimum.accumulate(out[: mid + 1][::-1])[::-1]
    return out


def log_response(kind: str, zi: np.ndarray | None, times: np.ndarray, smoothness: float,
                 w: np.ndarray, samples: int = 256) -> np.ndarray:
    """ln exposure per level (LEVELS, C) for one kind, pinned so the middle code is srgb's exposure.

    zi is (P, H*W, C) bins (used by debevec/robertson only)."""
    x = np.arange(w.size) / (w.size - 1)
    if kind == "linear":
        g = np.log(np.maximum(x, 0.5 / (w.size - 1)))[:, None]
        return np.repeat(g, 3 if zi is None else zi.shape[2], axis=1)
    if kind == "srgb":
        g = np.log(np.maximum(srgb_decode(x, np.float64), srgb_decode(0.5 / (w.size - 1), np.float64)))[:, None]
        return np.repeat(g, 3 if zi is None else zi.shape[2], axis=1)
    if zi is None:
        raise ValueError(f"response {kind} needs the brackets")
    curves = []
    for c in range(zi.shape[2]):
        ch = zi[:, :, c]
        if kind == "debevec":
            g = debevec_response(ch[:, choose_samples(ch, np.log(times), samples)], np.log(times), smoothness, w)
        elif kind == "robertson":
            step = max(1, ch.shape[1] // 65536)
            g = robertson_response(ch[:, ::step], times, w)
        else:
            raise ValueError(f"response must be one of {', '.join(RESPONSES)}; got {kind!r}")
        curves.append(g)
    g = np.stack(curves, axis=1)
    g_mid = 0.5 * (g[int(MID)] + g[int(MID) + 1])
    return g - g_mid + math.log(_ANCHOR)


def merge(codes: list[np.ndarray], times: np.ndarray, log_g: np.ndarray, w: np.ndarray,
          domain: str = "log", progress=None) -> np.ndarray:
    """Weighted merge of code-value images (H, W, C) in [0, 1] with ln-response log_g (L, C).

    `log`: Debevec's ln E = sum w (g(z) - ln t) / sum w; `linear`: Robertson's sum w t X / sum w t^2.
    A pixel clipped in every bracket takes the shortest exposure if bright, the longest if dark."""
    levels = w.size
    grid = np.arange(levels, dtype=np.float64)
    shape = codes[0].shape
    num = np.zeros(shape)
    den = np.zeros(shape)
    order = np.argsort(times)
    for j, z in enumerate(codes):
        f = np.clip(np.asarray(z, np.float64), 0, 1) * (levels - 1)
        fi = np.rint(f).astype(np.intp)
        exact = bool(np.abs(f - fi).max() < 1e-4) if f.size else True  # 8-bit codes: table lookups
        wz = w[fi] if exact else np.interp(f, grid, w)
        for c in range(shape[2]):
            g = log_g[fi[:, :, c], c] if exact else np.interp(f[:, :, c], grid, log_g[:, c])
            if domain == "log":
                num[:, :, c] += wz[:, :, c] * (g - math.log(times[j]))
                den[:, :, c] += wz[:, :, c]
            else:
                num[:, :, c] += wz[:, :, c] * times[j] * np.exp(g)
                den[:, :, c] += wz[:, :, c] * times[j] ** 2
        if progress is not None:
            progress((j + 1) / len(codes))
    with np.errstate(invalid="ignore", divide="ignore"):
        est = num / den
    if domain == "log":
        est = np.exp(est)
    none = den <= 0
    if none.any():
        # saturated everywhere: the top code in the shortest bracket (a lower bound); black everywhere:
        # half the exposure of code 1 in the longest (the recovered curve says nothing below code 1)
        short, long_ = order[0], order[-1]
        bright = np.clip(np.asarray(codes[short], np.float64), 0, 1) >= 0.5
        top = np.exp(log_g[-1]) / times[short]
        bottom = 0.5 * np.exp(log_g[1]) / times[long_]
        est = np.where(none, np.where(bright, top, bottom), est)
    return est.astype(np.float32)


def merge_exposures(codes: list[np.ndarray], times: list[float], response: str = "debevec",
                    smoothness: float = 10.0, weighting: str = "auto",
                    progress=None) -> tuple[np.ndarray, np.ndarray, dict]:
    """Brackets (code values in [0, 1], (H, W, C) each) + seconds -> (HDR image, exposure curve
    (LEVELS, C) linear, info). Raises ValueError for mismatched input. `progress(fraction, what)`
    is called after the response recovery and after each bracket's merge (it may raise to cancel)."""
    if len(codes) < 2:
        raise ValueError(f"needs at least two brackets, got {len(codes)}")
    if len(times) != len(codes):
        raise ValueError(f"{len(times)} exposure times for {len(codes)} images")
    shape = codes[0].shape
    for i, z in enumerate(codes):
        if z.shape != shape:
            raise ValueError(f"bracket {i} is {z.shape[1]}x{z.shape[0]}x{z.shape[2]}, bracket 0 is "
                             f"{shape[1]}x{shape[0]}x{shape[2]}: brackets must have the same size")
    t = np.asarray(times, np.float64)
    w = weights(weighting, response=response)
    zi = None
    if response in ("debevec", "robertson"):
        zi = np.stack([to_levels(z).reshape(-1, shape[2]) for z in codes])
    log_g = log_response(response, zi, t, smoothness, w)
    if progress is not None:
        progress(0.3, "response")
    step = None if progress is None else (lambda f: progress(0.3 + 0.6 * f, "merge"))
    image = merge(codes, t, log_g, w, "linear" if response == "robertson" else "log", step)
    zq = zi if zi is not None else np.stack([to_levels(z).reshape(-1, shape[2]) for z in codes])
    unweighted = (w[zq] > 0).sum(axis=0) == 0  # (pixels, C): no bracket says anything
    bright = zq[int(np.argmin(t))] > MID
    info = {"brackets": len(codes), "response": response, "stops_spanned": round(math.log2(t.max() / t.min()), 3),
            "pixels_saturated_everywhere": int((unweighted & bright).any(axis=1).sum()),
            "pixels_dark_everywhere": int((unweighted & ~bright).any(axis=1).sum())}
    return image, np.exp(log_g).astype(np.float32), info


def log_luminance_rms(est: np.ndarray, truth: np.ndarray, mask: np.ndarray) -> float:
    """RMS of the ln(luminance) error of a merge after the best global scale, over `mask` (pixels where
    either is not positive are left out): the accuracy measure of the merge tests and benchmark."""
    a, b = luminance(np.asarray(est, np.float32)), luminance(np.asarray(truth, np.float32))
    ok = mask & (a > 0) & (b > 0)
    d = np.log(a[ok]) - np.log(b[ok])
    d -= d.mean()
    return float(np.sqrt(np.mean(d * d)))


def filmic_response(x: np.ndarray) -> np.ndarray:
    """A made-up, non-sRGB monotone camera curve (toe, shoulder, gamma 1/1.6) for synthetic brackets."""
    x = np.clip(np.asarray(x, np.float64), 0, None)
    return np.clip((x * 1.6 / (x + 0.6)) ** (1 / 1.6), 0, 1)


def synthetic_brackets(radiance: np.ndarray, times: list[float], key: float = 0.25,
                       response=filmic_response, bits: int = 8) -> list[np.ndarray]:
    """Photograph linear radiance (H, W, 3) at `times` through `response`, quantised to `bits`.

    The exposure is scaled so the log-average luminance reaches `key` at t = 1. Returns integer arrays."""
    from ..stats import luminance

    lum = luminance(np.asarray(radiance, np.float32))
    pos = lum[lum > 0]
    scale = key / float(np.exp(np.mean(np.log(pos)))) if pos.size else 1.0
    top = 2**bits - 1
    dtype = np.uint8 if bits <= 8 else np.uint16
    return [np.rint(response(np.asarray(radiance, np.float64) * scale * t) * top).astype(dtype) for t in times]

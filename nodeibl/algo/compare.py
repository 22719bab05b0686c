"""Image comparison: signed relative luminance error (heat map + stats) and, optionally, HDR-FLIP.

The numbers are those issue 13 measures the real-time shaders by: over the pixels both images cover
fully (alpha >= `coverage`, or all pixels of images without alpha), with Y the Rec. 709 luminance,

    e = (Y_test - Y_ref) / Y_ref                          per pixel (pixels with Y_ref <= eps skipped)
    mean = mean(e), rms = sqrt(mean(e^2))                 the per-pixel relative error
    luminance_ratio = sum(Y_test) / sum(Y_ref)            the integrated brightness
    rms_normalized = sqrt(mean(|test - ref|^2)) / mean(|ref|)   RGB, relative to the mean level

and the same per region of a grid x grid split of the frame (regions without pixels are left out).
"""

from __future__ import annotations

import numpy as np

from ..stats import luminance

EPS = 1e-8
NEGATIVE = np.array([0.15, 0.35, 1.0])  # test darker than the reference
POSITIVE = np.array([1.0, 0.25, 0.1])  # test brighter
NEUTRAL = np.array([1.0, 1.0, 1.0])
OUTSIDE = np.array([0.05, 0.05, 0.05])  # pixels not compared


def mask(test: np.ndarray, ref: np.ndarray, coverage: float) -> np.ndarray:
    """Pixels compared: both covered at least `coverage` (alpha channel; all pixels without one) with a
    finite test pixel and a positive reference luminance."""
    m = np.ones(ref.shape[:2], bool)
    for img in (test, ref):
        if img.shape[2] == 4:
            m &= img[..., 3] >= coverage
    m &= np.all(np.isfinite(test[..., :3]), axis=-1) & (luminance(ref) > EPS)
    return m


def relative_error(test: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Signed per-pixel relative luminance error (test - ref) / ref, float64."""
    yt = luminance(test).astype(np.float64)
    yr = luminance(ref).astype(np.float64)
    return (yt - yr) / np.maximum(yr, EPS)


def _summary(e: np.ndarray, t: np.ndarray, r: np.ndarray) -> dict:
    yt, yr = luminance(t).astype(np.float64), luminance(r).astype(np.float64)
    d = t[:, :3].astype(np.float64) - r[:, :3]
    return {"pixels": int(e.size), "mean": float(e.mean()), "rms": float(np.sqrt(np.mean(e * e))),
            "max_abs": float(np.abs(e).max()), "luminance_ratio": float(yt.sum() / max(yr.sum(), EPS)),
            "rms_normalized": float(np.sqrt(np.mean(d * d)) / max(float(np.mean(np.abs(r[:, :3]))), EPS))}


def compare(test: np.ndarray, ref: np.ndarray, coverage: float = 0.999, grid: int = 3) -> tuple[np.ndarray, dict]:
    """(per-pixel signed relative error with NaN outside the mask, stats dict)."""
    if test.shape[:2] != ref.shape[:2]:
        raise ValueError(f"images differ in size: {test.shape[1]}x{test.shape[0]} vs {ref.shape[1]}x{ref.shape[0]}")
    m = mask(test, ref, coverage)
    e = np.full(ref.shape[:2], np.nan)
    if not m.any():
        return e, {"pixels": 0}
    e[m] = relative_error(test[m][None], ref[m][None])[0]
    stats = _summary(e[m], test[m], ref[m])
    h, w = m.shape
    regions = []
    for gy in range(grid):
        for gx in range(grid):
            ys = slice(gy * h // grid, (gy + 1) * h // grid)
            xs = slice(gx * w // grid, (gx + 1) * w // grid)
            rm = m[ys, xs]
            if rm.any():
                s = _summary(e[ys, xs][rm], test[ys, xs][rm], ref[ys, xs][rm])
                regions.append({"region": [gx, gy], "pixels": s["pixels"], "mean": s["mean"], "rms": s["rms"],
                                "luminance_ratio": s["luminance_ratio"]})
    stats["regions"] = regions
    return e, stats


def heat_map(err: np.ndarray, scale: float) -> np.ndarray:
    """(H, W, 3) linear colours: white at 0, blue toward -scale (darker), red toward +scale (brighter),
    saturated beyond; near-black where nothing was compared."""
    t = np.clip(np.nan_to_num(err, nan=0.0) / max(scale, EPS), -1.0, 1.0)[..., None]
    a = np.abs(t)
    col = np.where(t < 0, NEGATIVE, POSITIVE)
    out = NEUTRAL * (1 - a) + col * a
    out[np.isnan(err)] = OUTSIDE
    return out.astype(np.float32)


def flip(test: np.ndarray, ref: np.ndarray, ppd: float = 67.0) -> tuple[np.ndarray, float]:
    """HDR-FLIP (flip-evaluator) error map (H, W) in [0, 1] and its mean; ImportError if not installed."""
    import flip_evaluator

    r = np.ascontiguousarray(np.maximum(np.nan_to_num(ref[..., :3]), 0.0), np.float32)
    t = np.ascontiguousarray(np.maximum(np.nan_to_num(test[..., :3]), 0.0), np.float32)
    fmap, mean, _ = flip_evaluator.evaluate(r, t, "HDR", inputsRGB=False, applyMagma=False,
                                            parameters={"ppd": float(ppd)})
    fmap = np.asarray(fmap, np.float32)
    return (fmap[..., 0] if fmap.ndim == 3 else fmap), float(mean)

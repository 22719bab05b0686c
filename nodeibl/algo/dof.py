"""Thin-lens depth of field from a render and its linear view depth (the seed's future work, 5.2).

Circle of confusion (diameter on the sensor) of a point at depth z with the lens focused at z_f:

    c = A * f / (z_f - f) * |z - z_f| / z,    A = f / N (aperture diameter)

i.e. c grows linearly with |1/z - 1/z_f| (c = A f z_f / (z_f - f) * |1/z - 1/z_f|); in pixels it is
scaled by image height / sensor height. Scene units are metres; f and the sensor are in mm.

The blur is a scatter written as a gather: every pixel q spreads its colour evenly over its own
disc (radius r_q = c_q / 2, an antialiased edge, weights normalised by the disc's area, so a blurred
point keeps its energy). A pixel p collects q when q's disc reaches it, except that a source behind p
only spreads as far as p's own radius: sharp foreground stays sharp against a blurred background, and
the background does not bleed over it (no halo at depth edges), while a blurred foreground still
spreads over whatever is behind it.
"""

from __future__ import annotations

import math

import numpy as np


def focal_length_from_fov(fov_deg: float, sensor_mm: float) -> float:
    """Focal length (mm) that gives the vertical field of view `fov_deg` on a sensor `sensor_mm` high."""
    return 0.5 * sensor_mm / math.tan(math.radians(fov_deg) / 2)


def coc_pixels(depth: np.ndarray, focus: float, f_stop: float, focal_mm: float, sensor_mm: float,
               height_px: int) -> np.ndarray:
    """Circle-of-confusion diameter in pixels for linear depths (scene units = metres; inf allowed)."""
    f = focal_mm / 1000.0
    if focus <= f:
        raise ValueError(f"focus distance {focus:g} m must be beyond the focal length {f:g} m")
    z = np.asarray(depth, np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(z > 0, 1.0 / z, np.inf)
    k = (f / f_stop) * f * focus / (focus - f) * height_px / (sensor_mm / 1000.0)
    return (k * np.abs(inv - 1.0 / focus)).astype(np.float32)


def _disc_weight(r: np.ndarray, dist: float) -> np.ndarray:
    """Coverage of an offset at `dist` by a disc of radius r (1 inside, a one-pixel linear edge)."""
    return np.clip(r - dist + 0.5, 0.0, 1.0)


AREA_ROWS = 64  # radii per block of the disc-area table (each row sums exactly as in one block)


def _disc_areas(radius: int) -> tuple[np.ndarray, np.ndarray]:
    """(r grid, total weight of a disc of radius r over the integer offsets) for exact normalisation."""
    r = np.linspace(0.0, radius + 1.0, 64 * (radius + 1) + 1)
    dy, dx = np.mgrid[-radius - 1:radius + 2, -radius - 1:radius + 2]
    dist = np.sqrt(dx * dx + dy * dy).ravel()
    area = np.empty(len(r))
    for a in range(0, len(r), AREA_ROWS):  # blocks of radii: the full table was 1.1 GB at radius 64
        area[a:a + AREA_ROWS] = np.clip(r[a:a + AREA_ROWS, None] - dist[None, :] + 0.5, 0.0, 1.0).sum(axis=1)
    return r, area


def depth_of_field(rgb: np.ndarray, coc: np.ndarray, depth: np.ndarray, max_radius: int = 16,
                   cancel=None, progress=None) -> tuple[np.ndarray, dict]:
    """Blur (H, W, C) by per-pixel CoC diameters (H, W) with the occlusion rule above; returns the image
    and stats. `max_radius` (pixels) caps the disc radius; `cancel()` is called between rows of taps,
    `progress(fraction)` after each row (either may raise to cancel)."""
    rgb = np.asarray(rgb, np.float32)
    h, w, c = rgb.shape
    r = np.clip(np.nan_to_num(np.asarray(coc, np.float32) * 0.5, nan=0.0, posinf=max_radius), 0, max_radius)
    z = np.nan_to_num(np.asarray(depth, np.float32), nan=np.inf, posinf=np.inf)
    big = int(math.ceil(float(r.max()))) if r.size else 0
    grid, areas = _disc_areas(max(big, 1))
    inv_area = (1.0 / np.interp(r, grid, areas)).astype(np.float32)
    if big == 0:
        return rgb.copy(), {"max_coc_px": float(2 * r.max()) if r.size else 0.0, "taps": 1}
    pad = ((big, big), (big, big))
    rp = np.pad(r, pad)
    zp = np.pad(z, pad, constant_values=np.inf)
    ap = np.pad(inv_area, pad)  # 0 outside: off-image pixels contribute nothing
    cp = np.pad(rgb, (*pad, (0, 0)))
    num = np.zeros((h, w, c), np.float32)
    den = np.zeros((h, w), np.float32)
    taps = 0
    for dy in range(-big, big + 1):
        if cancel is not None:
            cancel()
        for dx in range(-big, big + 1):
            dist = math.hypot(dx, dy)
            if dist > big + 0.5:
                continue
            sl = (slice(big + dy, big + dy + h), slice(big + dx, big + dx + w))
            rq, zq = rp[sl], zp[sl]
            reach = np.where(zq < z, rq, np.minimum(rq, r))  # behind p: no farther than p's own disc
            wgt = _disc_weight(reach, dist) * ap[sl]
            num += wgt[..., None] * cp[sl]
            den += wgt
            taps += 1
        if progress is not None:
            progress((dy + big + 1) / (2 * big + 1))
    out = num / np.maximum(den, 1e-30)[..., None]
    return out.astype(np.float32), {"max_coc_px": round(float(2 * r.max()), 3), "taps": taps}

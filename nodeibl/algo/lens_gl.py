"""Depth of field and glare as GL passes on the engine's context (references: nodeibl.algo.dof, glare).

DOF (shaders/dof_gather.frag) is the reference's gather without approximation, made cheaper three ways:
- a source's colour is pre-multiplied by its 1 / disc area, so a tap is one multiply-add of a texel;
- every TILE x TILE tile loops only as far as the largest circle that can reach it (a tap beyond every
  reaching disc has zero weight), so in-focus regions cost a few taps;
- inside radius m - 0.5, where m is no more than the smallest circle of any source there, every
  source covers the pixel fully (weight exactly 1): each row of that inner disc is one difference of
  prefix sums (float64 split into two float32 textures, so a sun elsewhere on the row cancels
  nothing), and only the ring out to the largest circle is tapped one texel at a time.
Glare runs the reference's passes as they are: bright part, 4 bilinear taps per pass (one LINEAR
read each; a one-texel zero frame stands for the reference's zeros off the image), combine.
"""

from __future__ import annotations

import math

import numpy as np

from . import dof, glare
from .gpu_image import GpuPasses

TILE = 8


def _dilate(tiles: np.ndarray, n: int, op, fill: float) -> np.ndarray:
    """`op` (np.max / np.min) over the (2n + 1)^2 tiles around each tile, `fill` beyond the grid."""
    th, tw = tiles.shape
    p = np.pad(tiles, n, constant_values=fill)
    rows = op(np.stack([p[dy:dy + th] for dy in range(2 * n + 1)]), axis=0)  # separable
    return op(np.stack([rows[:, dx:dx + tw] for dx in range(2 * n + 1)]), axis=0)


def _tile_bounds(r: np.ndarray, big: int) -> np.ndarray:
    """(ceil(H/TILE), ceil(W/TILE), 2) float32 per tile: R, the largest radius of any pixel near
    enough (`big` + 0.5 pixels) to reach a pixel of the tile, and m, a radius such that every
    pixel within m - 0.5 of any pixel of the tile has a radius >= m (then every source there
    covers the pixel fully). m is the best of min(min radius over the tiles within k, k TILE + 0.5)
    for k = 0..n: tiles within k hold every pixel within k TILE (Chebyshev) of the tile."""
    h, w = r.shape
    th, tw = -(-h // TILE), -(-w // TILE)
    n = math.ceil((big + 0.5) / TILE)
    out = np.empty((th, tw, 2), np.float32)
    grid = np.zeros((th * TILE, tw * TILE), np.float32)
    grid[:h, :w] = r
    out[..., 0] = _dilate(grid.reshape(th, TILE, tw, TILE).max(axis=(1, 3)), n, np.max, 0.0)
    grid[h:, :], grid[:, w:] = np.inf, np.inf  # off the image: zeros in every texture, any radius is exact
    near = grid.reshape(th, TILE, tw, TILE).min(axis=(1, 3))
    m = np.minimum(near, 0.5)
    for k in range(1, n + 1):
        near = _dilate(near, 1, np.min, np.inf)
        m = np.maximum(m, np.minimum(near, k * TILE + 0.5))
    out[..., 1] = np.minimum(m, out[..., 0])
    return out


def _prefix_x(src: np.ndarray, rows: int = 32) -> tuple[np.ndarray, np.ndarray]:
    """Inclusive prefix sums along x in float64, split hi + lo into float32 (hi - hi' + lo - lo' then
    gives a span's sum to float32 precision even next to a bright sun: no cancellation). In bands of
    `rows` rows so the float64 temporaries stay in cache (3x faster at 1024^2 than in one go)."""
    hi, lo = np.empty_like(src), np.empty_like(src)
    for y in range(0, src.shape[0], rows):
        s = np.cumsum(src[y:y + rows], axis=1, dtype=np.float64)
        band = hi[y:y + rows]
        band[...] = s
        np.subtract(s, band, out=s)
        lo[y:y + rows] = s
    return hi, lo


def depth_of_field_gl(rgb: np.ndarray, coc: np.ndarray, depth: np.ndarray, max_radius: int = 16
                      ) -> tuple[np.ndarray, dict]:
    """`dof.depth_of_field` on the GPU: same arguments, same image (float32 sums in another order)."""
    rgb = np.asarray(rgb, np.float32)
    h, w, _ = rgb.shape
    r = np.clip(np.nan_to_num(np.asarray(coc, np.float32) * 0.5, nan=0.0, posinf=max_radius), 0, max_radius)
    z = np.nan_to_num(np.asarray(depth, np.float32), nan=np.inf, posinf=np.inf)
    big = int(math.ceil(float(r.max()))) if r.size else 0
    stats = {"max_coc_px": round(float(2 * r.max()), 3) if r.size else 0.0}
    if big == 0:
        return rgb.copy(), {**stats, "taps": 1}
    grid, areas = dof._disc_areas(big)
    inv_area = (1.0 / np.interp(r, grid, areas)).astype(np.float32)
    src = np.zeros((h + 2 * big, w + 2 * big, 4), np.float32)
    inner = src[big:big + h, big:big + w]
    np.multiply(rgb, inv_area[..., None], out=inner[..., :3])
    inner[..., 3] = inv_area
    rzp = np.zeros((h + 2 * big, w + 2 * big, 2), np.float32)
    rzp[..., 1] = np.inf
    rzp[big:big + h, big:big + w, 0] = r
    rzp[big:big + h, big:big + w, 1] = z
    bounds = _tile_bounds(r, big)
    hi, lo = _prefix_x(src)
    with GpuPasses() as g:
        texs = {"src": g.upload(src), "rz": g.upload(rzp), "tiles": g.upload(bounds), "sum_hi": g.upload(hi),
                "sum_lo": g.upload(lo)}
        img = g.read(g.run("dof_gather.frag", (w, h), texs, defines={"PAD": big, "TILE": TILE}), 3)
    taps = sum(1 for dy in range(-big, big + 1) for dx in range(-big, big + 1) if math.hypot(dx, dy) <= big + 0.5)
    return img, {**stats, "taps": taps, "gpu_taps_per_pixel": _mean_taps(bounds)}


def _mean_taps(bounds: np.ndarray) -> float:
    """Mean texel reads per pixel of the tiled loop: the ring between the inner span and the reach
    (about pi (R + 0.5)^2 - pi (m - 0.5)^2) plus 4 prefix reads per inner row."""
    outer = np.ceil(bounds[..., 0]) + 0.5
    inner = np.maximum(bounds[..., 1] - 0.5, 0.0)
    return round(float(np.mean(np.pi * (outer**2 - inner**2) + 4 * 2 * np.floor(inner))), 1)


def glare_gl(rgb: np.ndarray, threshold: float = 1.0, strength: float = 0.1, streaks: int = 4,
             angle: float = 45.0, length: float = 24.0) -> tuple[np.ndarray, np.ndarray]:
    """`glare.glare` on the GPU: (image with glare, the star layer), the same passes as the reference
    (each ray ray_passes(length) passes of 4 bilinear taps at spacing 4^k, one LINEAR read a tap)."""
    rgb = np.asarray(rgb, np.float32)
    h, w, _ = rgb.shape
    a = math.exp(-1.0 / max(length, 1e-6))
    passes = glare.ray_passes(length)
    taps = 4**passes
    norm = (1 - a**taps) / (1 - a) if a < 1 else float(taps)
    pad = (w + 2, h + 2)
    with GpuPasses() as g:
        src = g.upload(rgb)
        bright = g.run("glare_bright.frag", pad, {"src": src}, {"threshold": float(threshold)})
        layer = None
        for k in range(streaks):
            rad = math.radians(angle + 360.0 * k / streaks)
            d = (math.cos(rad), -math.sin(rad))  # as the reference: array row = texel row, y grows down
            cur = bright
            for j in range(passes):
                s = 4**j
                last = j == passes - 1
                texs = {"src": cur} if not (last and layer is not None) else {"src": cur, "base": layer}
                uniforms = {"weights": np.array([a ** (s * i) for i in range(4)], np.float32),
                            "step_px": (s * d[0], s * d[1]),
                            "scale": float(1.0 / (norm * max(streaks, 1))) if last else 1.0}
                nxt = g.run("glare_streak.frag", pad, texs, uniforms, {"HAS_BASE": int(last and layer is not None)},
                            filters={"src": "linear"})
                if cur is not bright:
                    g.free(cur)
                cur = nxt
            if layer is not None:
                g.free(layer)
            layer = cur
        outs = g.run_multi("glare_combine.frag", (w, h), 2, {"src": src, "bright": bright, "layer": layer},
                           {"strength": float(strength)})
        return g.read(outs[0], 3), g.read(outs[1], 3)

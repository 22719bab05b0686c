"""Median-cut light-probe sampling (Debevec 2005) and its variance-minimising variant
(Viriyothai & Debevec 2009), on lat-long maps, from per-region profiles.

Energy of a pixel is its luminance Y = 0.2125 R + 0.7154 G + 0.0721 B times its solid angle. The
exact per-row solid angle (2 pi / W)(cos t0 - cos t1) equals 2 sin(pi/(2H)) (2 pi / W) cos(latitude),
so this *is* Debevec's cos(latitude) weighting, without the small-angle error. Negative luminance
(which some HDR files contain) counts as zero energy.

Regions are half-open pixel rectangles (x0, y0, x1, y1).

- `median`: a region is cut across its longest side, the width measured as (x1 - x0) * cos of the
  latitude of the region's centre, at the column/row where the energy is closest to half.
- `variance`: every cut in both directions is tried and the one minimising the larger of the two
  halves' energy-weighted spatial variances sum E |p - centroid|^2 wins (the variance is the one
  colour-hdri implements; x distances are scaled by cos of the parent's central latitude, so
  distances are in angle, not in stretched pixels). The region's profiles of E, E b, E b^2 along
  the cut axis (b the other coordinate) give every candidate by cumulative sums, all candidates
  of a region in one vector expression.

Each cut reads only its region's profile (`_Tables`): one pass of the cut reads the map about
once, with no summed-area tables (five float64 SATs were 1.3 GiB and 1.4 s to build at 8K; the
regions are identical, the 8K cut is 2-2.5x faster and its memory is the float32 energy map).
A cut's halves inherit their slice of its profile (the same sums), so a half cut across the same
axis reads nothing: 64 lights read the 8K map ~3.4 times instead of 6.

The probe itself is read once (compiled kernels, `kernels.energy_pass`): that pass makes the energy
map, checks finiteness, makes the overlay's block level (`level_width`) and, from 4 Mpx, a table of
16 x 16 blocks' light sums, so the lights sum whole blocks from the table and read only the strips
along their regions' edges (`kernels.table_lights`; float32 block sums as the row sums they replace:
the lights agree to float32 rounding, the regions are the same).

Counts: each pass splits every region, as Debevec does, so 2^k gives exactly 2^k regions. For other
counts the last pass splits only the `count - current` regions with the most energy (ties: the
earlier region), so any count in 1..4096 is met exactly while the map has enough pixels.

Lights: direction = normalised energy centroid sum(E w) of the region; colour = sum L dw over the
region (so the lights add up to the map's total); pixel = where the direction falls in the map,
in continuous pixel coordinates (u W, v H).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import cubemap, kernels, pyramid
from .cube_sample import _pool

LUMA = np.array([0.2125, 0.7154, 0.0721])
METHODS = ("median", "variance")
MAX_COUNT = 4096


class NonFinitePixels(ValueError):
    """The probe holds NaN or infinite samples: no cut is defined (HDRLoad nonfinite=repair fixes them)."""


@dataclass(frozen=True)
class MedianCutResult:
    """Regions (K, 4) int (x0, y0, x1, y1), directions (K, 3), colours sum L dw (K, C),
    pixels (K, 2) (u W, v H) and energies sum Y dw (K,); optionally a display copy of the probe."""

    regions: np.ndarray
    directions: np.ndarray
    colors: np.ndarray
    pixels: np.ndarray
    energies: np.ndarray
    #: `pyramid.reduce_to_width(image, level_width)` (the copy and its scale) when asked for, else None
    level: tuple[np.ndarray, float] | None = None


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Y of an (..., 3) array with the Debevec 2005 weights."""
    return np.asarray(rgb[..., :3], dtype=np.float32) @ LUMA.astype(np.float32)


_BAND = 512  # rows per float64 block when profiles are weighted (moments)
_PARALLEL_PIXELS = 1 << 22  # from this map size on, the regions of a pass are cut on the pool's threads
#: from this map size on, the lights are summed from a table of blocks made in the energy pass
#: (`kernels.energy_pass`: the probe is not read again for them), blocks of this many pixels a side
_TABLE_PIXELS = 1 << 22
_LIGHTS_BLOCK = 16


class _Tables:
    """Region sums read straight from the energy map: each cut needs one region's profile along an
    axis (its per-column or per-row sums, with first and second moments for `variance`), which is a
    pass over that region only. Regions of one pass partition the map, so a pass of the cut reads
    the map about once, in float64 accumulations, where five (H+1) x (W+1) float64 summed-area
    tables cost 40 bytes a pixel and two passes to build (1.3 GiB at 8K); the cuts are the same.
    Moments use coordinates local to the region (variance does not depend on the origin), which
    keeps the float64 sums well conditioned on a 16K map."""

    def __init__(self, energy: np.ndarray, moments: bool) -> None:
        self.map = np.asarray(energy)
        self.h, self.w = self.map.shape
        self.moments = moments
        # the compiled profile (nodeibl/_kernels.c) reads a float32 C-contiguous map in place
        self.compiled = kernels.available() and self.map.dtype == np.float32 and self.map.flags.c_contiguous
        self._energy: dict[tuple[int, int, int, int], float] = {}
        # (region, axis) -> its profile, known without a pass: the halves of the last pass's cuts (`keep`)
        self._known: dict[tuple[tuple[int, int, int, int], int], np.ndarray] = {}
        self._next: dict[tuple[tuple[int, int, int, int], int], np.ndarray] = {}

    def energy(self, r: tuple[int, int, int, int]) -> float:
        v = self._energy.get(r)
        if v is None:
            x0, y0, x1, y1 = r
            v = float(self.map[y0:y1, x0:x1].sum(dtype=np.float64))
            self._energy[r] = v
        return v

    def cos_lat(self, r: tuple[int, int, int, int]) -> float:
        """cos(latitude) = sin(polar angle) at the region's vertical centre."""
        return math.sin(math.pi * 0.5 * (r[1] + r[3]) / self.h)

    def profile(self, r: tuple[int, int, int, int], axis: int) -> np.ndarray:
        """Energy per column (axis 0: a cut at a column) or per row (axis 1) of the region, float64."""
        known = self._known.get((r, axis))
        if known is not None:
            return known
        if self.compiled:
            return kernels.region_profile(self.map, r, axis)
        x0, y0, x1, y1 = r
        return self.map[y0:y1, x0:x1].sum(axis=axis, dtype=np.float64)

    def keep(self, r: tuple[int, int, int, int], axis: int, pos: int, prof: np.ndarray) -> None:
        """After r is cut at `pos` across `axis`: each half's profile along that axis is a slice of r's,
        the same sums over the same rows (columns) in the same order, so a half cut across the same axis
        in the next pass (about half of them) reads nothing: 6 passes over the map for 64 lights -> ~3."""
        for half in _split(r, axis, pos):
            lo = half[0] - r[0] if axis == 0 else half[1] - r[1]
            n = half[2] - half[0] if axis == 0 else half[3] - half[1]
            self._next[(half, axis)] = prof[lo:lo + n]

    def next_pass(self) -> None:
        """The halves kept in this pass are the regions of the next: forget older profiles."""
        self._known, self._next = self._next, {}

    def moment_profile(self, r: tuple[int, int, int, int], axis: int) -> np.ndarray:
        """(3, n) per column (axis 0) sums of E, E y, E y^2, or per row (axis 1) of E, E x, E x^2, with
        x, y the pixel centres relative to the region's corner."""
        x0, y0, x1, y1 = r
        sub = self.map[y0:y1, x0:x1]
        if axis == 0:
            out = np.zeros((3, x1 - x0))
            for b in range(0, y1 - y0, _BAND):
                blk = sub[b:b + _BAND].astype(np.float64)
                y = np.arange(b, b + len(blk)) + 0.5
                out += np.stack([np.ones_like(y), y, y * y]) @ blk
            return out
        x = np.arange(x1 - x0) + 0.5
        cols = np.stack([np.ones_like(x), x, x * x], axis=1)
        out = np.empty((3, y1 - y0))
        for b in range(0, y1 - y0, _BAND):
            out[:, b:b + _BAND] = (sub[b:b + _BAND].astype(np.float64) @ cols).T
        return out


def _cuttable(r: tuple[int, int, int, int]) -> bool:
    return r[2] - r[0] >= 2 or r[3] - r[1] >= 2


def _median_cut(t: _Tables, r: tuple[int, int, int, int]) -> tuple[int, int]:
    """(axis, position): axis 0 cuts at column x, axis 1 at row y."""
    x0, y0, x1, y1 = r
    wide = (x1 - x0) * t.cos_lat(r) >= (y1 - y0)
    axis = 0 if (wide and x1 - x0 >= 2) or y1 - y0 < 2 else 1
    prof = t.profile(r, axis)
    start = x0 if axis == 0 else y0
    pos = np.arange(start + 1, start + len(prof))
    part = np.cumsum(prof)[:-1]  # energy before each candidate position
    total = float(prof.sum())
    if total <= 0.0:
        cut = int(pos[len(pos) // 2])
    else:
        cut = int(pos[int(np.argmin(np.abs(part - 0.5 * total)))])
    t.keep(r, axis, cut, prof)
    return axis, cut


def _variance(e, sa, saa, sb, sbb, scale_a2: float, scale_b2: float) -> np.ndarray:
    """Energy-weighted spatial variance from the sums of E, E a, E a^2, E b, E b^2 (arrays)."""
    safe = np.where(e > 0.0, e, 1.0)
    v = scale_a2 * (saa - sa * sa / safe) + scale_b2 * (sbb - sb * sb / safe)
    return np.where(e > 0.0, np.maximum(v, 0.0), 0.0)


def _variance_cut(t: _Tables, r: tuple[int, int, int, int]) -> tuple[int, int]:
    """Cut minimising the larger half's variance sum E |p - centroid|^2 (x scaled by cos latitude)."""
    x0, y0, x1, y1 = r
    s2 = t.cos_lat(r) ** 2
    best = (math.inf, 0, 0)
    for axis, lo, hi in ((0, x0, x1), (1, y0, y1)):
        if hi - lo < 2:
            continue
        e, eb, ebb = t.moment_profile(r, axis)  # along the cut axis a: per a, sums over b
        a = np.arange(hi - lo) + 0.5
        sums = [e, e * a, e * a * a, eb, ebb]
        left = [np.cumsum(v)[:-1] for v in sums]
        right = [float(v.sum()) - lv for v, lv in zip(sums, left, strict=True)]
        sa2, sb2 = (s2, 1.0) if axis == 0 else (1.0, s2)
        cost = np.maximum(_variance(*left, sa2, sb2), _variance(*right, sa2, sb2))
        i = int(np.argmin(cost))
        if float(cost[i]) < best[0]:
            best = (float(cost[i]), axis, lo + 1 + i)
    return best[1], best[2]


def _split(r: tuple[int, int, int, int], axis: int, pos: int) -> list[tuple[int, int, int, int]]:
    x0, y0, x1, y1 = r
    if axis == 0:
        return [(x0, y0, pos, y1), (pos, y0, x1, y1)]
    return [(x0, y0, x1, pos), (x0, pos, x1, y1)]


def cut_regions(energy: np.ndarray, count: int, method: str = "median",
                progress=None) -> list[tuple[int, int, int, int]]:
    """Partition an (H, W) non-negative energy map into `count` regions (fewer only if the map has
    fewer pixels than that). `progress(fraction)` is called after each pass (it may raise to cancel)."""
    if method not in METHODS:
        raise ValueError(f"median cut method must be one of {', '.join(METHODS)}; got {method!r}")
    if not 1 <= count <= MAX_COUNT:
        raise ValueError(f"median cut count must be in 1..{MAX_COUNT}, got {count}")
    t = _Tables(energy, moments=method == "variance")
    cut = _median_cut if method == "median" else _variance_cut
    h, w = energy.shape
    regions = [(0, 0, w, h)]
    while len(regions) < count:
        candidates = [i for i, r in enumerate(regions) if _cuttable(r)]
        if not candidates:
            break
        need = count - len(regions)
        if need < len(candidates):
            energies = np.array([t.energy(regions[i]) for i in candidates])
            order = np.argsort(-energies, kind="stable")[:need]
            chosen = {candidates[i] for i in order}
        else:
            chosen = set(candidates)
        todo = [r for i, r in enumerate(regions) if i in chosen]
        if len(todo) > 1 and h * w >= _PARALLEL_PIXELS:  # a pass reads the whole map: share it out
            cuts = dict(zip(todo, _pool().map(lambda r: cut(t, r), todo), strict=True))
        else:
            cuts = {r: cut(t, r) for r in todo}
        nxt: list[tuple[int, int, int, int]] = []
        for i, r in enumerate(regions):
            nxt.extend(_split(r, *cuts[r]) if i in chosen else [r])
        regions = nxt
        t.next_pass()
        if progress is not None:
            progress(math.log2(len(regions)) / max(1.0, math.log2(count)))
    return regions


def _row_geometry(width: int, height: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per-row solid angle, sin/cos of the polar angle, and per-column (sin phi, -cos phi, 1)."""
    dw = cubemap.latlong_solid_angles(1, height)[:, 0] / width  # exact per-row solid angle
    theta = math.pi * (np.arange(height) + 0.5) / height
    phi = math.pi * (2.0 * (np.arange(width) + 0.5) / width - 1.0)
    cols = np.stack([np.sin(phi), -np.cos(phi), np.ones(width)], axis=1)
    return dw, np.sin(theta), np.cos(theta), cols


def median_cut(image: np.ndarray, count: int = 64, method: str = "median", progress=None,
               level_width: int | None = None) -> MedianCutResult:
    """Sample a lat-long probe (H, W, C>=3) into `count` directional lights (see module doc);
    `progress` as in `cut_regions`. With `level_width`, the result's `level` is the probe reduced
    to at most that width (`pyramid.reduce_to_width`), read in the energy pass when it is a block
    level (one read of a big probe instead of two)."""
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] < 3:
        raise ValueError(f"median cut needs an RGB lat-long image (H, W, 3), got shape {img.shape}")
    h, w = img.shape[:2]
    dw, sin_t, cos_t, cols = _row_geometry(w, h)
    level = table = None
    compiled = kernels.available() and img.dtype == np.float32 and img.flags.c_contiguous
    if compiled and img.shape[2] <= 16:
        # one read of the probe for the energy, the check, the overlay's block level and (a big map) the lights'
        # block table, so that neither the overlay nor the lights read it again
        k = None if level_width is None else pyramid.width_factor(w, h, level_width)
        k = k if k is not None and k > 1 else 0
        block = _LIGHTS_BLOCK if h * w >= _TABLE_PIXELS else 0
        rw = pyramid.block_row_weights(h, w, k) if k else None
        energy, finite, small, table = kernels.energy_pass(img, dw, k, rw, block, (cols, sin_t, cos_t))
        level = (small, 1.0 / k) if k else None
    elif compiled:
        energy, finite = kernels.energy_map(img, dw)  # one compiled pass: the formula below, and the check
    if compiled:
        if not finite:
            raise NonFinitePixels("the probe holds NaN or infinite pixels")
    else:
        if not np.isfinite(img.sum()) and not np.isfinite(img).all():  # one sum sees any NaN/Inf
            raise NonFinitePixels("the probe holds NaN or infinite pixels")
        energy = luminance(img)  # in place from here: a 16K probe's map is 512 MiB
        np.maximum(energy, 0.0, out=energy)
        energy *= dw[:, None].astype(np.float32)
    regions = cut_regions(energy, count, method, progress)

    c = img.shape[2]
    if kernels.available() and img.dtype == np.float32 and img.flags.c_contiguous and c <= 16:
        del energy  # the lights' pass makes each row's energies from its pixels: one read, and 4 bytes a pixel freed
        if table is not None:  # whole blocks from the table, the strips along the regions' edges from the probe
            sums = kernels.table_lights(img, table, _LIGHTS_BLOCK, regions, cols, dw, sin_t, cos_t)
        else:
            sums = kernels.region_lights(img, regions, cols, dw, sin_t, cos_t)
        dirs, energies, colors = sums[:, :3].copy(), sums[:, 3].copy(), sums[:, 4:].copy()
        for i in np.flatnonzero(energies <= 0.0):  # an all-black region: its solid-angle centroid
            x0, y0, x1, y1 = regions[i]
            m = np.outer(dw[y0:y1], cols[x0:x1].sum(axis=0))
            st = sin_t[y0:y1]
            dirs[i] = [st @ m[:, 0], cos_t[y0:y1] @ m[:, 2], st @ m[:, 1]]
        dirs /= np.maximum(np.linalg.norm(dirs, axis=1, keepdims=True), 1e-300)
    else:
        dirs, colors, energies = _region_lights(img, energy, regions, dw, sin_t, cos_t, cols)
    u, v = cubemap.direction_to_latlong_uv(dirs)
    pixels = np.stack([np.asarray(u) * w, np.asarray(v) * h], axis=1)
    if level is None and level_width is not None:
        level = pyramid.reduce_to_width(img, level_width)
    return MedianCutResult(np.array(regions, dtype=np.int64).reshape(-1, 4), dirs, colors, pixels, energies, level)


def _region_lights(img: np.ndarray, energy: np.ndarray, regions: list[tuple[int, int, int, int]],
                   dw: np.ndarray, sin_t: np.ndarray, cos_t: np.ndarray, cols: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """numpy's (directions, colours, energies) of the regions (the reference of `kernels.region_lights`)."""
    h, w, c = img.shape
    k = len(regions)
    flat = img.reshape(h, w * c)  # a region's rows are contiguous runs of (cols * C) values
    # float32 products (BLAS sgemv/sgemm on views, no copies); the per-region sums are then float64
    cols32 = cols.astype(np.float32)
    dw32 = dw.astype(flat.dtype if flat.dtype in (np.float32, np.float64) else np.float32)
    dirs = np.zeros((k, 3))
    colors = np.zeros((k, c))
    energies = np.zeros(k)
    for i, (x0, y0, x1, y1) in enumerate(regions):
        # (rows, 3): sum E sin(phi), sum E -cos(phi), sum E
        m = (energy[y0:y1, x0:x1] @ cols32[x0:x1]).astype(np.float64)
        tot = float(m[:, 2].sum())
        if tot <= 0.0:  # an all-black region: its solid-angle centroid
            m = np.outer(dw[y0:y1], cols[x0:x1].sum(axis=0))
        st = sin_t[y0:y1]
        v = np.array([st @ m[:, 0], cos_t[y0:y1] @ m[:, 2], st @ m[:, 1]])
        dirs[i] = v / max(float(np.linalg.norm(v)), 1e-300)
        colors[i] = (dw32[y0:y1] @ flat[y0:y1, x0 * c:x1 * c]).reshape(-1, c).sum(axis=0, dtype=np.float64)
        energies[i] = tot
    return dirs, colors, energies


def overlay(image: np.ndarray, regions: np.ndarray, pixels: np.ndarray,
            brightness: float | None = None) -> np.ndarray:
    """The probe (H, W, 3) with region borders (green) and light markers (red squares) drawn in.

    The probe stays HDR; lines are drawn at `brightness` (default: the 99.5th luminance percentile,
    at least 1) so they show at the exposure that shows the probe's sky, as in the seed's Figure 10.
    """
    out = np.array(np.asarray(image)[..., :3], dtype=np.float32)
    h, w = out.shape[:2]
    if brightness is None:
        brightness = max(1.0, float(np.percentile(luminance(out), 99.5)))
    green = np.array([0.0, brightness, 0.0], np.float32)
    red = np.array([brightness, 0.0, 0.0], np.float32)
    for x0, y0, x1, y1 in np.asarray(regions, dtype=np.int64):
        out[y0:y1, x0] = green
        out[y0, x0:x1] = green
        if x1 == w:
            out[y0:y1, w - 1] = green
        if y1 == h:
            out[h - 1, x0:x1] = green
    r = max(1, round(w / 256))
    for px, py in np.asarray(pixels, dtype=np.float64):
        cx, cy = min(int(px), w - 1), min(int(py), h - 1)
        out[max(0, cy - r):cy + r + 1, max(0, cx - r):cx + r + 1] = red
    return out

"""`latlong_to_cube`'s bilinear hot path (CrossToCube): cached per-size plans built from the symmetry
of the six faces rather than from 6*n*n direction vectors, so even a first call (table built) costs
little more than a cached one; blocks of face rows run on a few threads.
"""

from __future__ import annotations

import threading
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from .cube_conventions import _FACE_TABLE, _texel_centres, direction_to_latlong_uv, face_directions
from .cube_sample import _channels, _latlong_plan, _pool, bilinear_gather, pad_latlong

_SCRATCH = threading.local()
_TEXELS_PER_TASK = 1 << 14  # face rows per task: 32 at 512^2, so the scratch stays in L2


class _Specials(NamedTuple):
    """Texels whose 2x2 block wraps around u = 0 or is clamped at a pole, with explicit taps: computed
    apart from the main loop and written over its result."""

    texel: np.ndarray  # (K,) flat index into (6*n*n)
    taps: np.ndarray  # (4, K) flat pixel indices
    weights: np.ndarray  # (2, K) float32 fx, fy


class _SidePlan(NamedTuple):
    """+X, -X, +Z, -Z: texel (r, c) of face k blends the 2x2 block at pixel row[r, c] + col[k][c]
    (pixels t, t+1, t+W, t+W+1; one index array taken from four shifted views of the image, so the
    inner loop does no index arithmetic) by fx[k][c] across and fy[r, c] down. v is the same on all
    four faces and u depends on the column only, so `row` and `fy` are shared."""

    row: np.ndarray  # (n, n) int32: flat offset of the upper row
    fy: np.ndarray  # (n, n) float32
    col: tuple[np.ndarray, ...]  # per side face (n,) int32
    fx: tuple[np.ndarray, ...]  # per side face (n,) float32
    specials: _Specials


class _CapPlan(NamedTuple):
    """+Y, and -Y as +Y mirrored: -Y's row n-1-r looks where +Y's row r does, with the rows of the
    image taken bottom-up, so the weights are shared and `mirror_index` is kept in +Y's row order.
    The weights are stored per channel (built off the critical path, see `_latlong_to_cube_bilinear`)."""

    index: np.ndarray  # (n, n) int32: +Y's blocks
    mirror_index: np.ndarray  # (n, n) int32: -Y's blocks, its row n-1-r at row r
    fx: np.ndarray  # (n, n, C) float32
    fy: np.ndarray  # (n, n, C) float32
    specials: _Specials


_SIDES = (0, 1, 4, 5)


def _latlong_columns(azimuth: np.ndarray, w: int) -> tuple[np.ndarray, np.ndarray]:
    """Left tap column (w-1 where the right tap wraps to column 0) and weight, from atan2(x, -z):
    x = u*w - 1/2 with u = 1/2 + azimuth/(2 pi). Overwrites `azimuth`."""
    x = azimuth
    x *= w / (2 * np.pi)
    x += w / 2 - 0.5
    x0 = np.floor(x)
    x -= x0
    xi = x0.astype(np.int32)
    xi[xi < 0] = w - 1  # u just below 0: the taps are the last column and column 0
    return xi, x.astype(np.float32, copy=False)


def _latlong_rows(polar: np.ndarray, h: int, offset: float) -> tuple[np.ndarray, np.ndarray]:
    """Upper tap row (unclamped: -1 or h-1 at the poles) and weight, from the polar angle
    v*pi = polar + offset: y = v*h - 1/2. Overwrites `polar`."""
    y = polar
    y *= h / np.pi
    y += offset * h / np.pi - 0.5
    y0 = np.floor(y)
    y -= y0
    return y0.astype(np.int32), y


def _outside(yi: np.ndarray, h: int) -> np.ndarray:
    """Rows whose 2x2 block leaves the image (yi = -1 or h-1: clamped at a pole), in one compare."""
    return yi.view(np.uint32) >= h - 1


def _nonzero(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols) of a 2-D mask; flatnonzero is an order of magnitude faster than 2-D nonzero."""
    return np.divmod(np.flatnonzero(mask), mask.shape[1])


def _special_taps(xi: np.ndarray, yi: np.ndarray, fy: np.ndarray, w: int, h: int, up: bool = False):
    """Explicit (4, K) taps for texels whose block wraps or leaves the image: rows clamped, u wrapped.
    `up`: the second row is above the first (-Y read bottom-up)."""
    y1 = yi - 1 if up else yi + 1
    r0 = np.clip(yi, 0, h - 1) * w
    r1 = np.clip(y1, 0, h - 1) * w
    x1 = np.where(xi == w - 1, 0, xi + 1)
    return np.stack([r0 + xi, r0 + x1, r1 + xi, r1 + x1]), np.clip(fy, 0, 1)


class _SpecialList:
    """Collects special texels (see `_Specials`) while a plan is built."""

    def __init__(self, w: int, h: int, n: int) -> None:
        self.w, self.h, self.nn, self.n = w, h, n * n, n
        self.texel: list[np.ndarray] = []
        self.taps: list[np.ndarray] = []
        self.weights: list[np.ndarray] = []

    def add(self, face: int, r: np.ndarray, k: np.ndarray, xi, yi, fx, fy, up: bool = False) -> None:
        self.texel.append(face * self.nn + r * self.n + k)
        t, fy = _special_taps(xi, yi, fy, self.w, self.h, up)
        self.taps.append(t)
        self.weights.append(np.stack([fx, fy]))

    def done(self) -> _Specials:
        out = _Specials(np.concatenate(self.texel).astype(np.intp) if self.texel else np.zeros(0, np.intp),
                        np.concatenate(self.taps, axis=1).astype(np.intp) if self.taps else np.zeros((4, 0), np.intp),
                        np.concatenate(self.weights, axis=1).astype(np.float32) if self.weights
                        else np.zeros((2, 0), np.float32))
        for a in out:
            a.setflags(write=False)
        return out


def _face_grid(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Texel centres in float64 (exactly antisymmetric, so the -Y mirror is exact) and as float32
    (n, 1) tc and (1, n) sc."""
    c = _texel_centres(n)
    c = 0.5 * (c - c[::-1])
    c32 = c.astype(np.float32)
    return c, c32[:, None], c32[None, :]


# Plans of `latlong_to_cube`: pure functions of the sizes, so they are cached. Built from the
# (sc, tc) grid that all faces share instead of 6*n*n direction vectors. On the side faces (+X, -X,
# +Z, -Z) y = -tc, so the polar angle pi/2 + atan(tc / sqrt(1 + sc^2)) is one (n, n) table for all
# four, and u depends on the column only (n atan2 per face). On +Y the polar angle
# atan(sqrt(sc^2 + tc^2)) depends on the radius only, and -Y is +Y upside down (v -> 1 - v, rows
# reversed), so only one face needs a per-texel atan2. These atan forms equal acos(y) but stay
# accurate in float32 near the poles, where acos loses half its digits. Tables are small (int32,
# unexpanded weights, built in place) because a cold call pays for every fresh page.


@lru_cache(maxsize=4)
def _latlong_side_plan(w: int, h: int, n: int) -> _SidePlan:
    """The four side faces' plan (see the comment above)."""
    c, tc, sc = _face_grid(n)
    specials = _SpecialList(w, h, n)
    yi, fy = _latlong_rows(np.arctan(tc / np.sqrt(1 + sc * sc)), h, np.pi / 2)
    clamped = _outside(yi, h)  # only in tiny images: the side faces stay within 55 degrees of level
    cols, fxs = [], []
    for f in _SIDES:
        major, sign, (sa, ss), _ = _FACE_TABLE[f]
        comp = {major: np.full(n, float(sign)), sa: ss * c}  # signs applied as `face_directions` does
        xi, fx = _latlong_columns(np.arctan2(comp[0], -comp[2]), w)
        cols.append(xi)
        fxs.append(fx)
        if clamped.any():
            r, k = _nonzero(clamped | (xi == w - 1)[None, :])
        else:  # only the column(s) at the u seam, all rows
            seam = np.flatnonzero(xi == w - 1)
            r, k = np.repeat(np.arange(n), len(seam)), np.tile(seam, n)
        if len(r):
            specials.add(f, r, k, xi[k], yi[r, k], fx[k], fy[r, k])
    yi *= w
    for a in (yi, fy, *cols, *fxs):
        a.setflags(write=False)
    return _SidePlan(yi, fy, tuple(cols), tuple(fxs), specials.done())


@lru_cache(maxsize=4)
def _latlong_cap_plan(w: int, h: int, n: int, channels: int) -> _CapPlan:
    """+Y's and -Y's plan (see the comment above)."""
    _, tc, sc = _face_grid(n)
    specials = _SpecialList(w, h, n)
    xi, fx = _latlong_columns(np.arctan2(sc, -tc), w)  # +Y: x = sc, z = tc
    yi, fy = _latlong_rows(np.arctan(np.sqrt(sc * sc + tc * tc)), h, 0.0)
    odd = _outside(yi, h)
    odd |= xi == w - 1
    r, k = _nonzero(odd)
    specials.add(2, r, k, xi[r, k], yi[r, k], fx[r, k], fy[r, k])
    # -Y texel (r, c) looks where +Y texel (n-1-r, c) does, mirrored in y: its first row is h-1-yi
    # (weight 1-fy), its second the one above; as a block it starts at row h-2-yi
    if n % 2 and not odd[n // 2, n // 2]:  # -Y's exact pole texel is special (below) in any case
        r, k = np.append(r, n // 2), np.append(k, n // 2)
    dxi, dfx = xi[r, k], fx[r, k]
    if n % 2:  # the exact pole texel: -Y takes atan2(+0, +0) there, not +Y's atan2(+0, -0)
        pole = (r == n // 2) & (k == n // 2)
        pxi, pfx = _latlong_columns(np.zeros(1), w)
        dxi, dfx = np.where(pole, pxi[0], dxi), np.where(pole, pfx[0], dfx)
    specials.add(3, n - 1 - r, k, dxi, h - 1 - yi[r, k], dfx, fy[r, k], up=True)
    yi *= w
    yi += xi
    mirror = 2 * xi
    mirror -= yi
    mirror += (h - 2) * w
    sp = specials.done()
    fx = _channels(fx, np.empty((n, n, channels), np.float32))
    fy = _channels(fy, np.empty((n, n, channels), np.float32))
    for a in (yi, mirror, fx, fy):
        a.setflags(write=False)
    return _CapPlan(yi, mirror, fx, fy, sp)



def _blend_block(taps: tuple[np.ndarray, ...], index: np.ndarray, fx: np.ndarray, fy: np.ndarray,
                 scratch: list[np.ndarray], out: np.ndarray) -> None:
    """out = bilinear blend of the 2x2 blocks at `index` of the four shifted views `taps`."""
    a, e, c = scratch
    np.take(taps[0], index, axis=0, out=a, mode="clip")
    np.take(taps[1], index, axis=0, out=e, mode="clip")
    e -= a
    e *= fx
    a += e
    np.take(taps[2], index, axis=0, out=c, mode="clip")
    np.take(taps[3], index, axis=0, out=e, mode="clip")
    e -= c
    e *= fx
    c += e
    c -= a
    c *= fy
    np.add(a, c, out=out)


def _latlong_to_cube_bilinear(image: np.ndarray, size: int) -> np.ndarray:
    """`latlong_to_cube`'s bilinear path: cached plan, blocks of face rows spread over a few threads."""
    h, w, ch = image.shape
    if h < 2 or w < 2:
        u, v = direction_to_latlong_uv(face_directions(size, np.float32).reshape(-1, 3))
        base, fx, fy = _latlong_plan(u, v, w, h)
        return bilinear_gather(pad_latlong(image), base, w + 1, fx, fy).reshape(6, size, size, ch)
    src = np.ascontiguousarray(image, dtype=np.float32).reshape(h * w, ch)
    n = size
    pool = _pool()
    # the caps' table is the costlier one: a first call builds it on a worker while the side faces run
    cap_plan = pool.submit(_latlong_cap_plan, w, h, n, ch)
    side = _latlong_side_plan(w, h, n)
    out = np.empty((6, n, n, ch), np.float32)
    down = (src, src[1:], src[w:], src[w + 1:])  # pixels t, t+1, t+W, t+W+1 of index t
    up = (down[2], down[3], down[0], down[1])  # -Y: the second row is the one above
    side_fx = [_channels(fx[:, None], np.empty((n, 1, ch), np.float32)).reshape(n, ch) for fx in side.fx]
    step = max(1, _TEXELS_PER_TASK // n)
    blocks = [slice(r, min(r + step, n)) for r in range(0, n, step)]

    def buffers(rows: int) -> list[np.ndarray]:
        """Per-thread scratch, kept between calls: three blend temporaries, an expanded weight, an index."""
        if getattr(_SCRATCH, "shape", None) != (rows, n, ch):
            _SCRATCH.shape = (rows, n, ch)
            _SCRATCH.bufs = [np.empty((rows, n, ch), np.float32) for _ in range(4)] + [np.empty((rows, n), np.intp)]
        return _SCRATCH.bufs

    def sides(rows: slice) -> None:
        bufs = buffers(rows.stop - rows.start)
        fy = _channels(side.fy[rows], bufs[3])
        index = bufs[4]
        for k, f in enumerate(_SIDES):
            np.add(side.row[rows], side.col[k], out=index)
            _blend_block(down, index, side_fx[k], fy, bufs[:3], out[f, rows])

    def caps(rows: slice) -> None:
        # -Y's rows n-1-r are +Y's rows r mirrored: the same weights serve both
        bufs = buffers(rows.stop - rows.start)
        fx, fy = cap.fx[rows], cap.fy[rows]
        index = bufs[4]
        np.copyto(index, cap.index[rows])  # to intp once here, not inside each of the four takes
        _blend_block(down, index, fx, fy, bufs[:3], out[2, rows])
        np.copyto(index, cap.mirror_index[rows])
        _blend_block(up, index, fx, fy, bufs[:3], out[3, ::-1][rows])

    for fn in (sides, caps):
        if fn is caps:
            cap = cap_plan.result()
        if len(blocks) == 1:
            fn(blocks[0])
        else:
            list(pool.map(fn, blocks))
    flat = out.reshape(-1, ch)
    for sp in (side.specials, cap.specials):
        if len(sp.texel):
            a, b, c, d = (np.take(src, sp.taps[i], axis=0) for i in range(4))
            fx, fy = sp.weights[0][:, None], sp.weights[1][:, None]
            top = a + (b - a) * fx
            flat[sp.texel] = top + (c + (d - c) * fx - top) * fy
    return out

"""The compiled inner loops (nodeibl/_kernels.c) behind CrossToCube, MedianCut and the pyramid, split
into tasks for a few threads.

Why: on a real probe CrossToCube is one pass over every source pixel (`area`) or a gather per texel
(`bilinear`), and numpy spends most of that on temporaries and index arrays; the C loops do the same
float32 operations in the same order without them (issue 10: 2K -> 512 in a few ms, 8K in tens).
The numpy implementations stay: they are the references the tests compare against, and they run
when the extension was not built (no C compiler at install) or NODEIBL_NO_KERNELS=1 is set.
"""

from __future__ import annotations

import math
import os
import threading
from collections.abc import Callable

import numpy as np

from .cube_conventions import _FACE_TABLE
from .cube_sample import _pool

try:  # built by setup.py at install; optional
    from nodeibl import _kernels
except ImportError:  # pragma: no cover - exercised only on installs without a compiler
    _kernels = None

_FACES = np.array([[major, sign, sa, ss, ta, ts] for major, sign, (sa, ss), (ta, ts) in _FACE_TABLE],
                  np.int32).ravel()
_FACES.setflags(write=False)
_ROWS_PER_TASK = 64  # face rows (of all six faces) per bilinear task: ~0.5-1 ms, enough to balance
MAX_GATHER_FLOATS = 2**31 - 16  # the bilinear kernel's tap offsets are int32 (a 32K x 16K RGBA probe is not)


def available() -> bool:
    """True when the compiled kernels are built and not switched off by NODEIBL_NO_KERNELS."""
    return _kernels is not None and not os.environ.get("NODEIBL_NO_KERNELS")


def latlong_to_cube_bilinear(image: np.ndarray, size: int) -> np.ndarray:
    """(6, size, size, C) float32 bilinear faces of a lat-long (H, W, C): the same taps and weights
    as `latlong_to_cube._latlong_to_cube_bilinear`, rows of faces spread over the pool's threads."""
    h, w, c = image.shape
    n = int(size)
    src = np.ascontiguousarray(image, np.float32)
    out = np.empty((6, n, n, c), np.float32)
    blocks = [(r, min(r + _ROWS_PER_TASK, n)) for r in range(0, n, _ROWS_PER_TASK)]

    def work(block: tuple[int, int]) -> None:
        _kernels.latlong_to_cube_bilinear(src, h, w, c, out, n, block[0], block[1], _FACES)

    if len(blocks) == 1:
        work(blocks[0])
    else:
        list(_pool().map(work, blocks))
    return out


def _column_ranges(face_of_column: np.ndarray, face: int) -> np.ndarray:
    """int32 [start, end) pairs of the runs of columns whose side face is `face` (at most two: +Z
    wraps around the seam)."""
    mask = np.concatenate([[False], face_of_column == face, [False]])
    edges = np.flatnonzero(mask[1:] != mask[:-1]).astype(np.int32)
    return np.ascontiguousarray(edges)


def splat_faces(image: np.ndarray, size: int, tab, rows: np.ndarray,
                progress: Callable[[float], None] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The exact `area` splat's faces (6, size, size, C) float32, and a mask of the texels that got
    no pixel (NaN in the faces; the caller fills them). `tab` is `pyramid._IndexTables(W, H, size)`,
    `rows` the per-row solid angles. One task per face, the caps first (each ~1/4 of the pixels,
    a side face ~1/9), so two threads finish together. `progress(fraction)` is called in this thread
    after each face; an exception it raises (a cancel) stops the faces not yet started."""
    h, w, c = image.shape
    n = int(size)
    src = np.ascontiguousarray(image, np.float32)
    out = np.empty((6, n, n, c), np.float32)
    face_of_column = tab.side_base // (n * n)
    ranges = {f: _column_ranges(face_of_column, f) for f in (0, 1, 4, 5)}
    none = np.zeros(0, np.int32)
    tables = (np.ascontiguousarray(tab.side_base, np.int32), np.ascontiguousarray(tab.g, np.float32),
              np.ascontiguousarray(tab.m, np.float64), np.ascontiguousarray(tab.na, np.float32),
              np.ascontiguousarray(tab.nb, np.float32), np.ascontiguousarray(tab.cot, np.float64),
              np.ascontiguousarray(tab.tan, np.float64), np.ascontiguousarray(rows, np.float64))
    stop = threading.Event()

    def work(face: int) -> int:
        if stop.is_set():
            return 0
        return _kernels.splat_face(src, h, w, c, n, face, out[face], ranges.get(face, none), *tables,
                                   float(tab.m_min), float(tab.m_max))

    order = (2, 3, 0, 1, 4, 5)
    empties = 0
    try:
        for i, count in enumerate(_pool().map(work, order)):
            empties += count
            if progress is not None:
                progress((i + 1) / len(order))
    except BaseException:
        stop.set()
        raise
    empty = np.isnan(out[..., 0]).ravel() if empties else np.zeros(6 * n * n, bool)
    return out, empty


def region_profile(energy: np.ndarray, region: tuple[int, int, int, int], axis: int) -> np.ndarray:
    """MedianCut's profile of a region (x0, y0, x1, y1) of a float32 C-contiguous (H, W) map: float64
    sums per column (axis 0) or per row (axis 1); numpy's `sum(axis, dtype=float64)` without its
    casting buffers (the same sums; axis 1 adds in another order, to float64 rounding)."""
    x0, y0, x1, y1 = region
    h, w = energy.shape
    out = np.empty(x1 - x0 if axis == 0 else y1 - y0, np.float64)
    _kernels.region_profile(energy, h, w, x0, y0, x1, y1, axis, out)
    return out


_REDUCE_ROWS_PER_TASK = 16  # output rows per task of `reduce_latlong`


def reduce_latlong(image: np.ndarray, k: int, row_weights: np.ndarray) -> np.ndarray:
    """`pyramid.reduce_latlong`'s level (H/k, W/k, C) of a float32 C-contiguous (H, W, C) image, with
    its per-row weights (H,) float32 (each block's row solid angles normalised to sum 1/k), in one
    pass over the rows, bands of output rows on the pool's threads."""
    h, w, c = image.shape
    ho = h // k
    out = np.empty((ho, w // k, c), np.float32)
    rw = np.ascontiguousarray(row_weights, np.float32)
    blocks = [(r, min(r + _REDUCE_ROWS_PER_TASK, ho)) for r in range(0, ho, _REDUCE_ROWS_PER_TASK)]

    def work(block: tuple[int, int]) -> None:
        _kernels.reduce_latlong(image, h, w, c, k, rw, out, block[0], block[1])

    if len(blocks) == 1:
        work(blocks[0])
    else:
        list(_pool().map(work, blocks))
    return out


_ENERGY_ROWS_PER_TASK = 256  # lat-long rows per task of `energy_map`


def energy_map(image: np.ndarray, row_solid_angles: np.ndarray) -> tuple[np.ndarray, bool]:
    """MedianCut's (H, W) float32 energy map of a float32 C-contiguous (H, W, C >= 3) lat-long: max(Y, 0)
    times each row's solid angle, Y = 0.2125 R + 0.7154 G + 0.0721 B in float32, in one threaded pass;
    and whether every sample of the image is finite (checked in the same pass)."""
    h, w, c = image.shape
    out = np.empty((h, w), np.float32)
    dw = np.ascontiguousarray(row_solid_angles, np.float32)
    blocks = [(r, min(r + _ENERGY_ROWS_PER_TASK, h)) for r in range(0, h, _ENERGY_ROWS_PER_TASK)]

    def work(block: tuple[int, int]) -> int:
        return _kernels.energy_map(image, h, w, c, dw, out, block[0], block[1])

    bad = sum(map(work, blocks) if len(blocks) == 1 else _pool().map(work, blocks))
    return out, bad == 0


def energy_pass(image: np.ndarray, row_solid_angles: np.ndarray, k: int = 0, row_weights: np.ndarray | None = None,
                block: int = 0, geometry: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
                ) -> tuple[np.ndarray, bool, np.ndarray | None, np.ndarray | None]:
    """MedianCut's one threaded read of a float32 C-contiguous (H, W, 3 <= C <= 16) probe: `energy_map`'s
    (energy, finite); with k > 0 `reduce_latlong`'s k-level (H/k, W/k, C) (the overlay's display copy,
    `row_weights` as there; k divides H and W); with block > 0 the lights table (H//block, W//block, 4 + C)
    float64 of each block x block's `region_lights` sums, from `geometry` = (cols (W, 3), sin_t (H,),
    cos_t (H,)) as `region_lights` takes them. Each band's rows are read once for all of them."""
    h, w, c = image.shape
    out = np.empty((h, w), np.float32)
    dw = np.ascontiguousarray(row_solid_angles, np.float32)
    none = np.zeros(1, np.float32)
    level = np.empty((h // k, w // k, c), np.float32) if k else None
    rw = np.ascontiguousarray(row_weights, np.float32) if k else none
    table = np.empty((h // block, w // block, 4 + c), np.float64) if block else None
    if block:
        cols, sin_t, cos_t = geometry
        colgeo = np.ascontiguousarray(np.asarray(cols, np.float64)[:, :2].T)
        rowgeo = np.ascontiguousarray(np.stack([sin_t, cos_t, row_solid_angles]), np.float64)
    else:
        colgeo = rowgeo = np.zeros(1)
    chunk = math.lcm(max(k, 1), max(block, 1))
    band = max(1, _ENERGY_ROWS_PER_TASK // chunk) * chunk
    blocks = [(r, min(r + band, h)) for r in range(0, h, band)]

    def work(rows: tuple[int, int]) -> int:
        return _kernels.energy_pass(image, h, w, c, dw, out, k, rw, none if level is None else level, block,
                                    colgeo, rowgeo, np.zeros(1) if table is None else table, rows[0], rows[1])

    bad = sum(map(work, blocks) if len(blocks) == 1 else _pool().map(work, blocks))
    return out, bad == 0, level, table


def table_lights(image: np.ndarray, table: np.ndarray, block: int, regions: list[tuple[int, int, int, int]],
                 cols: np.ndarray, dw: np.ndarray, sin_t: np.ndarray, cos_t: np.ndarray) -> np.ndarray:
    """`region_lights(image, ...)` from `energy_pass`'s table: a region's whole blocks are summed
    from the table and only the strips along its edges (the pixels of partial blocks) are read, so the
    probe is not read a second time. The same sums to float32 rounding (the table's block sums are
    float32 over a block's rows, as `region_lights`' row sums are float32 over a region's row)."""
    h, w, c = image.shape
    nby, nbx = table.shape[:2]
    out = np.empty((len(regions), 4 + c), np.float64)
    cols32 = np.ascontiguousarray(cols, np.float32)
    geo = [np.ascontiguousarray(a, np.float64) for a in (dw, sin_t, cos_t)]
    dw32 = np.ascontiguousarray(dw, np.float32)

    def strip(x0: int, y0: int, x1: int, y1: int, acc: np.ndarray, part: np.ndarray) -> None:
        if x0 < x1 and y0 < y1:
            _kernels.region_sums_image(image, h, w, c, x0, y0, x1, y1, cols32, dw32, *geo, part)
            acc += part

    def work(i: int) -> None:
        x0, y0, x1, y1 = regions[i]
        bx0, by0 = -(-x0 // block), -(-y0 // block)
        bx1, by1 = min(x1 // block, nbx), min(y1 // block, nby)
        acc, part = out[i], np.empty(4 + c)
        if bx0 >= bx1 or by0 >= by1:  # no whole block: read it all
            acc[:] = 0.0
            strip(x0, y0, x1, y1, acc, part)
            return
        acc[:] = table[by0:by1, bx0:bx1].sum(axis=(0, 1))
        ix0, iy0, ix1, iy1 = bx0 * block, by0 * block, bx1 * block, by1 * block
        strip(x0, y0, x1, iy0, acc, part)  # top, bottom, then left and right of the whole blocks
        strip(x0, iy1, x1, y1, acc, part)
        strip(x0, iy0, ix0, iy1, acc, part)
        strip(ix1, iy0, x1, iy1, acc, part)

    list(_pool().map(work, range(len(regions))))
    return out


def region_lights(image: np.ndarray, regions: list[tuple[int, int, int, int]], cols: np.ndarray, dw: np.ndarray,
                  sin_t: np.ndarray, cos_t: np.ndarray) -> np.ndarray:
    """(K, 4 + C) float64 per region (x0, y0, x1, y1): the unnormalised direction sum E (sin t sin p,
    cos t, sin t (-cos p)), the energy sum E and the colour sum L dw, one pass over each region's
    pixels, the regions on the pool's threads. image (H, W, C) float32 C-contiguous; each row's
    energies are made from its pixels as `energy_map` makes them (the same sums as over its map, bit
    for bit, reading the image only)."""
    h, w, c = image.shape
    out = np.empty((len(regions), 4 + c), np.float64)
    cols32 = np.ascontiguousarray(cols, np.float32)
    geo = [np.ascontiguousarray(a, np.float64) for a in (dw, sin_t, cos_t)]
    dw32 = np.ascontiguousarray(dw, np.float32)  # energy_map's row factors

    def work(i: int) -> None:
        x0, y0, x1, y1 = regions[i]
        _kernels.region_sums_image(image, h, w, c, x0, y0, x1, y1, cols32, dw32, *geo, out[i])

    list(_pool().map(work, range(len(regions))))
    return out

"""Cube-map and lat-long math shared by every IBL node (conventions in docs/conventions.md).

Faces are in OpenGL order +X, -X, +Y, -Y, +Z, -Z and `faces[f, row, col]` is exactly what a GL cube
texture holds: `col` <-> s, `row` <-> t of the GL spec's face table, so the numpy sampler here and a
GLSL `samplerCube` read the same texel for the same direction. The world is right-handed, +Y up, the
camera looks down -Z. Lat-long: centre -Z, u grows toward +X, top row +Y,
`u = (1 + atan2(x, -z)/pi)/2`, `v = acos(y)/pi`.

Everything is vectorised numpy; geometry tables that depend only on sizes are cached because every
conversion of the same size needs them again (`clear_caches` drops them). `latlong_to_cube`, the
CrossToCube hot path, builds its table from the symmetry of the six faces rather than from 6*n*n
direction vectors, so even its first call (table built) costs little more than a cached one.
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor
from functools import lru_cache
from typing import NamedTuple

import numpy as np

FACE_NAMES = ("+X", "-X", "+Y", "-Y", "+Z", "-Z")
FILTERS = ("nearest", "bilinear")

# For each face: (major axis, sign, (axis, sign) of sc, (axis, sign) of tc), from the GL spec table
# (OpenGL 4.6 core, table 8.19 "Selection of cube map images").
_FACE_TABLE = (
    (0, +1, (2, -1), (1, -1)),  # +X: sc = -rz, tc = -ry
    (0, -1, (2, +1), (1, -1)),  # -X: sc = +rz, tc = -ry
    (1, +1, (0, +1), (2, +1)),  # +Y: sc = +rx, tc = +rz
    (1, -1, (0, +1), (2, -1)),  # -Y: sc = +rx, tc = -rz
    (2, +1, (0, +1), (1, -1)),  # +Z: sc = +rx, tc = -ry
    (2, -1, (0, -1), (1, -1)),  # -Z: sc = -rx, tc = -ry
)


def face_basis(face: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(normal, s_axis, t_axis) of a face: a point on it is normal + sc*s_axis + tc*t_axis, sc,tc in [-1,1]."""
    major, sign, (sa, ss), (ta, ts) = _FACE_TABLE[face]
    n = np.zeros(3)
    s = np.zeros(3)
    t = np.zeros(3)
    n[major] = sign
    s[sa] = ss
    t[ta] = ts
    return n, s, t


def face_point(face: int, sc: np.ndarray, tc: np.ndarray) -> np.ndarray:
    """Un-normalised direction of face coordinates sc, tc in [-1, 1] (a point on the unit cube)."""
    n, s, t = face_basis(face)
    sc = np.asarray(sc, dtype=np.float64)[..., None]
    tc = np.asarray(tc, dtype=np.float64)[..., None]
    return n + sc * s + tc * t


def _texel_centres(n: int) -> np.ndarray:
    return (np.arange(n, dtype=np.float64) + 0.5) * (2.0 / n) - 1.0


@lru_cache(maxsize=8)
def _face_directions(n: int, dtype: type) -> np.ndarray:
    c = _texel_centres(n).astype(dtype)
    tc, sc = np.meshgrid(c, c, indexing="ij")  # row <-> t, col <-> s
    r = (1.0 / np.sqrt(1.0 + sc * sc + tc * tc)).astype(dtype)  # the same on every face
    comps = {"n": r, "s": sc * r, "t": tc * r}
    d = np.empty((6, n, n, 3), dtype)
    for f, (major, sign, (sa, ss), (ta, ts)) in enumerate(_FACE_TABLE):
        d[f, ..., major] = sign * comps["n"]
        d[f, ..., sa] = ss * comps["s"]
        d[f, ..., ta] = ts * comps["t"]
    d.setflags(write=False)
    return d


def face_directions(n: int, dtype: type = np.float64) -> np.ndarray:
    """(6, n, n, 3) unit direction through the centre of every texel (row <-> t, col <-> s)."""
    if n < 1:
        raise ValueError(f"cube face size must be >= 1, got {n}")
    return _face_directions(int(n), np.dtype(dtype).type).copy()


def _area_element(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Solid angle of the face rectangle [0,x] x [0,y] on the z=1 plane (signed)."""
    return np.arctan2(x * y, np.sqrt(x * x + y * y + 1.0))


@lru_cache(maxsize=16)
def _texel_solid_angles(n: int) -> np.ndarray:
    e = np.linspace(-1.0, 1.0, n + 1)
    y0, x0 = np.meshgrid(e[:-1], e[:-1], indexing="ij")
    y1, x1 = np.meshgrid(e[1:], e[1:], indexing="ij")
    w = _area_element(x0, y0) - _area_element(x0, y1) - _area_element(x1, y0) + _area_element(x1, y1)
    out = np.broadcast_to(w, (6, n, n)).copy()
    out.setflags(write=False)
    return out


def texel_solid_angles(n: int) -> np.ndarray:
    """(6, n, n) exact solid angle of each texel (atan-based formula; sums to 4*pi)."""
    if n < 1:
        raise ValueError(f"cube face size must be >= 1, got {n}")
    return _texel_solid_angles(int(n)).copy()


def direction_to_face_st(dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """GL face selection: (face (...,) int, s (...,), t (...,)) with s, t in [0, 1].

    Ties between equal-magnitude axes go to x, then y, then z (GL leaves them to the implementation).
    Zero vectors map to +X's centre rather than NaN.
    """
    d = np.asarray(dirs)
    if d.shape[-1] != 3:
        raise ValueError(f"directions must have a last axis of 3, got shape {d.shape}")
    if d.dtype != np.float32:
        d = d.astype(np.float64, copy=False)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    ax, ay, az = np.abs(x), np.abs(y), np.abs(z)
    use_x = (ax >= ay) & (ax >= az)
    use_y = ~use_x & (ay >= az)
    face = np.where(use_x, np.where(x >= 0, 0, 1),
                    np.where(use_y, np.where(y >= 0, 2, 3), np.where(z >= 0, 4, 5))).astype(np.int64)
    ma = np.where(use_x, ax, np.where(use_y, ay, az))
    sc = np.select([face == 0, face == 1, face == 5], [-z, z, -x], default=x)
    tc = np.select([face == 2, face == 3], [z, -z], default=-y)
    inv = np.where(ma > 0, 0.5 / np.where(ma > 0, ma, 1), 0)
    s = sc * inv + 0.5
    t = tc * inv + 0.5
    return face, s, t


# ------------------------------------------------------------------------------------ cube sampling


@lru_cache(maxsize=8)
def _border_table(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where each border texel of a 1-texel padded face comes from (seamless filtering).

    Returns (face, row, col) source indices, each (6, n+2, n+2) int; the four corners are -1 (they
    are the average of the three texels meeting at the cube corner, as GL/D3D seamless filtering does).
    A border texel at (row -1, col j) of face A is the texel of the neighbouring face that touches the
    shared edge at the same position along it: found by projecting the edge point onto the neighbour.
    """
    m = n + 2
    src_f = np.full((6, m, m), -1, np.int64)
    src_r = np.full((6, m, m), -1, np.int64)
    src_c = np.full((6, m, m), -1, np.int64)
    idx = np.arange(n)
    for f in range(6):
        src_f[f, 1:-1, 1:-1] = f
        src_r[f, 1:-1, 1:-1] = idx[:, None]
        src_c[f, 1:-1, 1:-1] = idx[None, :]
        centres = _texel_centres(n)
        edges = (  # (rows, cols of the padded border, sc, tc of the edge point)
            (np.zeros(n, int), idx + 1, centres, np.full(n, -1.0)),  # row -1: t = 0 edge
            (np.full(n, m - 1), idx + 1, centres, np.full(n, 1.0)),  # row n
            (idx + 1, np.zeros(n, int), np.full(n, -1.0), centres),  # col -1
            (idx + 1, np.full(n, m - 1), np.full(n, 1.0), centres),  # col n
        )
        major = _FACE_TABLE[f][0]
        for rows, cols, sc, tc in edges:
            p = face_point(f, sc, tc)  # on the edge: two coordinates are +-1
            # the neighbour's axis is the other coordinate at +-1 (not this face's major axis)
            other = [a for a in range(3) if a != major and np.all(np.abs(np.abs(p[:, a]) - 1) < 1e-12)]
            a = other[0]
            sign = np.sign(p[0, a])
            g = [k for k in range(6) if _FACE_TABLE[k][0] == a and _FACE_TABLE[k][1] == sign][0]
            _, gs, gt = _project(g, p)
            src_f[f, rows, cols] = g
            src_c[f, rows, cols] = np.clip(np.floor(gs * n), 0, n - 1).astype(np.int64)
            src_r[f, rows, cols] = np.clip(np.floor(gt * n), 0, n - 1).astype(np.int64)
    return src_f, src_r, src_c


def _project(face: int, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """s, t of points p (..., 3) on a given face (no face selection)."""
    major, _, (sa, ss), (ta, ts) = _FACE_TABLE[face]
    ma = np.abs(p[..., major])
    return np.full(p.shape[:-1], face), ss * p[..., sa] / ma * 0.5 + 0.5, ts * p[..., ta] / ma * 0.5 + 0.5


def pad_faces(faces: np.ndarray) -> np.ndarray:
    """(6, n+2, n+2, C): every face with a one-texel border taken from its neighbours (seamless)."""
    faces = np.asarray(faces)
    n = faces.shape[1]
    sf, sr, sc = _border_table(n)
    corner = sf < 0
    out = faces[np.where(corner, 0, sf), np.where(corner, 0, sr), np.where(corner, 0, sc)]
    m = n + 2
    for r, c, dr, dc in ((0, 0, 1, 1), (0, m - 1, 1, -1), (m - 1, 0, -1, 1), (m - 1, m - 1, -1, -1)):
        out[:, r, c] = (out[:, r + dr, c] + out[:, r, c + dc] + out[:, r + dr, c + dc]) / 3.0
    return out


def sample_cube(faces: np.ndarray, dirs: np.ndarray, filter: str = "bilinear") -> np.ndarray:
    """Sample a cube map (6, n, n, C) in directions (..., 3) -> (..., C), like GL's samplerCube.

    `nearest` reads the texel containing (s, t); `bilinear` filters seamlessly across face edges
    (GL_TEXTURE_CUBE_MAP_SEAMLESS; at a cube corner the missing fourth texel is the mean of the three).
    """
    faces = np.asarray(faces)
    if faces.ndim != 4 or faces.shape[0] != 6 or faces.shape[1] != faces.shape[2]:
        raise ValueError(f"cube faces must be (6, N, N, C), got shape {faces.shape}")
    if filter not in FILTERS:
        raise ValueError(f"cube filter must be one of {', '.join(FILTERS)}; got {filter!r}")
    n = faces.shape[1]
    dirs = np.asarray(dirs)
    shape = dirs.shape[:-1]
    f, s, t = direction_to_face_st(dirs.reshape(-1, 3))
    if filter == "nearest":
        col = np.clip(np.floor(s * n).astype(np.int64), 0, n - 1)
        row = np.clip(np.floor(t * n).astype(np.int64), 0, n - 1)
        return faces[f, row, col].reshape(*shape, faces.shape[3])
    m = n + 2
    base, fx, fy = _cube_plan(f, s, t, n)
    out = bilinear_gather(pad_faces(faces).reshape(6 * m * m, -1), base, m, fx, fy)
    return out.astype(faces.dtype, copy=False).reshape(*shape, faces.shape[3])


def _cube_plan(f: np.ndarray, s: np.ndarray, t: np.ndarray, n: int):
    """Bilinear taps into the padded faces (6, n+2, n+2): base index of the top-left tap and weights."""
    m = n + 2
    x = (s * n + 0.5).astype(np.float32)  # padded coordinate: texel j's centre is at j + 1
    y = (t * n + 0.5).astype(np.float32)
    x0 = np.clip(np.floor(x), 0, n)
    y0 = np.clip(np.floor(y), 0, n)
    base = (f * m + y0.astype(np.intp)) * m + x0.astype(np.intp)
    return base, (x - x0).astype(np.float32), (y - y0).astype(np.float32)


_CHUNK = 1 << 16
_SCRATCH = threading.local()
_TEXELS_PER_TASK = 1 << 14  # face rows per task: 32 at 512^2, so the scratch stays in L2
_POOL: ThreadPoolExecutor | None = None


def _pool() -> ThreadPoolExecutor:
    global _POOL
    if _POOL is None:
        _POOL = ThreadPoolExecutor(max(1, min(4, os.cpu_count() or 1)), thread_name_prefix="nodeibl-bilinear")
    return _POOL


def bilinear_gather(flat: np.ndarray, base: np.ndarray, stride: int, fx: np.ndarray, fy: np.ndarray,
                    ) -> np.ndarray:
    """Bilinear blend of the 2x2 taps base, base+1, base+stride, base+stride+1 of `flat` (K, C).

    The one inner loop of every resampling here. It runs in cache-sized chunks on a few threads
    (numpy releases the GIL in take and arithmetic), which is what makes it several times faster
    than a whole-array formulation; the weights are copied to every channel per chunk, because
    numpy multiplies (K, 3) by (K, 3) several times faster than by (K, 1).
    """
    k = len(base)
    ch = flat.shape[1]
    out = np.empty((k, ch), np.float32)
    local = threading.local()

    def work(lo: int) -> None:
        sl = slice(lo, min(lo + _CHUNK, k))
        m = sl.stop - lo
        if getattr(local, "size", None) != m:
            local.size = m
            local.bufs = [np.empty((m, ch), np.float32) for _ in range(5)]
        a, c, d, wx, wy = local.bufs
        b = base[sl]
        _channels(fx[sl], wx)
        _channels(fy[sl], wy)
        np.take(flat, b, axis=0, out=a, mode="clip")
        np.take(flat, b + 1, axis=0, out=d, mode="clip")
        d -= a
        d *= wx
        a += d
        np.take(flat, b + stride, axis=0, out=c, mode="clip")
        np.take(flat, b + (stride + 1), axis=0, out=d, mode="clip")
        d -= c
        d *= wx
        c += d
        c -= a
        c *= wy
        np.add(a, c, out=out[sl])

    starts = range(0, k, _CHUNK)
    if k <= 2 * _CHUNK:
        for lo in starts:
            work(lo)
    else:
        list(_pool().map(work, starts))
    return out


# ------------------------------------------------------------------------------------------ lat-long


@lru_cache(maxsize=8)
def _latlong_directions64(width: int, height: int) -> np.ndarray:
    u = (np.arange(width) + 0.5) / width
    v = (np.arange(height) + 0.5) / height
    phi = (2.0 * u - 1.0) * np.pi
    theta = v * np.pi
    st = np.sin(theta)[:, None]
    d = np.stack(np.broadcast_arrays(st * np.sin(phi)[None, :], np.cos(theta)[:, None],
                                     -st * np.cos(phi)[None, :]), axis=-1)
    d.setflags(write=False)
    return d


def latlong_directions(width: int, height: int, dtype: type = np.float64) -> np.ndarray:
    """(height, width, 3) unit direction of every lat-long pixel centre (row 0 = +Y, centre = -Z)."""
    if width < 1 or height < 1:
        raise ValueError(f"lat-long size must be positive, got {width}x{height}")
    return _latlong_directions64(int(width), int(height)).astype(dtype, copy=True)


def direction_to_latlong_uv(dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(u, v) in [0, 1] of directions (..., 3): u = (1 + atan2(x, -z)/pi)/2, v = acos(y)/pi."""
    d = np.asarray(dirs)
    if d.shape[-1] != 3:
        raise ValueError(f"directions must have a last axis of 3, got shape {d.shape}")
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    r = np.sqrt(x * x + y * y + z * z)
    r = np.where(r > 0, r, 1)
    u = 0.5 + np.arctan2(x, -z) * (0.5 / np.pi)
    v = np.arccos(np.clip(y / r, -1.0, 1.0)) * (1.0 / np.pi)
    return u, v


def latlong_solid_angles(width: int, height: int) -> np.ndarray:
    """(height, width) exact solid angle of each lat-long pixel: dphi * (cos theta0 - cos theta1)."""
    if width < 1 or height < 1:
        raise ValueError(f"lat-long size must be positive, got {width}x{height}")
    edges = np.cos(np.linspace(0.0, np.pi, height + 1))
    rows = (edges[:-1] - edges[1:]) * (2.0 * np.pi / width)
    return np.repeat(rows[:, None], width, axis=1)


def sample_latlong(image: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Bilinear lookup of a lat-long image (H, W, C) in directions (..., 3) -> (..., C); wraps in u."""
    image = np.asarray(image)
    if image.ndim == 2:
        image = image[:, :, None]
    h, w, c = image.shape
    dirs = np.asarray(dirs)
    shape = dirs.shape[:-1]
    u, v = direction_to_latlong_uv(dirs.reshape(-1, 3))
    base, fx, fy = _latlong_plan(u, v, w, h)
    return bilinear_gather(pad_latlong(image), base, w + 1, fx, fy).astype(image.dtype, copy=False).reshape(
        *shape, c)


def pad_latlong(image: np.ndarray) -> np.ndarray:
    """(H+2)*(W+1) x C flat copy: column 0 repeated after the last (u wraps), rows clamped top/bottom."""
    h, w, c = image.shape
    p = np.empty((h + 2, w + 1, c), np.float32)
    p[1:-1, :w] = image
    p[1:-1, w] = image[:, 0]
    p[0] = p[1]
    p[-1] = p[-2]
    return p.reshape(-1, c)


def _latlong_plan(u: np.ndarray, v: np.ndarray, w: int, h: int):
    """Bilinear taps into `pad_latlong`'s layout for lat-long coordinates u, v."""
    x = (u * w - 0.5).astype(np.float32)
    y = (v * h - 0.5).astype(np.float32)
    x0 = np.floor(x)
    y0 = np.clip(np.floor(y), -1, h - 1)
    fx = x - x0
    fy = np.clip(y - y0, 0, 1)
    xi = x0.astype(np.intp)
    xi[xi < 0] = w - 1  # u just below 0: the taps are the last column and (padded) column 0
    base = (y0.astype(np.intp) + 1) * (w + 1) + xi
    return base, fx.astype(np.float32), fy.astype(np.float32)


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


def _channels(a: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Weights a (...) copied to every channel of out (..., C): numpy multiplies (K, 3) by (K, 3)
    several times faster than by (K, 1)."""
    for k in range(out.shape[-1]):
        out[..., k] = a
    return out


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


@lru_cache(maxsize=4)
def _cube_to_latlong_plan(n: int, width: int):
    f, s, t = direction_to_face_st(latlong_directions(width, width // 2, np.float32).reshape(-1, 3))
    return _cube_plan(f, s, t, n)


def clear_caches() -> None:
    """Drop every cached geometry table (face directions, solid angles, sampling plans).

    They are pure functions of sizes, so this never changes a result: it frees memory, and lets a
    benchmark time a cold first call.
    """
    for fn in (_face_directions, _texel_solid_angles, _border_table, _latlong_directions64,
               _latlong_side_plan, _latlong_cap_plan, _cube_to_latlong_plan):
        fn.cache_clear()


# --------------------------------------------------------------------------------------- conversions


def latlong_to_cube(image: np.ndarray, size: int, filter: str = "bilinear", progress=None) -> np.ndarray:
    """Resample a lat-long image (H, W, C) to cube faces (6, size, size, C).

    `bilinear` samples each texel centre; `area` averages every source pixel whose centre falls in a
    texel, weighted by its solid angle (an exact box filter when minifying a lot; computed by
    `pyramid.splat_latlong` in one banded pass, the same numbers as `latlong_to_cube_exact`);
    `auto` picks `area` when each texel covers at least ~3x3 source pixels, else `bilinear`.
    `progress(fraction)` is called between the bands of the `area` pass (it may raise to cancel).
    """
    image = _as_hwc(image)
    h, w, _ = image.shape
    mode = resolve_filter(filter, latlong_minification(w, size))
    if mode == "area":
        from . import pyramid

        return pyramid.area_to_cube(image, int(size), progress)
    return _latlong_to_cube_bilinear(image, int(size))


def latlong_to_cube_exact(image: np.ndarray, size: int) -> np.ndarray:
    """The exact `area` filter, the reference of the fast one: every source pixel splatted into the
    texel containing its centre, weighted by its solid angle (O(input), ~0.3 us a pixel)."""
    image = _as_hwc(image)
    h, w, _ = image.shape
    dirs = latlong_directions(w, h, np.float32)
    weights = latlong_solid_angles(w, h).astype(np.float32)
    return splat_to_cube(image.reshape(-1, image.shape[2]), dirs.reshape(-1, 3), weights.ravel(), size,
                         fallback=lambda d: sample_latlong(image, d))


def cube_to_latlong(faces: np.ndarray, width: int, filter: str = "bilinear") -> np.ndarray:
    """Resample cube faces (6, n, n, C) to a lat-long image (width/2, width, C).

    `bilinear` is GL's seamless filter at each pixel centre; `area` splats every texel, weighted by
    its exact solid angle, into the pixel containing its centre; `auto` picks `area` when minifying.
    """
    faces = np.asarray(faces)
    if faces.ndim != 4 or faces.shape[0] != 6:
        raise ValueError(f"cube faces must be (6, N, N, C), got shape {faces.shape}")
    if width < 2 or width % 2:
        raise ValueError(f"lat-long width must be an even number >= 2, got {width}")
    height = width // 2
    n = faces.shape[1]
    mode = resolve_filter(filter, (np.pi * n) / width)
    if mode == "area":
        src = faces.reshape(-1, faces.shape[3])
        dirs = face_directions(n, np.float32).reshape(-1, 3)
        wts = texel_solid_angles(n).astype(np.float32).ravel()
        u, v = direction_to_latlong_uv(dirs)
        col = np.clip((u * width).astype(np.int64), 0, width - 1)
        row = np.clip((v * height).astype(np.int64), 0, height - 1)
        out = _accumulate(src, wts, row * width + col, width * height)
        ll_dirs = latlong_directions(width, height, np.float32).reshape(-1, 3)
        return _fill_empty(out, ll_dirs, lambda d: sample_cube(faces, d)).reshape(height, width, -1)
    base, fx, fy = _cube_to_latlong_plan(n, width)
    out = bilinear_gather(pad_faces(faces).reshape(6 * (n + 2) ** 2, -1), base, n + 2, fx, fy)
    return out.reshape(height, width, faces.shape[3])


def resample_cube(faces: np.ndarray, size: int, filter: str = "bilinear") -> np.ndarray:
    """Cube (6, n, n, C) -> (6, size, size, C): a copy, an exact solid-angle-weighted box reduction
    when n is a multiple of size, area splatting or seamless bilinear otherwise."""
    faces = np.asarray(faces)
    n = faces.shape[1]
    if size == n:
        return faces.copy()
    mode = resolve_filter(filter, n / size)
    if mode == "area" and n % size == 0:
        k = n // size
        wts = texel_solid_angles(n)[..., None]
        c = faces.shape[3]
        num = (faces * wts).reshape(6, size, k, size, k, c).sum(axis=(2, 4))
        den = wts.reshape(6, size, k, size, k, 1).sum(axis=(2, 4))
        return (num / den).astype(faces.dtype)
    if mode == "area":
        src = faces.reshape(-1, faces.shape[3])
        dirs = face_directions(n, np.float32).reshape(-1, 3)
        return splat_to_cube(src, dirs, texel_solid_angles(n).astype(np.float32).ravel(), size,
                           fallback=lambda d: sample_cube(faces, d))
    return sample_cube(faces, face_directions(size, np.float32))


# ----------------------------------------------------------------------------------- filter helpers

AREA_MIN_RATIO = 3.0
"""`auto` uses area averaging from this linear minification (target texel / source pixel) up."""


def latlong_minification(width: int, size: int) -> float:
    """Linear size of a face-centre texel (2/size rad) over a lat-long equator pixel (2*pi/width)."""
    return width / (np.pi * size)


def resolve_filter(filter: str, ratio: float) -> str:
    """`auto` -> `area` when minifying by at least AREA_MIN_RATIO, else `bilinear`."""
    if filter not in ("auto", "bilinear", "area"):
        raise ValueError(f"filter must be auto, bilinear or area; got {filter!r}")
    if filter == "auto":
        return "area" if ratio >= AREA_MIN_RATIO else "bilinear"
    return filter


def _as_hwc(image: np.ndarray) -> np.ndarray:
    image = np.asarray(image)
    if image.ndim == 2:
        image = image[:, :, None]
    if image.ndim != 3:
        raise ValueError(f"image must be (H, W, C), got shape {image.shape}")
    return image


def _accumulate(values: np.ndarray, weights: np.ndarray, index: np.ndarray, count: int) -> np.ndarray:
    """Weighted mean of `values` (K, C) per bin; bins that got nothing are NaN."""
    den = np.bincount(index, weights=weights, minlength=count)
    out = np.empty((count, values.shape[1]), np.float32)
    with np.errstate(invalid="ignore", divide="ignore"):
        for ch in range(values.shape[1]):
            out[:, ch] = np.bincount(index, weights=weights * values[:, ch], minlength=count) / den
    out[den <= 0] = np.nan
    return out


def _fill_empty(out: np.ndarray, dirs: np.ndarray, fallback) -> np.ndarray:
    empty = np.isnan(out[:, 0])
    if empty.any():
        out[empty] = fallback(dirs[empty])
    return out


def splat_to_cube(values: np.ndarray, dirs: np.ndarray, weights: np.ndarray, size: int, fallback) -> np.ndarray:
    """Box-filter samples (K, C) at directions (K, 3) with solid angles (K,) into cube texels."""
    f, s, t = direction_to_face_st(dirs)
    col = np.clip((s * size).astype(np.int64), 0, size - 1)
    row = np.clip((t * size).astype(np.int64), 0, size - 1)
    out = _accumulate(values, weights, (f * size + row) * size + col, 6 * size * size)
    out = _fill_empty(out, face_directions(size, np.float32).reshape(-1, 3), fallback)
    return out.reshape(6, size, size, values.shape[1])

"""Cube-map and lat-long conventions: face axes, texel directions, solid angles, face selection.

Faces are in OpenGL order +X, -X, +Y, -Y, +Z, -Z and `faces[f, row, col]` is exactly what a GL cube
texture holds: `col` <-> s, `row` <-> t of the GL spec's face table, so the numpy sampler and a
GLSL `samplerCube` read the same texel for the same direction. The world is right-handed, +Y up, the
camera looks down -Z. Lat-long: centre -Z, u grows toward +X, top row +Y,
`u = (1 + atan2(x, -z)/pi)/2`, `v = acos(y)/pi` (docs/conventions.md). Tables that depend only on
sizes are cached (`cubemap.clear_caches` drops them).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

FACE_NAMES = ("+X", "-X", "+Y", "-Y", "+Z", "-Z")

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

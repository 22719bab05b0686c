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

The code lives in three modules by concern (`cube_conventions`: axes, directions, solid angles;
`cube_sample`: sampling, the gather, the area splat and filter rule; `latlong_to_cube`: the
CrossToCube plans); this module is the public facade that callers import, plus the conversions.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from . import kernels
from .cube_conventions import (
    FACE_NAMES,
    _face_directions,
    _latlong_directions64,
    _texel_solid_angles,
    direction_to_face_st,
    direction_to_latlong_uv,
    face_basis,
    face_directions,
    face_point,
    latlong_directions,
    latlong_solid_angles,
    texel_solid_angles,
)
from .cube_sample import (
    AREA_MIN_RATIO,
    FILTERS,
    _accumulate,
    _as_hwc,
    _border_table,
    _cube_plan,
    _fill_empty,
    _pool,
    bilinear_gather,
    latlong_minification,
    pad_faces,
    pad_latlong,
    resample_cube,
    resolve_filter,
    sample_cube,
    sample_latlong,
    splat_to_cube,
)
from .latlong_to_cube import _latlong_cap_plan, _latlong_side_plan, _latlong_to_cube_bilinear

__all__ = [
    "AREA_MIN_RATIO", "FACE_NAMES", "FILTERS", "bilinear_gather", "clear_caches", "cube_to_latlong",
    "direction_to_face_st", "direction_to_latlong_uv", "face_basis", "face_directions", "face_point",
    "latlong_directions", "latlong_minification", "latlong_solid_angles", "latlong_to_cube",
    "latlong_to_cube_exact", "pad_faces", "pad_latlong", "resample_cube", "resolve_filter", "sample_cube",
    "sample_latlong", "splat_to_cube", "texel_solid_angles",
    # private, used by pyramid and the benchmarks
    "_latlong_cap_plan", "_latlong_side_plan", "_pool", "_texel_solid_angles",
]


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

    `bilinear` samples each texel centre (the compiled `kernels` loop when built, else numpy's; the
    same taps and weights); `area` averages every source pixel whose centre falls in a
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
    if kernels.available() and h >= 2 and w >= 2 and image.size < kernels.MAX_GATHER_FLOATS:
        return kernels.latlong_to_cube_bilinear(image, int(size))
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

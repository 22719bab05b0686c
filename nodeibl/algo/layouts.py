"""Image layouts of an environment (lat-long, crosses, angular map, mirror ball, strip) to and from
cube faces, optionally turning the environment (a rotation folded into the one resampling).

A cross or strip is a set of square cells, each one cube face seen with a given image `right` and
`up` direction. Defining cells by those two world vectors (rather than by hand-written flips) makes
the HDRShop/Debevec orientations follow from the unfolding itself, and the same table serves both
directions of the conversion. Layout geometry and the ASCII diagrams are in docs/conventions.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from . import cubemap as cm

LAYOUTS = ("latlong", "vertical_cross", "horizontal_cross", "angular", "mirror_ball", "strip")
DISCS = ("angular", "mirror_ball")


@dataclass(frozen=True)
class Cell:
    face: int  # GL face index
    row: int  # cell position in the layout grid
    col: int
    right: tuple[int, int, int]  # world direction of the image's +column axis on this cell
    up: tuple[int, int, int]  # world direction of the image's -row axis


def _strip_cells() -> tuple[Cell, ...]:
    # raw GL faces: column <-> s, row <-> t, so right = s axis and up = -t axis
    cells = []
    for f in range(6):
        _, s, t = cm.face_basis(f)
        cells.append(Cell(f, 0, f, tuple(int(v) for v in s), tuple(int(-v) for v in t)))
    return tuple(cells)


# Seen from inside the cube with -Z in the middle: -Z has right +X, up +Y; its neighbours unfold
# around it so that every shared edge is continuous in the image.
_VERTICAL = (
    Cell(2, 0, 1, (1, 0, 0), (0, 0, 1)),  # +Y (top)
    Cell(1, 1, 0, (0, 0, -1), (0, 1, 0)),  # -X
    Cell(5, 1, 1, (1, 0, 0), (0, 1, 0)),  # -Z (centre)
    Cell(0, 1, 2, (0, 0, 1), (0, 1, 0)),  # +X
    Cell(3, 2, 1, (1, 0, 0), (0, 0, -1)),  # -Y
    Cell(4, 3, 1, (1, 0, 0), (0, -1, 0)),  # +Z, rotated 180 degrees (continues below -Y)
)
_HORIZONTAL = (
    Cell(2, 0, 1, (1, 0, 0), (0, 0, 1)),  # +Y above -Z
    Cell(1, 1, 0, (0, 0, -1), (0, 1, 0)),  # -X
    Cell(5, 1, 1, (1, 0, 0), (0, 1, 0)),  # -Z
    Cell(0, 1, 2, (0, 0, 1), (0, 1, 0)),  # +X
    Cell(4, 1, 3, (-1, 0, 0), (0, 1, 0)),  # +Z (upright, continues right of +X)
    Cell(3, 2, 1, (1, 0, 0), (0, 0, -1)),  # -Y below -Z
)
CELLS: dict[str, tuple[tuple[int, int], tuple[Cell, ...]]] = {
    "vertical_cross": ((4, 3), _VERTICAL),
    "horizontal_cross": ((3, 4), _HORIZONTAL),
    "strip": ((1, 6), _strip_cells()),
}
_RATIOS = {  # (width units, height units)
    "latlong": (2, 1),
    "vertical_cross": (3, 4),
    "horizontal_cross": (4, 3),
    "angular": (1, 1),
    "strip": (6, 1),
    "mirror_ball": (1, 1),  # never auto-detected: a 1:1 image reads as angular
}


# ----------------------------------------------------------------------------------- layout checks


def detect_layout(width: int, height: int) -> str:
    """The layout implied by an image's aspect ratio (2:1, 3:4, 4:3, 1:1, 6:1), or ValueError."""
    for name, (a, b) in _RATIOS.items():
        if width * b == height * a and name != "mirror_ball":
            return name
    raise ValueError(f"cannot tell the layout of a {width}x{height} image: expected an aspect ratio of "
                     "2:1 (latlong), 3:4 (vertical_cross), 4:3 (horizontal_cross), 1:1 (angular) or 6:1 (strip)")


def check_layout(layout: str, width: int, height: int) -> None:
    """Raise ValueError naming the layout and size if the image cannot be in that layout."""
    if layout not in _RATIOS:
        raise ValueError(f"unknown layout {layout!r}; expected one of {', '.join(LAYOUTS)}")
    a, b = _RATIOS[layout]
    if width * b != height * a or width % a or height % b:
        raise ValueError(f"layout {layout} needs a {a}:{b} image made of whole cells, got {width}x{height}")


def native_face_size(layout: str, width: int, height: int) -> int:
    """Face size that keeps the source's resolution (lat-long/angular: a 90 degree span in pixels)."""
    if layout in CELLS:
        return height // CELLS[layout][0][0]
    return max(1, width // 4)


# -------------------------------------------------------------------------------- cells <-> cube


@lru_cache(maxsize=16)
def _cell_maps(layout: str, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols), each (6, n, n): layout pixel of every cube texel (exact, a permutation per cell)."""
    _, cells = CELLS[layout]
    pts = cm.face_directions(n)
    pts = pts / np.abs(pts).max(axis=-1, keepdims=True)  # back onto the unit cube
    rows = np.empty((6, n, n), np.int64)
    cols = np.empty((6, n, n), np.int64)
    for cell in cells:
        p = pts[cell.face]
        a = p @ np.asarray(cell.right, float)
        b = p @ np.asarray(cell.up, float)
        cols[cell.face] = cell.col * n + np.rint((a + 1) * 0.5 * n - 0.5).astype(np.int64)
        rows[cell.face] = cell.row * n + np.rint((1 - b) * 0.5 * n - 0.5).astype(np.int64)
    rows.setflags(write=False)
    cols.setflags(write=False)
    return rows, cols


def cells_to_cube(image: np.ndarray, layout: str) -> np.ndarray:
    """Cut a cross or strip (H, W, C) into faces (6, n, n, C) at its own cell size (an exact copy)."""
    image = np.asarray(image)
    h, w = image.shape[:2]
    check_layout(layout, w, h)
    n = native_face_size(layout, w, h)
    rows, cols = _cell_maps(layout, n)
    return np.ascontiguousarray(image[rows, cols])


def cube_to_cells(faces: np.ndarray, layout: str) -> np.ndarray:
    """Lay faces (6, n, n, C) out as a cross or strip; cells that hold no face are zero (black)."""
    faces = np.asarray(faces)
    n = faces.shape[1]
    (gr, gc), _ = CELLS[layout]
    out = np.zeros((gr * n, gc * n, faces.shape[3]), faces.dtype)
    rows, cols = _cell_maps(layout, n)
    out[rows, cols] = faces
    return out


def layout_directions(layout: str, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(directions (H, W, 3), valid (H, W) bool) of every pixel of a cross/strip with cell size n."""
    (gr, gc), cells = CELLS[layout]
    d = np.zeros((gr * n, gc * n, 3))
    valid = np.zeros((gr * n, gc * n), bool)
    c = (np.arange(n) + 0.5) * (2.0 / n) - 1.0
    b, a = np.meshgrid(-c, c, indexing="ij")  # a grows with the column, b with -row
    for cell in cells:
        centre = cm.face_basis(cell.face)[0]
        p = centre + a[..., None] * np.asarray(cell.right, float) + b[..., None] * np.asarray(cell.up, float)
        sl = (slice(cell.row * n, (cell.row + 1) * n), slice(cell.col * n, (cell.col + 1) * n))
        d[sl] = p / np.linalg.norm(p, axis=-1, keepdims=True)
        valid[sl] = True
    return d, valid


# --------------------------------------------------------------------------------------- angular


def _disc_directions(width: int, polar) -> tuple[np.ndarray, np.ndarray]:
    """(directions (W, W, 3), inside (W, W) bool) of a disc map centred on -Z whose radius r in [0, 1]
    maps to the polar angle `polar(r)` from -Z (angular and mirror-ball maps differ only there)."""
    c = (np.arange(width) + 0.5) * (2.0 / width) - 1.0
    v, u = np.meshgrid(-c, c, indexing="ij")  # u right (+X), v up (+Y)
    r = np.sqrt(u * u + v * v)
    theta = polar(np.minimum(r, 1.0))
    scale = np.where(r > 0, np.sin(theta) / np.where(r > 0, r, 1), 0.0)
    d = np.stack([u * scale, v * scale, -np.cos(theta)], axis=-1)
    return d, r <= 1.0


def _disc_uv(dirs: np.ndarray, radius_over_rxy) -> tuple[np.ndarray, np.ndarray]:
    """(u, v) in [-1, 1] of directions on a disc map: `radius_over_rxy(theta, rxy)` is the disc radius
    of polar angle theta divided by the direction's xy length (rxy > 0 there)."""
    d = np.asarray(dirs, dtype=np.float64)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    rxy = np.sqrt(x * x + y * y)
    theta = np.arctan2(rxy, -z)
    k = np.where(rxy > 0, radius_over_rxy(theta, np.where(rxy > 0, rxy, 1)), 0.0)
    return x * k, y * k


def angular_directions(width: int) -> tuple[np.ndarray, np.ndarray]:
    """(directions (W, W, 3), inside (W, W) bool) of an angular map: centre -Z, rim +Z, r ~ angle."""
    return _disc_directions(width, lambda r: r * np.pi)


def direction_to_angular_uv(dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(u, v) in [-1, 1] (u right = +X, v up = +Y) of directions; r = angle from -Z over pi."""
    return _disc_uv(dirs, lambda theta, rxy: theta / (np.pi * rxy))


def angular_solid_angles(width: int) -> np.ndarray:
    """(W, W) solid angle of each angular-map pixel (0 outside the disc): pi sin(pi r)/r * pixel area."""
    c = (np.arange(width) + 0.5) * (2.0 / width) - 1.0
    v, u = np.meshgrid(c, c, indexing="ij")
    r = np.sqrt(u * u + v * v)
    dens = np.where(r > 0, np.pi * np.sin(np.pi * np.minimum(r, 1)) / np.where(r > 0, r, 1), np.pi * np.pi)
    return np.where(r <= 1, dens * (2.0 / width) ** 2, 0.0)


def sample_angular(image: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Bilinear lookup of an angular map (W, W, C) in directions (..., 3), clamped at the border."""
    image = np.asarray(image, dtype=np.float32)
    c = image.shape[2]
    shape = dirs.shape[:-1]
    u, v = direction_to_angular_uv(dirs.reshape(-1, 3))
    return _disc_gather(image, u, v).reshape(*shape, c)


# ----------------------------------------------------------------------------------- mirror ball


def mirror_ball_directions(width: int) -> tuple[np.ndarray, np.ndarray]:
    """(directions (W, W, 3), inside (W, W)) of a mirror-ball image: centre -Z, rim +Z, r = sin(theta/2)."""
    return _disc_directions(width, lambda r: 2.0 * np.arcsin(r))


def direction_to_mirror_ball_uv(dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(u, v) in [-1, 1] of directions on a mirror ball: radius sin(theta/2), theta the angle from -Z."""
    return _disc_uv(dirs, lambda theta, rxy: np.sin(theta / 2) / rxy)


def disc_directions(layout: str, width: int) -> tuple[np.ndarray, np.ndarray]:
    return angular_directions(width) if layout == "angular" else mirror_ball_directions(width)


def disc_solid_angles(layout: str, width: int) -> np.ndarray:
    """Pixel solid angles; a mirror ball's is the same everywhere: dω/dA = 4 (4π over the unit disc)."""
    if layout == "angular":
        return angular_solid_angles(width)
    c = (np.arange(width) + 0.5) * (2.0 / width) - 1.0
    v, u = np.meshgrid(c, c, indexing="ij")
    return np.where(u * u + v * v <= 1.0, 4.0 * (2.0 / width) ** 2, 0.0)


def sample_disc(image: np.ndarray, dirs: np.ndarray, layout: str) -> np.ndarray:
    """Bilinear lookup of an angular map or mirror ball (W, W, C) in directions (..., 3)."""
    if layout == "angular":
        return sample_angular(image, dirs)
    image = np.asarray(image, dtype=np.float32)
    c = image.shape[2]
    shape = dirs.shape[:-1]
    u, v = direction_to_mirror_ball_uv(dirs.reshape(-1, 3))
    return _disc_gather(image, u, v).reshape(*shape, c)


def _disc_gather(image: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    w, c = image.shape[1], image.shape[2]
    x = ((u + 1) * 0.5 * w - 0.5).astype(np.float32)
    y = ((1 - v) * 0.5 * w - 0.5).astype(np.float32)
    x0 = np.clip(np.floor(x), -1, w - 1)
    y0 = np.clip(np.floor(y), -1, w - 1)
    fx = np.clip(x - x0, 0, 1)
    fy = np.clip(y - y0, 0, 1)
    p = np.pad(image, ((1, 1), (1, 1), (0, 0)), mode="edge").reshape(-1, c)
    base = (y0.astype(np.intp) + 1) * (w + 2) + x0.astype(np.intp) + 1
    return cm.bilinear_gather(p, base, w + 2, fx, fy)


# ------------------------------------------------------------------------------ whole conversions


def image_to_cube(image: np.ndarray, layout: str, size: int, filter: str = "auto",
                  rotation: np.ndarray | None = None, progress=None) -> tuple[np.ndarray, dict]:
    """Any layout (H, W, C) -> faces (6, size, size, C); also returns what it did (for node stats).

    `size` 0 keeps the source's own resolution. Filters (and `progress`) as in `cubemap.latlong_to_cube`.
    `rotation` (3x3, see `rotation_matrix`) turns the environment: a source direction d lands at
    rotation @ d. It rotates the lookup directions of the one resampling, so it costs no extra filtering."""
    image = np.asarray(image, dtype=np.float32)
    h, w = image.shape[:2]
    check_layout(layout, w, h)
    native = native_face_size(layout, w, h)
    size = int(size) or native
    if layout == "latlong":
        ratio = cm.latlong_minification(w, size)
    else:
        ratio = native / size
    mode = cm.resolve_filter(filter, ratio)
    rot = None if rotation is None or np.allclose(rotation, np.eye(3), atol=1e-12) else np.asarray(rotation)
    if rot is not None:
        faces = _rotated_to_cube(image, layout, size, mode, rot)
    elif layout == "latlong":
        faces = cm.latlong_to_cube(image, size, mode, progress)
    elif layout in DISCS:
        if mode == "area":
            dirs, inside = disc_directions(layout, w)
            wts = disc_solid_angles(layout, w)
            faces = cm.splat_to_cube(image[inside], dirs[inside].astype(np.float32),
                                   wts[inside].astype(np.float32), size,
                                   fallback=lambda d: sample_disc(image, d, layout))
        else:
            faces = sample_disc(image, cm.face_directions(size, np.float32), layout)
    else:
        faces = cm.resample_cube(cells_to_cube(image, layout), size, mode)
    info = {"layout": layout, "source": f"{w}x{h}", "face_size": size, "native_face_size": native,
            "minification": round(float(ratio), 3), "minified": bool(ratio > 1.0 + 1e-9), "filter": mode}
    return faces.astype(np.float32, copy=False), info


def _rotated_to_cube(image: np.ndarray, layout: str, size: int, mode: str, rot: np.ndarray) -> np.ndarray:
    """One resampling with rotated directions: bilinear looks the source up at rot^T d (rows: d @ rot);
    area splats every source sample at rot @ d."""
    h, w = image.shape[:2]
    if layout == "latlong":
        def sampler(d: np.ndarray) -> np.ndarray:
            return cm.sample_latlong(image, d)
    elif layout in DISCS:
        def sampler(d: np.ndarray) -> np.ndarray:
            return sample_disc(image, d, layout)
    else:
        src = cells_to_cube(image, layout)

        def sampler(d: np.ndarray) -> np.ndarray:
            return cm.sample_cube(src, d)

    if layout in CELLS and np.array_equal(np.abs(rot), np.abs(rot).astype(bool)):
        # a multiple of 90 degrees maps texel centres onto texel centres: permute them exactly
        return cm.sample_cube(cm.resample_cube(src, size, mode), cm.face_directions(size) @ rot, "nearest")

    def lookup(d: np.ndarray) -> np.ndarray:
        return sampler((d.reshape(-1, 3) @ rot).astype(np.float32)).reshape(*d.shape[:-1], -1)

    if mode != "area":
        return lookup(cm.face_directions(size, np.float32))
    if layout == "latlong":
        dirs, wts, vals = cm.latlong_directions(w, h), cm.latlong_solid_angles(w, h), image
    elif layout in DISCS:
        dirs, inside = disc_directions(layout, w)
        dirs, wts, vals = dirs[inside], disc_solid_angles(layout, w)[inside], image[inside]
    else:
        n = src.shape[1]
        dirs, wts, vals = cm.face_directions(n), cm.texel_solid_angles(n), src
    c = image.shape[-1]
    return cm.splat_to_cube(vals.reshape(-1, c), (dirs.reshape(-1, 3) @ rot.T).astype(np.float32),
                            np.asarray(wts, np.float32).ravel(), size, fallback=lookup)


def rotation_matrix(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """R = R_-z(roll) R_x(pitch) R_y(yaw) from degrees: yaw about +Y, counter-clockwise seen from above
    (right-hand rule: yaw 90 takes -Z to -X), then pitch about +X, then roll about -Z."""
    a, b, c = np.radians([yaw, pitch, roll])
    ry = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    rx = np.array([[1, 0, 0], [0, np.cos(b), -np.sin(b)], [0, np.sin(b), np.cos(b)]])
    rz = np.array([[np.cos(-c), -np.sin(-c), 0], [np.sin(-c), np.cos(-c), 0], [0, 0, 1]])
    r = rz @ rx @ ry
    r[np.abs(r) < 1e-15] = 0.0  # multiples of 90 degrees give an exact signed permutation
    return np.rint(r) if np.allclose(r, np.rint(r), atol=1e-12) else r


def cube_to_image(faces: np.ndarray, layout: str, width: int, filter: str = "auto") -> np.ndarray:
    """Faces (6, n, n, C) -> an image in `layout` that is `width` pixels wide (crosses: whole cells)."""
    faces = np.asarray(faces, dtype=np.float32)
    n = faces.shape[1]
    if layout == "latlong":
        return cm.cube_to_latlong(faces, width, filter)
    if layout in DISCS:
        # centre pixel (angular: 2 pi / width rad, mirror ball: 4 / width) over a face-centre texel (2 / n)
        span = np.pi if layout == "angular" else 2.0
        ratio = span * n / width
        src = faces
        if cm.resolve_filter(filter, ratio) == "area" and ratio >= 2:
            src = cm.resample_cube(faces, max(1, int(np.ceil(width / span))), "area")
        dirs, inside = disc_directions(layout, width)
        out = cm.sample_cube(src, dirs.astype(np.float32))
        out[~inside] = 0
        return out
    if layout not in CELLS:
        raise ValueError(f"unknown layout {layout!r}; expected one of {', '.join(LAYOUTS)}")
    cells_wide = CELLS[layout][0][1]
    if width < cells_wide or width % cells_wide:
        raise ValueError(f"layout {layout} needs a width that is a multiple of {cells_wide}, got {width}")
    face = width // cells_wide
    return cube_to_cells(cm.resample_cube(faces, face, filter), layout)

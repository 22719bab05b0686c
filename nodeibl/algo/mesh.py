"""Mesh helpers shared by the generators and the OBJ loader: normals, welding, transforms, checks.

Conventions every mesh here follows (docs/conventions.md: right-handed, +Y up):
- front faces are counter-clockwise seen from outside, so cross(b - a, c - a) points outward;
- normals are unit length and point outward; uvs lie in [0, 1] with v = 0 at the bottom (GL/OBJ);
- positions, normals and uvs are float32, indices uint32 (F, 3), returned as `datatypes.Mesh`.

The generators live in `primitives.py` and `teapot.py`, the OBJ reader in `obj.py`; `shapes.make` picks one
(a module of its own, so that this one imports none of them and they all import this one).
"""

from __future__ import annotations

import numpy as np

from ..datatypes import Mesh


def new_mesh(positions: np.ndarray, normals: np.ndarray, uvs: np.ndarray, indices: np.ndarray,
             name: str, source: str = "", **meta: object) -> Mesh:
    """Build a `Mesh` with the meta every producer fills in (name, triangle count, source path)."""
    idx = np.ascontiguousarray(indices, dtype=np.uint32).reshape(-1, 3)
    info = {"name": name, "triangles": int(len(idx)), "source": source}
    info.update(meta)
    return Mesh(positions, normals, uvs, idx, info)


# ------------------------------------------------------------------------------------------ normals


def face_cross(positions: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """cross(b - a, c - a) per triangle: outward for CCW faces, length = twice the triangle's area."""
    p = np.asarray(positions, dtype=np.float64)
    tri = p[np.asarray(indices, dtype=np.int64).reshape(-1, 3)]
    return np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])


def normalize_rows(v: np.ndarray, fallback: tuple[float, float, float] = (0.0, 1.0, 0.0)) -> np.ndarray:
    """Unit rows; rows of (near) zero length become `fallback` so no NaN ever reaches a shader."""
    v = np.asarray(v, dtype=np.float64)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    ok = n[..., 0] > 1e-30
    out = np.empty_like(v)
    out[ok] = v[ok] / n[ok]
    out[~ok] = fallback
    return out


def smooth_normals(positions: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals: the sum of the unnormalised face normals around each vertex.

    Weighting by area keeps tiny sliver triangles (common at poles and in scans) from tilting the
    normal. Vertices that touch no non-degenerate face get +Y.
    """
    n = len(positions)
    fc = face_cross(positions, indices)
    idx = np.asarray(indices, dtype=np.int64).reshape(-1, 3)
    acc = np.zeros((n, 3))
    for k in range(3):
        for c in range(3):
            acc[:, c] += np.bincount(idx[:, k], weights=fc[:, c], minlength=n)
    return normalize_rows(acc)


def weld_normals(keys: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Average unit normals over vertices that share a key (same position): smooth shading across seams."""
    inv = unique_rows(keys)[1]
    acc = np.zeros((int(inv.max()) + 1 if len(inv) else 0, 3))
    for c in range(3):
        acc[:, c] = np.bincount(inv, weights=normals[:, c], minlength=len(acc))
    return normalize_rows(acc)[inv]


def unique_rows(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For integer key rows (N, K): the index of each distinct row's first occurrence, in the rows'
    lexicographic order, and each row's index among them, i.e. `np.unique(keys, axis=0,
    return_index=True, return_inverse=True)[1:]` exactly (tested), by a stable lexsort of the columns
    instead of numpy's sort of the rows as one structured dtype (~10x slower)."""
    k = np.asarray(keys)
    if len(k) == 0:
        return np.zeros(0, np.intp), np.zeros(0, np.intp)
    k = k.reshape(len(k), -1)
    perm = np.lexsort(k.T[::-1])  # first column most significant; ties keep the row order
    ordered = k[perm]
    new = np.empty(len(k), dtype=bool)
    new[0] = True
    new[1:] = (ordered[1:] != ordered[:-1]).any(axis=1)
    inv = np.empty(len(k), dtype=np.intp)
    inv[perm] = np.cumsum(new) - 1
    return perm[new], inv


def position_keys(positions: np.ndarray, tolerance: float) -> np.ndarray:
    """Integer grid keys of positions (points closer than `tolerance` usually share a key)."""
    return np.round(np.asarray(positions, dtype=np.float64) / tolerance).astype(np.int64)


def drop_degenerate(positions: np.ndarray, indices: np.ndarray, eps: float = 1e-12) -> np.ndarray:
    """Triangles with a repeated corner or (relative) zero area removed (e.g. at patch poles)."""
    idx = np.asarray(indices, dtype=np.int64).reshape(-1, 3)
    if len(idx) == 0:
        return idx
    fc = face_cross(positions, idx)
    extent = float(np.ptp(np.asarray(positions, dtype=np.float64), axis=0).max()) or 1.0
    area2 = np.linalg.norm(fc, axis=1)
    same = (idx[:, 0] == idx[:, 1]) | (idx[:, 1] == idx[:, 2]) | (idx[:, 0] == idx[:, 2])
    return idx[~same & (area2 > eps * extent * extent)]


def compact(positions: np.ndarray, normals: np.ndarray, uvs: np.ndarray, indices: np.ndarray):
    """Drop vertices no triangle uses and renumber (keeps the first-use order stable)."""
    idx = np.asarray(indices, dtype=np.int64).reshape(-1, 3)
    used = np.unique(idx)
    remap = np.full(len(positions), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return positions[used], normals[used], uvs[used], remap[idx]


# ------------------------------------------------------------------------------------------ measures


def signed_volume(mesh: Mesh, origin: np.ndarray | None = None) -> float:
    """Volume by the divergence theorem, Σ a·(b×c)/6: positive when the faces wind CCW from outside.

    For a closed mesh the origin does not matter; for an open one the result is the volume of the
    cone from `origin` over the surface, which tests use to close a surface with a flat cap.
    """
    p = mesh.positions.astype(np.float64)
    if origin is not None:
        p = p - np.asarray(origin, dtype=np.float64)
    tri = p[mesh.indices.astype(np.int64)]
    return float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0)


def is_sphere(mesh: Mesh, tolerance: float = 1e-3) -> bool:
    """Whether the vertices lie on one sphere with normals pointing from its centre (the bounding box's),
    within `tolerance` of its radius: a glass sphere's exit never lies past the critical angle, so the
    renderer leaves out what follows total internal reflections."""
    p = mesh.positions.astype(np.float64)
    if len(p) == 0:
        return False
    lo, hi = p.min(axis=0), p.max(axis=0)
    r = p - (lo + hi) / 2
    rad = np.linalg.norm(r, axis=1)
    big = float(rad.max())
    if big <= 0 or float(np.ptp(rad)) > tolerance * big:
        return False
    return bool(np.all(np.abs(mesh.normals.astype(np.float64) - r / rad[:, None]) <= tolerance))


def surface_area(mesh: Mesh) -> float:
    return float(np.linalg.norm(face_cross(mesh.positions, mesh.indices), axis=1).sum() / 2.0)


# ---------------------------------------------------------------------------------------- transforms


def euler_matrix(degrees: tuple[float, float, float] | list[float] | np.ndarray) -> np.ndarray:
    """Rotation for Euler angles in degrees, XYZ order: about X first, then Y, then Z (fixed axes).

    That is R = Rz @ Ry @ Rx, Blender's default 'XYZ' Euler mode, so numbers typed into Blender's
    rotation fields give the same orientation here.
    """
    ax, ay, az = np.radians(np.asarray(degrees, dtype=np.float64))
    cx, sx, cy, sy, cz, sz = np.cos(ax), np.sin(ax), np.cos(ay), np.sin(ay), np.cos(az), np.sin(az)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


def transform(mesh: Mesh, translate=(0.0, 0.0, 0.0), rotate=(0.0, 0.0, 0.0), scale: float = 1.0) -> Mesh:
    """Scale (uniform, > 0), then rotate (XYZ Euler degrees), then translate the mesh.

    Normals go through the inverse transpose of the linear part and are renormalised, which keeps
    them perpendicular to the surface for any linear map (a no-op difference for uniform scale,
    but the correct rule if non-uniform scale is ever added).
    """
    if not scale > 0:
        raise ValueError(f"mesh scale must be > 0, got {scale}")
    m = euler_matrix(rotate) * float(scale)
    t = np.asarray(translate, dtype=np.float64)
    if np.allclose(m, np.eye(3), atol=0, rtol=0) and not t.any():
        return mesh
    p = mesh.positions.astype(np.float64) @ m.T + t
    n = normalize_rows(mesh.normals.astype(np.float64) @ np.linalg.inv(m))  # (M^-T n) as rows
    return Mesh(p, n, mesh.uvs, mesh.indices, dict(mesh.meta))


def fit_unit_sphere(mesh: Mesh) -> Mesh:
    """Centre the bounding box at the origin and scale so the farthest vertex is at distance 1.

    Scanned models come in arbitrary units (the bunny is 0.15 wide, Newell's teapot 6.5); this makes
    them interchangeable with the unit primitives under the same camera.
    """
    if len(mesh.positions) == 0:
        return mesh
    p = mesh.positions.astype(np.float64)
    centre = (p.min(axis=0) + p.max(axis=0)) / 2.0
    radius = float(np.linalg.norm(p - centre, axis=1).max())
    if radius <= 0:
        raise ValueError("cannot normalize a mesh whose vertices all coincide")
    return Mesh((p - centre) / radius, mesh.normals, mesh.uvs, mesh.indices, dict(mesh.meta))


def validate(mesh: Mesh, where: str = "mesh") -> None:
    """Raise ValueError for meshes a renderer cannot draw: empty, NaN/inf, zero normals."""
    if len(mesh.indices) == 0:
        raise ValueError(f"{where}: mesh has no triangles")
    if not np.isfinite(mesh.positions).all():
        raise ValueError(f"{where}: mesh has NaN or infinite vertex positions")
    lengths = np.linalg.norm(mesh.normals, axis=1)
    if not np.isfinite(lengths).all() or (np.abs(lengths - 1) > 1e-3).any():
        raise ValueError(f"{where}: mesh normals must be finite unit vectors")

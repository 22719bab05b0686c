"""Analytic primitives: UV sphere, cube, torus, plane and the two Platonic solids the seed offers.

All are centred at the origin and sized to the unit sphere (sphere radius 1, cube [-1, 1]^3,
torus R = 0.75 / r = 0.25, plane [-1, 1]^2, polyhedra of circumradius 1), so one camera frames any
of them. Smooth shapes have exact analytic normals; the cube and polyhedra are flat-shaded (one
vertex per face corner) so their edges stay sharp under reflection.
"""

from __future__ import annotations

import numpy as np

from ..datatypes import Mesh
from .mesh import drop_degenerate, new_mesh, normalize_rows

PHI = (1.0 + 5.0**0.5) / 2.0
TORUS_MAJOR = 0.75
TORUS_MINOR = 0.25


def _grid_indices(rows: int, cols: int) -> np.ndarray:
    """Two CCW triangles per cell of a (rows+1) x (cols+1) vertex grid laid out row-major.

    CCW holds when the row direction × column direction points outward (callers arrange that).
    """
    r, c = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    a = r * (cols + 1) + c
    b = a + 1
    d = a + (cols + 1)
    e = d + 1
    return np.stack([np.stack([a, d, e], -1), np.stack([a, e, b], -1)], axis=2).reshape(-1, 3)


def sphere(subdivisions: int = 16) -> Mesh:
    """UV sphere of radius 1: `subdivisions` rings of latitude, twice as many segments of longitude.

    Normals equal positions. u follows the lat-long convention (u = (1 + atan2(x, -z)/pi)/2, so
    u = 0.5 faces -Z); v = 1 at the north pole. The seam column is duplicated (u = 0 and u = 1) and
    the poles get one vertex per segment so every triangle has its own pole uv; the pole quads
    collapse to single triangles.
    """
    rings = max(int(subdivisions), 2)
    segs = max(2 * rings, 3)
    theta = np.linspace(0.0, np.pi, rings + 1)             # polar angle from +Y, row index
    u = np.linspace(0.0, 1.0, segs + 1)                     # column index
    phi = np.pi * (2.0 * u - 1.0)                           # atan2(x, -z)
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    x = st * np.sin(phi)[None, :]
    y = np.broadcast_to(ct, x.shape)
    z = -st * np.cos(phi)[None, :]
    pos = np.stack([x, y, z], -1).reshape(-1, 3)
    pos[np.abs(pos) < 1e-15] = 0.0
    uu, vv = np.meshgrid(u, 1.0 - theta / np.pi)
    uv = np.stack([uu, vv], -1).reshape(-1, 2)
    # rows run south (d/dtheta), columns east (d/dphi): d/dtheta x d/dphi points inward, so the
    # grid winding is reversed; the pole cells collapse to one triangle each (zero-area one dropped)
    tris = drop_degenerate(pos, _grid_indices(rings, segs)[:, ::-1])
    return new_mesh(pos, normalize_rows(pos), uv, tris, "sphere", rings=rings, segments=segs)


def torus(subdivisions: int = 16) -> Mesh:
    """Torus around +Y, major radius 0.75, tube radius 0.25 (outer radius 1).

    `subdivisions` segments around the tube, twice as many around the ring. The normal is the unit
    vector from the tube's centre circle to the point — exact for a torus.
    """
    minor_n = max(int(subdivisions), 3)
    major_n = 2 * minor_n
    a = np.linspace(0.0, 2 * np.pi, major_n + 1)            # around the ring (rows)
    b = np.linspace(0.0, 2 * np.pi, minor_n + 1)            # around the tube (columns)
    ca, sa = np.cos(a)[:, None], np.sin(a)[:, None]
    cb, sb = np.cos(b)[None, :], np.sin(b)[None, :]
    nrm = np.stack(np.broadcast_arrays(cb * ca, sb + 0 * ca, -cb * sa), -1).reshape(-1, 3)
    centre = np.stack(np.broadcast_arrays(TORUS_MAJOR * ca + 0 * cb, 0 * ca * cb, -TORUS_MAJOR * sa + 0 * cb),
                      -1).reshape(-1, 3)
    pos = centre + TORUS_MINOR * nrm
    uu, vv = np.meshgrid(np.linspace(0, 1, minor_n + 1), np.linspace(0, 1, major_n + 1))
    uv = np.stack([uu, vv], -1).reshape(-1, 2)
    # rows advance the ring angle (d/da), columns the tube angle (d/db); d/da x d/db points outward
    tris = _grid_indices(major_n, minor_n)
    return new_mesh(pos, normalize_rows(nrm), uv, tris, "torus", major_radius=TORUS_MAJOR,
                    minor_radius=TORUS_MINOR)


def _flat_polyhedron(faces: list[np.ndarray], name: str, **meta: object) -> Mesh:
    """Flat-shaded mesh of convex faces (each (k, 3), CCW from outside): one vertex per face corner.

    Each face is fanned from its first corner and gets a planar uv projection scaled into [0, 1].
    """
    pos, nrm, uvs, tris = [], [], [], []
    base = 0
    for f in faces:
        f = np.asarray(f, dtype=np.float64)
        n = np.cross(f[1] - f[0], f[2] - f[0])
        n /= np.linalg.norm(n)
        # tangent frame in the face plane for the uv projection
        t = f[1] - f[0]
        t /= np.linalg.norm(t)
        bt = np.cross(n, t)
        st = np.stack([(f - f[0]) @ t, (f - f[0]) @ bt], -1)
        lo, span = st.min(axis=0), float(np.ptp(st, axis=0).max())
        uvs.append((st - lo) / span)
        pos.append(f)
        nrm.append(np.repeat(n[None], len(f), 0))
        k = len(f)
        tris.extend([(base, base + i, base + i + 1) for i in range(1, k - 1)])
        base += k
    return new_mesh(np.concatenate(pos), np.concatenate(nrm), np.concatenate(uvs), np.array(tris),
                    name, **meta)


def _ccw_around(points: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Points of a convex face sorted counter-clockwise seen from outside (along `axis`)."""
    c = points.mean(axis=0)
    t = points[0] - c
    t /= np.linalg.norm(t)
    b = np.cross(axis, t)
    ang = np.arctan2((points - c) @ b, (points - c) @ t)
    return points[np.argsort(ang)]


def cube() -> Mesh:
    """Cube [-1, 1]^3: 6 faces x 4 vertices = 24 vertices, 12 triangles, per-face normals."""
    faces = []
    for axis in range(3):
        for sign in (1.0, -1.0):
            n = np.zeros(3)
            n[axis] = sign
            u = np.zeros(3)
            u[(axis + 1) % 3] = 1.0
            v = np.cross(n, u)
            corners = np.array([n - u - v, n + u - v, n + u + v, n - u + v])  # CCW around n
            faces.append(corners)
    return _flat_polyhedron(faces, "cube")


def plane() -> Mesh:
    """The square [-1, 1]^2 in the XZ plane facing +Y (2 triangles); u along +X, v along -Z."""
    pos = np.array([[-1, 0, 1], [1, 0, 1], [1, 0, -1], [-1, 0, -1]], dtype=np.float64)
    nrm = np.tile([0.0, 1.0, 0.0], (4, 1))
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=np.float64)
    return new_mesh(pos, nrm, uv, np.array([[0, 1, 2], [0, 2, 3]]), "plane")


def icosahedron_vertices() -> np.ndarray:
    """The 12 vertices (0, ±1, ±φ) and cyclic permutations, scaled to circumradius 1."""
    v = []
    for a in (-1.0, 1.0):
        for b in (-PHI, PHI):
            v += [(0.0, a, b), (a, b, 0.0), (b, 0.0, a)]
    v = np.array(v)
    return v / np.linalg.norm(v[0])


def _icosahedron_faces() -> list[tuple[int, int, int]]:
    """The 20 triangles: vertex triples that are pairwise one edge apart, wound CCW from outside."""
    v = icosahedron_vertices()
    d = np.linalg.norm(v[:, None] - v[None], axis=-1)
    edge = d[d > 1e-9].min()
    adj = np.abs(d - edge) < 1e-6
    faces = []
    for i in range(12):
        for j in range(i + 1, 12):
            for k in range(j + 1, 12):
                if adj[i, j] and adj[j, k] and adj[i, k]:
                    n = np.cross(v[j] - v[i], v[k] - v[i])
                    faces.append((i, j, k) if n @ v[i] > 0 else (i, k, j))
    return faces


def icosahedron() -> Mesh:
    """Regular icosahedron of circumradius 1, flat-shaded (60 vertices, 20 triangles)."""
    v = icosahedron_vertices()
    return _flat_polyhedron([v[list(f)] for f in _icosahedron_faces()], "icosahedron", circumradius=1.0)


def dodecahedron() -> Mesh:
    """Regular dodecahedron of circumradius 1, flat-shaded: the icosahedron's dual.

    Its 20 vertices are the (normalised) centres of the icosahedron's faces and each of its 12
    pentagons surrounds one icosahedron vertex. Pentagons are fanned: 60 vertices, 36 triangles.
    """
    v = icosahedron_vertices()
    tri = _icosahedron_faces()
    centres = np.array([v[list(f)].mean(axis=0) for f in tri])
    centres /= np.linalg.norm(centres, axis=1, keepdims=True)
    faces = []
    for i in range(12):
        ring = centres[[k for k, f in enumerate(tri) if i in f]]
        faces.append(_ccw_around(ring, v[i]))
    return _flat_polyhedron(faces, "dodecahedron", circumradius=1.0)

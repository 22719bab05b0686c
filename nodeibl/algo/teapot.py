"""Newell's teapot (1975), tessellated from its 32 bicubic Bezier patches.

The patch data is Martin Newell's public-domain set (306 control points, 1-based, Z up), typed in
`teapot_newell.txt` next to this module. Two well-known transcription slips in circulating copies
of the bottom ring (points 298/299 and 305/306 swapped, which folds the flat base) are corrected
there, so every row runs the same way round.
The teapot is returned in Newell's units, converted to +Y up: it stands on y = 0, the lid knob
reaches y = 3.15, the spout points to +X and the handle to -X.

Normals are the analytic cross product of the patch derivatives. At the lid knob and the base
centre a whole patch edge collapses to a point and that cross product vanishes; there the
derivatives are taken slightly inside the patch and, after welding, the normals of all vertices at
one position are averaged, which makes the pole normals exactly vertical and the patch seams smooth.
"""

from __future__ import annotations

from importlib import resources

import numpy as np

from ..datatypes import Mesh
from .mesh import drop_degenerate, new_mesh, normalize_rows, position_keys, unique_rows, weld_normals

_DATA = "teapot_newell.txt"  # the control points and patches (package data next to this module)

#: Newell's extents in the +Y-up frame (min corner, max corner); the spout tip is inside a patch.
BOUNDS = ((-3.0, 0.0, -2.0), (3.434, 3.15, 2.0))

# Per patch: weld group (0 pot, 1 lid, 2 handle, 3 spout) and its uv rectangle (u0, u1, v0, v1):
# u follows the patch columns, v its rows. The rings of the pot and lid share u around the axis;
# the base's patches run the other way round, hence their reversed u.
_LAYOUT = (
    [(0, k / 4, (k + 1) / 4, 1.0, 0.75) for k in range(4)]            # rim
    + [(0, k / 4, (k + 1) / 4, 0.75, 0.5) for k in range(4)]          # body, upper
    + [(0, k / 4, (k + 1) / 4, 0.5, 0.25) for k in range(4)]          # body, lower
    + [(2, 0.0, 0.5, 1.0, 0.5), (2, 0.5, 1.0, 1.0, 0.5), (2, 0.0, 0.5, 0.5, 0.0), (2, 0.5, 1.0, 0.5, 0.0)]
    + [(3, 0.0, 0.5, 0.0, 0.5), (3, 0.5, 1.0, 0.0, 0.5), (3, 0.0, 0.5, 0.5, 1.0), (3, 0.5, 1.0, 0.5, 1.0)]
    + [(1, k / 4, (k + 1) / 4, 1.0, 0.5) for k in range(4)]           # lid knob
    + [(1, k / 4, (k + 1) / 4, 0.5, 0.0) for k in range(4)]           # lid
    + [(0, 1 - k / 4, 1 - (k + 1) / 4, 0.0, 0.25) for k in range(4)]  # base
)


def newell_data() -> tuple[np.ndarray, np.ndarray]:
    """Newell's set as typed in `teapot_newell.txt`: points (306, 3) Z up, patches (32, 16) 1-based."""
    text = resources.files("nodeibl.algo").joinpath(_DATA).read_text(encoding="utf-8")
    lines = [ln for ln in text.splitlines() if not ln.startswith("#")]
    cut = lines.index("patches")
    pts = np.array(" ".join(lines[:cut]).split(), dtype=np.float64).reshape(-1, 3)
    return pts, np.array(" ".join(lines[cut + 1:]).split(), dtype=np.int64).reshape(-1, 16)


def control_points() -> np.ndarray:
    """(32, 4, 4, 3) control points [patch, row, column], converted from Z up to +Y up."""
    pts, patches = newell_data()
    zup = pts[patches.reshape(32, 4, 4) - 1]
    return np.stack([zup[..., 0], zup[..., 2], -zup[..., 1]], axis=-1)  # (x, z, -y): a rotation


def _bernstein(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cubic Bernstein basis (n, 4) and its derivative at parameters t."""
    s = 1.0 - t
    b = np.stack([s**3, 3 * t * s**2, 3 * t**2 * s, t**3], -1)
    db = np.stack([-3 * s**2, 3 * s**2 - 6 * t * s, 6 * t * s - 3 * t**2, 3 * t**2], -1)
    return b, db


def evaluate(cp: np.ndarray, t: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points and (unnormalised) normals of patches `cp` (P, 4, 4, 3) on the grid rows t x columns s.

    The normal is dP/ds x dP/dt (column derivative x row derivative): outward for Newell's data,
    whose rows run from the top down and whose columns run clockwise seen from above.
    """
    bt, dbt = _bernstein(t)
    bs, dbs = _bernstein(s)
    p = patch_sum(bt, bs, cp)
    dt = patch_sum(dbt, bs, cp)
    ds = patch_sum(bt, dbs, cp)
    return p, np.cross(ds, dt)


def patch_sum(wa: np.ndarray, wb: np.ndarray, cp: np.ndarray) -> np.ndarray:
    """sum over i, j of wa[a, i] wb[b, j] cp[p, i, j, k]: (P, A, B, 3). The terms are added in the
    order np.einsum("ai,bj,pijk->pabk") adds them (i, then j, from zero; each product (wa wb) cp),
    so the result is bit-identical to it (tested), in 16 whole-array steps instead of einsum's
    unoptimised three-operand loop (the teapot's build was 0.06 s, over half of it in einsum)."""
    n_p, n_a, n_b, n_k = cp.shape[0], wa.shape[0], wb.shape[0], cp.shape[3]
    out = np.zeros((n_p * n_k, n_a * n_b))  # (p k, a b): long contiguous rows for every step
    term = np.empty_like(out)
    for i in range(wa.shape[1]):
        for j in range(wb.shape[1]):
            w = (wa[:, i, None] * wb[None, :, j]).reshape(1, -1)
            np.multiply(w, cp[:, i, j, :].reshape(-1, 1), out=term)
            out += term
    return np.ascontiguousarray(out.reshape(n_p, n_k, n_a, n_b).transpose(0, 2, 3, 1))


#: patch numbers (0-based) of each part of the teapot
PARTS = {"rim": range(0, 4), "body": range(4, 12), "handle": range(12, 16), "spout": range(16, 20),
         "lid": range(20, 28), "bottom": range(28, 32)}


def teapot(subdivisions: int = 16, parts: tuple[str, ...] | None = None, progress=None) -> Mesh:
    """Newell's teapot with `subdivisions` quads along each patch edge (2·32·n² triangles before
    the collapsed pole triangles are dropped); `parts` (keys of PARTS) selects a subset, e.g. no lid.
    `progress(fraction)` is called between the stages (it may raise to cancel: 256 takes ~15 s)."""
    step = progress or (lambda _f: None)
    n = max(int(subdivisions), 1)
    sel = sorted({i for p in (parts or tuple(PARTS)) for i in PARTS[p]})
    cp = control_points()[sel]
    g = np.linspace(0.0, 1.0, n + 1)
    pos, nrm = evaluate(cp, g, g)
    # Collapsed edges (lid knob, base centre): take the derivatives a little inside the patch.
    eps = 1e-3
    ge = np.clip(g, eps, 1 - eps)
    _, nrm_in = evaluate(cp, ge, ge)
    bad = np.linalg.norm(nrm, axis=-1) < 1e-9 * max(1.0, float(np.abs(cp).max())) ** 2
    nrm = np.where(bad[..., None], nrm_in, nrm)
    nrm = normalize_rows(nrm)
    step(0.3)

    lay = np.array(_LAYOUT, dtype=np.float64)[sel]                   # (P, 5)
    uu = lay[:, None, None, 1] + g[None, None, :] * (lay[:, None, None, 2] - lay[:, None, None, 1])
    vv = lay[:, None, None, 3] + g[None, :, None] * (lay[:, None, None, 4] - lay[:, None, None, 3])
    uv = np.stack(np.broadcast_arrays(uu, vv), -1)
    group = np.broadcast_to(lay[:, 0, None, None], pos.shape[:3])

    pos = pos.reshape(-1, 3)
    nrm = nrm.reshape(-1, 3)
    uv = uv.reshape(-1, 2)
    group = group.reshape(-1, 1).astype(np.int64)

    # Smooth shading across seams and poles: average normals over (group, position) ...
    pkey = np.hstack([group, position_keys(pos, 1e-6)])
    nrm = weld_normals(pkey, nrm)
    step(0.5)
    # ... and share a vertex wherever the uv agrees too (uv seams keep their own vertices).
    vkey = np.hstack([pkey, np.round(uv * 1e6).astype(np.int64)])
    first, inv = unique_rows(vkey)
    step(0.8)

    # two CCW triangles per grid cell of every patch
    r, c = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    a = (r * (n + 1) + c).reshape(-1)
    cells = np.stack([a, a + 1, a + n + 1, a + n + 2], -1)            # (n², 4): (0,0) (0,1) (1,0) (1,1)
    offs = (np.arange(len(sel)) * (n + 1) ** 2)[:, None, None]
    q = (cells[None] + offs).reshape(-1, 4)
    tris = np.concatenate([q[:, [0, 1, 3]], q[:, [0, 3, 2]]])          # columns x rows is outward
    tris = inv[tris]
    tris = drop_degenerate(pos[first], tris)
    step(1.0)
    return new_mesh(pos[first], nrm[first], uv[first], tris, "teapot", patches=len(sel),
                    subdivisions=n)

"""Mesh topology checks that decide how the GL renderer draws a mesh (render_gl.py).

Why a separate module: they are pure numpy on positions and indices, tested on their own, and say which
faces an eye can see: a closed outward mesh needs front faces only (`closed_outward`); two-interface
refraction needs a mesh that encloses a volume (`watertight`); an open mesh shows back faces only through
its openings (`opening_caps`).
"""

from __future__ import annotations

import numpy as np


def _closed_and_wound(t: np.ndarray, n: int) -> bool:
    """Welded triangles `t` (vertex ids < n) close a surface consistently wound: every directed edge
    appears once and its reverse once."""
    a, b = np.concatenate([t[:, 0], t[:, 1], t[:, 2]]), np.concatenate([t[:, 1], t[:, 2], t[:, 0]])
    fwd, rev = np.sort(a * n + b), np.sort(b * n + a)
    return not np.any(fwd[1:] == fwd[:-1]) and np.array_equal(fwd, rev)


def closed_outward(positions: np.ndarray, indices: np.ndarray) -> bool:
    """Whether a mesh is a closed surface with counter-clockwise (front) faces outward: then from any
    eye outside it only front faces can be seen, and back faces need not be drawn at all. Vertices are
    welded by exact position only, so a mesh with a crack (or an open one, like Newell's teapot) is
    always drawn whole."""
    tris = np.asarray(indices, np.int64).reshape(-1, 3)
    if len(tris) == 0:
        return False
    _, weld = np.unique(np.asarray(positions, np.float64), axis=0, return_inverse=True)
    t = weld.reshape(-1)[tris]
    if np.any((t[:, 0] == t[:, 1]) | (t[:, 1] == t[:, 2]) | (t[:, 0] == t[:, 2])):
        return False
    if not _closed_and_wound(t, int(weld.max()) + 1):
        return False
    p = np.asarray(positions, np.float64)[tris]
    return float(np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum()) > 0.0  # outward: volume > 0


def watertight(positions: np.ndarray, indices: np.ndarray) -> bool:
    """Whether a mesh encloses a volume, outward: every edge shared by exactly two triangles once vertices
    closer than 1e-6 of its size are welded (a UV sphere's seam) and the triangles that welding collapses
    (its poles) dropped. Two-interface refraction needs that."""
    pos = np.asarray(positions, np.float64)
    tris = np.asarray(indices, np.int64).reshape(-1, 3)
    if len(pos) == 0 or len(tris) == 0:
        return False
    q = max(float(np.ptp(pos, axis=0).max()), 1e-30) * 1e-6
    _, weld = np.unique(np.round(pos / q), axis=0, return_inverse=True)
    t = weld.reshape(-1)[tris]
    keep = (t[:, 0] != t[:, 1]) & (t[:, 1] != t[:, 2]) & (t[:, 0] != t[:, 2])
    t, tris = t[keep], tris[keep]
    if len(t) == 0:
        return False
    if not _closed_and_wound(t, int(weld.max()) + 1):
        return False
    p = pos[tris]
    return float(np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum()) > 0.0


def opening_caps(positions: np.ndarray, indices: np.ndarray) -> list[np.ndarray] | None:
    """The openings of an open mesh, each as its boundary loop's points plus their centroid: the corners of
    a fan that caps it. Where the mesh and its caps make closed, consistently wound parts, each outward
    (positive volume), an eye outside the mesh's box sees a back face only through an opening: along the
    ray, the first crossing of the capped surface is front-facing, so it is a cap nearer than that back
    face. Back faces then need drawing only inside the caps' screen rectangles. None where that does not
    hold (no boundary, a non-manifold or inconsistently wound edge, a branching boundary, an inward part)."""
    tris = np.asarray(indices, np.int64).reshape(-1, 3)
    pos = np.asarray(positions, np.float64)
    if len(tris) == 0:
        return None
    uniq, weld = np.unique(pos, axis=0, return_inverse=True)
    t = weld.reshape(-1)[tris]
    t = t[(t[:, 0] != t[:, 1]) & (t[:, 1] != t[:, 2]) & (t[:, 0] != t[:, 2])]
    n = len(uniq)
    a, b = np.concatenate([t[:, 0], t[:, 1], t[:, 2]]), np.concatenate([t[:, 1], t[:, 2], t[:, 0]])
    fwd = np.sort(a * n + b)
    if np.any(fwd[1:] == fwd[:-1]):
        return None  # an edge used twice the same way: non-manifold or inconsistently wound
    rev = b * n + a
    at = np.minimum(np.searchsorted(fwd, rev), len(fwd) - 1)
    open_edge = fwd[at] != rev  # b -> a has no a -> b: a boundary edge a -> b
    ba, bb = a[open_edge], b[open_edge]
    if len(ba) == 0 or np.any(np.diff(np.sort(ba)) == 0) or np.any(np.diff(np.sort(bb)) == 0):
        return None  # no opening, or a boundary vertex where two openings touch
    nxt = dict(zip(ba.tolist(), bb.tolist(), strict=True))
    loops, seen, _caps = [], set(), []
    for start in nxt:
        if start in seen:
            continue
        loop = [start]
        seen.add(start)
        v = nxt[start]
        while v != start:
            if v in seen or v not in nxt:
                return None
            loop.append(v)
            seen.add(v)
            v = nxt[v]
        loops.append(np.array(loop))
    # cap fans (centroid, b, a) pair every boundary edge a -> b with its reverse
    centroids = np.array([uniq[lp].mean(axis=0) for lp in loops])
    allp = np.vstack([uniq, centroids])
    cap = [np.stack([np.full(len(lp), n + k), np.roll(lp, -1), lp], axis=1) for k, lp in enumerate(loops)]
    closed = np.vstack([t, *cap])
    comp = components(len(allp), np.concatenate([closed[:, :2], closed[:, 1:]]))
    p = allp[closed]
    vol = np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2]))
    _, part = np.unique(comp[closed[:, 0]], return_inverse=True)
    if np.any(np.bincount(part.reshape(-1), weights=vol) <= 0.0):
        return None
    return [np.vstack([uniq[lp], centroids[k]]) for k, lp in enumerate(loops)]


def components(n: int, edges: np.ndarray) -> np.ndarray:
    """Connected-component label (the smallest vertex index in it) of each of n vertices: hook every
    edge's roots to the smaller one, then compress paths, until nothing changes (a few rounds)."""
    lab = np.arange(n)
    while True:
        a, b = lab[edges[:, 0]], lab[edges[:, 1]]
        low = np.minimum(a, b)
        new = lab.copy()
        np.minimum.at(new, a, low)
        np.minimum.at(new, b, low)
        while True:
            jumped = new[new]
            if np.array_equal(jumped, new):
                break
            new = jumped
        if np.array_equal(new, lab):
            return lab
        lab = new

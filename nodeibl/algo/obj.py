"""Wavefront OBJ reader: v / vt / vn / f, every face form, polygons, relative indices, bad-line errors.

Speed comes from doing per line only what must be per line (split, classify, count) and converting
all numbers of one statement kind in a single numpy call. Faces are bucketed by (corner count,
form) so the common all-triangles file becomes one (F, 3, k) integer array. Only when a bulk
conversion fails does the reader walk the lines of that bucket to name the culprit's line number.

Output vertices are the unique (v, vt, vn) corner triples, so unwelded corners (uv seams, hard
edges) keep their own vertex. Missing or zero-length normals are replaced by area-weighted smooth
normals of the positions (so smoothing crosses uv seams); `meta["normals_recomputed"]` counts them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..datatypes import Mesh
from ..errors import InputError
from .mesh import new_mesh, normalize_rows, smooth_normals

#: statements that carry no triangle geometry; read past without complaint
IGNORED = frozenset(
    "o g s usemtl mtllib l p vp cstype deg bmat step curv curv2 surf parm trim hole scrv sp end con mg "
    "bevel c_interp d_interp lod shadow_obj trace_obj ctech stech maplib usemap call csh".split())


class _Where:
    """Formats 'name:line: message' for InputError."""

    def __init__(self, name: str) -> None:
        self.name = name

    def error(self, line: int, message: str) -> InputError:
        return InputError(f"{self.name}:{line}: {message}")


PROGRESS_LINES = 1 << 16  # lines parsed between progress reports (cancellation points)


def _logical_lines(text: str) -> list[tuple[int, str]]:
    """(1-based line number, text) of every line, backslash continuations joined onto the first."""
    raw = text.split("\n")
    if "\\" not in text:
        return list(enumerate(raw, 1))
    out: list[tuple[int, str]] = []
    i = 0
    while i < len(raw):
        start, line = i + 1, raw[i].rstrip("\r")
        while line.endswith("\\") and i + 1 < len(raw):
            i += 1
            line = line[:-1] + " " + raw[i].rstrip("\r")
        out.append((start, line))
        i += 1
    return out


def _floats(rows: list[list[str]], lines: list[int], lo: int, hi: int, what: str, where: _Where) -> np.ndarray:
    """(N, lo) float array from token rows of `lo`..`hi` numbers each (extra ones, e.g. w, dropped)."""
    if not rows:
        return np.zeros((0, lo))
    counts = np.fromiter((len(r) for r in rows), dtype=np.int64, count=len(rows))
    bad = np.nonzero((counts < lo) | (counts > hi))[0]
    if len(bad):
        k = int(bad[0])
        raise where.error(lines[k], f"{what} needs {lo} to {hi} numbers, got {counts[k]}")
    flat = [x for r in rows for x in r[:lo]] if (counts != lo).any() else [x for r in rows for x in r]
    try:
        arr = np.array(flat, dtype=np.float64).reshape(-1, lo)
    except ValueError:
        for k, r in enumerate(rows):
            try:
                [float(x) for x in r[:lo]]
            except ValueError:
                raise where.error(lines[k], f"non-numeric value in {what}: {' '.join(r)!r}") from None
        raise
    bad = np.nonzero(~np.isfinite(arr).all(axis=1))[0]
    if len(bad):
        raise where.error(lines[int(bad[0])], f"{what} has a NaN or infinite value")
    bad = np.nonzero((np.abs(arr) > np.finfo(np.float32).max).any(axis=1))[0]
    if len(bad):  # the mesh is float32: such a value would become infinite
        raise where.error(lines[int(bad[0])], f"{what} has a value beyond the float32 range")
    return arr


def _corner_form(token: str) -> int:
    """0: v, 1: v/vt, 2: v//vn, 3: v/vt/vn (-1: malformed, e.g. '1/2/' or '/1')."""
    if "/" not in token:
        return 0
    p = token.split("/")
    if len(p) == 2:
        return 1 if p[0] and p[1] else -1
    if len(p) == 3 and p[0] and p[2]:
        return 3 if p[1] else 2
    return -1


_FORM_NAMES = ("v", "v/vt", "v//vn", "v/vt/vn")
_SLASHES = (0, 1, 2, 2)
_FORM_FIELDS = ((0,), (0, 1), (0, 2), (0, 1, 2))


def load_obj(path: str | Path, name: str | None = None, progress=None) -> Mesh:
    """Read an OBJ file into a triangle `Mesh` (see the module docstring); InputError on bad input.
    `progress(fraction)` is called every PROGRESS_LINES lines and per face bucket (it may raise to
    cancel)."""
    path = Path(path)
    where = _Where(name or path.name)
    from ..io.paths import input_file_problem

    why = input_file_problem(path)
    if why is not None:  # stat first: a FIFO would block read_text forever
        raise InputError(f"{where.name}: cannot read OBJ file: {why}")
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as e:
        raise InputError(f"{where.name}: cannot read OBJ file: {e.strerror or e}") from None

    vs: list[list[str]] = []
    vts: list[list[str]] = []
    vns: list[list[str]] = []
    v_line: list[int] = []
    vt_line: list[int] = []
    vn_line: list[int] = []
    # faces bucketed by (corner count, form): token lists, line numbers, counts of v/vt/vn so far
    buckets: dict[tuple[int, int], tuple[list[str], list[int], list[tuple[int, int, int]]]] = {}

    logical = _logical_lines(text)
    total = max(len(logical), 1)
    for count, (lineno, line) in enumerate(logical):
        if progress is not None and count % PROGRESS_LINES == PROGRESS_LINES - 1:
            progress(0.7 * count / total)
        if "#" in line:
            line = line[:line.index("#")]
        parts = line.split()
        if not parts:
            continue
        key = parts[0]
        if key == "v":
            vs.append(parts[1:])
            v_line.append(lineno)
        elif key == "f":
            corners = parts[1:]
            if len(corners) < 3:
                raise where.error(lineno, f"face needs at least 3 vertices, got {len(corners)}")
            form = _corner_form(corners[0])
            n = len(corners)
            # every corner has the first one's form iff the slash counts add up (cheaper than parsing)
            if form < 0 or line.count("/") != n * _SLASHES[form] or line.count("//") != (n if form == 2 else 0):
                raise where.error(lineno, f"malformed face {' '.join(corners)!r} (mixed or bad "
                                          f"corner forms; use one of {', '.join(_FORM_NAMES)})")
            b = buckets.setdefault((len(corners), form), ([], [], []))
            b[0].extend(corners)
            b[1].append(lineno)
            b[2].append((len(vs), len(vts), len(vns)))
        elif key == "vt":
            vts.append(parts[1:])
            vt_line.append(lineno)
        elif key == "vn":
            vns.append(parts[1:])
            vn_line.append(lineno)
        elif key in IGNORED:
            continue
        else:
            raise where.error(lineno, f"unknown statement {key!r}")

    v = _floats(vs, v_line, 3, 7, "vertex", where)            # x y z [w] or x y z r g b
    vt = _floats(vts, vt_line, 2, 3, "texture coordinate", where)   # u v [w]
    vn = _floats(vns, vn_line, 3, 3, "normal", where)
    if not buckets:
        raise InputError(f"{where.name}: OBJ file has no faces")

    counts = (len(v), len(vt), len(vn))
    labels = ("vertex", "texture coordinate", "normal")
    plurals = ("vertices", "texture coordinates", "normals")
    tris_all: list[np.ndarray] = []
    for (n, form), (tokens, lines, seen) in buckets.items():
        fields = _FORM_FIELDS[form]
        flat = " ".join(tokens).replace("//", " ").replace("/", " ").split()
        try:
            raw = np.array(flat, dtype=np.int64).reshape(len(lines), n, len(fields))
        except (ValueError, OverflowError):  # OverflowError: an index beyond int64 (23 digits)
            raise _bad_face(tokens, lines, n, where) from None
        full = np.full((len(lines), n, 3), -1, dtype=np.int64)
        seen_arr = np.array(seen, dtype=np.int64)                  # (F, 3): elements defined so far
        for slot, field in enumerate(fields):
            idx = raw[:, :, slot]
            have = seen_arr[:, field][:, None]
            res = np.where(idx < 0, have + idx, idx - 1)           # negative: relative to this line
            bad = (idx == 0) | (res < 0) | (res >= counts[field])
            if bad.any():
                f, c = np.argwhere(bad)[0]
                raise where.error(lines[f], f"face {labels[field]} index {idx[f, c]} out of range "
                                            f"(file has {counts[field]} {plurals[field]})")
            full[:, :, field] = res
        tris_all.append(_triangulate(full, v))
        if progress is not None:
            progress(0.7 + 0.25 * len(tris_all) / len(buckets))
    corners = np.concatenate(tris_all).reshape(-1, 3)               # (3T, 3) corner triples

    # unique (v, vt, vn) triples; packed into one int64 key when it fits (1-D unique is much faster)
    span = np.array(counts, dtype=np.int64) + 1
    if float(span[0]) * float(span[1]) * float(span[2]) < 2.0**62:
        key = ((corners[:, 0] + 1) * span[1] + corners[:, 1] + 1) * span[2] + corners[:, 2] + 1
        _, first, inv = np.unique(key, return_index=True, return_inverse=True)
        uniq = corners[first]
    else:
        uniq, inv = np.unique(corners, axis=0, return_inverse=True)
    inv = inv.reshape(-1, 3)
    tri_v = corners[:, 0].reshape(-1, 3)
    pos = v[uniq[:, 0]]
    uvs = np.where(uniq[:, 1:2] >= 0, vt[np.maximum(uniq[:, 1], 0)], 0.0) if len(vt) else np.zeros((len(uniq), 2))
    nrm = np.where(uniq[:, 2:3] >= 0, vn[np.maximum(uniq[:, 2], 0)], 0.0) if len(vn) else np.zeros((len(uniq), 3))
    length = np.linalg.norm(nrm, axis=1)
    missing = length < 1e-12
    if missing.any():
        smooth = smooth_normals(v, tri_v)
        nrm[missing] = smooth[uniq[missing, 0]]
    nrm = normalize_rows(nrm)
    return new_mesh(pos, nrm, uvs, inv, path.stem, source=str(path),
                    normals_recomputed=int(missing.sum()), obj_vertices=len(v))


def _bad_face(tokens: list[str], lines: list[int], n: int, where: _Where) -> InputError:
    """The error for the first face of a bucket whose indices are not integers."""
    for f, lineno in enumerate(lines):
        for tok in tokens[f * n:(f + 1) * n]:
            for part in tok.split("/"):
                try:
                    value = int(part)
                except ValueError:
                    return where.error(lineno, f"non-integer face index {tok[:40]!r}")
                if abs(value) >= 2**63:
                    return where.error(lineno, f"face index {part[:24]}... is out of range ({len(part)} digits)")
    return where.error(lines[0], "malformed face indices")


def _triangulate(faces: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(F, n, 3) polygon corners -> (T, 3, 3) triangle corners, keeping the polygon's winding.

    Triangles pass through; quads are split along whichever diagonal lies inside (a non-convex
    quad has only one); larger polygons are ear-clipped in the plane of their Newell normal.
    """
    f, n, _ = faces.shape
    if n == 3:
        return faces
    if n == 4:
        p = v[faces[:, :, 0]]
        normal = _newell(p)
        # diagonal 0-2 is inside iff corners 1 and 3 lie on opposite sides of it (and 0,2 of 1-3)
        s1 = np.einsum("ij,ij->i", np.cross(p[:, 2] - p[:, 0], p[:, 1] - p[:, 0]), normal)
        s3 = np.einsum("ij,ij->i", np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 0]), normal)
        use02 = (s1 * s3) <= 0
        a = np.where(use02[:, None], faces[:, [0, 1, 2]].reshape(f, -1), faces[:, [1, 2, 3]].reshape(f, -1))
        b = np.where(use02[:, None], faces[:, [0, 2, 3]].reshape(f, -1), faces[:, [1, 3, 0]].reshape(f, -1))
        return np.concatenate([a, b]).reshape(-1, 3, 3)
    out = []
    for face in faces:
        for tri in ear_clip(v[face[:, 0]]):
            out.append(face[list(tri)])
    return np.array(out, dtype=np.int64).reshape(-1, 3, 3)


def _newell(p: np.ndarray) -> np.ndarray:
    """Newell's polygon normal (..., 3) of corners (..., n, 3): robust for non-planar polygons."""
    q = np.roll(p, -1, axis=-2)
    return np.stack([((p[..., 1] - q[..., 1]) * (p[..., 2] + q[..., 2])).sum(-1),
                     ((p[..., 2] - q[..., 2]) * (p[..., 0] + q[..., 0])).sum(-1),
                     ((p[..., 0] - q[..., 0]) * (p[..., 1] + q[..., 1])).sum(-1)], -1)


def ear_clip(points: np.ndarray) -> list[tuple[int, int, int]]:
    """Triangulate a simple polygon (n, 3) in the plane of its Newell normal, keeping its winding.

    mapbox-earcut (C++, z-order hashed ear clipping: an 8000-gon in milliseconds where the former
    pure-Python O(n²) clipper took a minute). Falls back to a fan when it finds no triangulation
    (self-intersecting or degenerate input)."""
    import mapbox_earcut

    n = len(points)
    fan = [(0, i, i + 1) for i in range(1, n - 1)]
    normal = _newell(points)
    length = np.linalg.norm(normal)
    if not length > 1e-30:
        return fan
    normal = normal / length
    t = points[1] - points[0]
    t = t - normal * (t @ normal)
    if np.linalg.norm(t) < 1e-30:
        t = np.cross(normal, [1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.cross(normal, [0.0, 1.0, 0.0])
    t = t / np.linalg.norm(t)
    b = np.cross(normal, t)
    xy = np.ascontiguousarray(np.stack([points @ t, points @ b], -1), dtype=np.float64)  # CCW here
    idx = mapbox_earcut.triangulate_float64(xy, np.array([n], dtype=np.uint32)).reshape(-1, 3)
    if len(idx) != n - 2:
        return fan
    a, c, d = xy[idx[:, 0]], xy[idx[:, 1]], xy[idx[:, 2]]
    flip = ((c[:, 0] - a[:, 0]) * (d[:, 1] - a[:, 1]) - (c[:, 1] - a[:, 1]) * (d[:, 0] - a[:, 0])) < 0
    idx[flip] = idx[flip][:, [0, 2, 1]]  # the polygon's winding (CCW in this frame) for every triangle
    return [tuple(int(i) for i in tri) for tri in idx]

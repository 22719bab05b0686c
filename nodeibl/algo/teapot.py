"""Newell's teapot (1975), tessellated from its 32 bicubic Bezier patches.

The patch data is Martin Newell's public-domain set (306 control points, 1-based, Z up), typed in
below. Two well-known transcription slips in circulating copies of the bottom ring (points 298/299
and 305/306 swapped, which folds the flat base) are corrected so every row runs the same way round.
The teapot is returned in Newell's units, converted to +Y up: it stands on y = 0, the lid knob
reaches y = 3.15, the spout points to +X and the handle to -X.

Normals are the analytic cross product of the patch derivatives. At the lid knob and the base
centre a whole patch edge collapses to a point and that cross product vanishes; there the
derivatives are taken slightly inside the patch and, after welding, the normals of all vertices at
one position are averaged, which makes the pole normals exactly vertical and the patch seams smooth.
"""

from __future__ import annotations

import numpy as np

from ..datatypes import Mesh
from .mesh import drop_degenerate, new_mesh, normalize_rows, position_keys, weld_normals

_POINTS = """
1.4 0.0 2.4  1.4 -0.784 2.4  0.784 -1.4 2.4  0.0 -1.4 2.4
1.3375 0.0 2.53125  1.3375 -0.749 2.53125  0.749 -1.3375 2.53125  0.0 -1.3375 2.53125
1.4375 0.0 2.53125  1.4375 -0.805 2.53125  0.805 -1.4375 2.53125  0.0 -1.4375 2.53125
1.5 0.0 2.4  1.5 -0.84 2.4  0.84 -1.5 2.4  0.0 -1.5 2.4
-0.784 -1.4 2.4  -1.4 -0.784 2.4  -1.4 0.0 2.4
-0.749 -1.3375 2.53125  -1.3375 -0.749 2.53125  -1.3375 0.0 2.53125
-0.805 -1.4375 2.53125  -1.4375 -0.805 2.53125  -1.4375 0.0 2.53125
-0.84 -1.5 2.4  -1.5 -0.84 2.4  -1.5 0.0 2.4
-1.4 0.784 2.4  -0.784 1.4 2.4  0.0 1.4 2.4
-1.3375 0.749 2.53125  -0.749 1.3375 2.53125  0.0 1.3375 2.53125
-1.4375 0.805 2.53125  -0.805 1.4375 2.53125  0.0 1.4375 2.53125
-1.5 0.84 2.4  -0.84 1.5 2.4  0.0 1.5 2.4
0.784 1.4 2.4  1.4 0.784 2.4
0.749 1.3375 2.53125  1.3375 0.749 2.53125
0.805 1.4375 2.53125  1.4375 0.805 2.53125
0.84 1.5 2.4  1.5 0.84 2.4
1.75 0.0 1.875  1.75 -0.98 1.875  0.98 -1.75 1.875  0.0 -1.75 1.875
2.0 0.0 1.35  2.0 -1.12 1.35  1.12 -2.0 1.35  0.0 -2.0 1.35
2.0 0.0 0.9  2.0 -1.12 0.9  1.12 -2.0 0.9  0.0 -2.0 0.9
-0.98 -1.75 1.875  -1.75 -0.98 1.875  -1.75 0.0 1.875
-1.12 -2.0 1.35  -2.0 -1.12 1.35  -2.0 0.0 1.35
-1.12 -2.0 0.9  -2.0 -1.12 0.9  -2.0 0.0 0.9
-1.75 0.98 1.875  -0.98 1.75 1.875  0.0 1.75 1.875
-2.0 1.12 1.35  -1.12 2.0 1.35  0.0 2.0 1.35
-2.0 1.12 0.9  -1.12 2.0 0.9  0.0 2.0 0.9
0.98 1.75 1.875  1.75 0.98 1.875
1.12 2.0 1.35  2.0 1.12 1.35
1.12 2.0 0.9  2.0 1.12 0.9
2.0 0.0 0.45  2.0 -1.12 0.45  1.12 -2.0 0.45  0.0 -2.0 0.45
1.5 0.0 0.225  1.5 -0.84 0.225  0.84 -1.5 0.225  0.0 -1.5 0.225
1.5 0.0 0.15  1.5 -0.84 0.15  0.84 -1.5 0.15  0.0 -1.5 0.15
-1.12 -2.0 0.45  -2.0 -1.12 0.45  -2.0 0.0 0.45
-0.84 -1.5 0.225  -1.5 -0.84 0.225  -1.5 0.0 0.225
-0.84 -1.5 0.15  -1.5 -0.84 0.15  -1.5 0.0 0.15
-2.0 1.12 0.45  -1.12 2.0 0.45  0.0 2.0 0.45
-1.5 0.84 0.225  -0.84 1.5 0.225  0.0 1.5 0.225
-1.5 0.84 0.15  -0.84 1.5 0.15  0.0 1.5 0.15
1.12 2.0 0.45  2.0 1.12 0.45
0.84 1.5 0.225  1.5 0.84 0.225
0.84 1.5 0.15  1.5 0.84 0.15
-1.6 0.0 2.025  -1.6 -0.3 2.025  -1.5 -0.3 2.25  -1.5 0.0 2.25
-2.3 0.0 2.025  -2.3 -0.3 2.025  -2.5 -0.3 2.25  -2.5 0.0 2.25
-2.7 0.0 2.025  -2.7 -0.3 2.025  -3.0 -0.3 2.25  -3.0 0.0 2.25
-2.7 0.0 1.8  -2.7 -0.3 1.8  -3.0 -0.3 1.8  -3.0 0.0 1.8
-1.5 0.3 2.25  -1.6 0.3 2.025
-2.5 0.3 2.25  -2.3 0.3 2.025
-3.0 0.3 2.25  -2.7 0.3 2.025
-3.0 0.3 1.8  -2.7 0.3 1.8
-2.7 0.0 1.575  -2.7 -0.3 1.575  -3.0 -0.3 1.35  -3.0 0.0 1.35
-2.5 0.0 1.125  -2.5 -0.3 1.125  -2.65 -0.3 0.9375  -2.65 0.0 0.9375
-2.0 -0.3 0.9  -1.9 -0.3 0.6  -1.9 0.0 0.6
-3.0 0.3 1.35  -2.7 0.3 1.575
-2.65 0.3 0.9375  -2.5 0.3 1.125
-1.9 0.3 0.6  -2.0 0.3 0.9
1.7 0.0 1.425  1.7 -0.66 1.425  1.7 -0.66 0.6  1.7 0.0 0.6
2.6 0.0 1.425  2.6 -0.66 1.425  3.1 -0.66 0.825  3.1 0.0 0.825
2.3 0.0 2.1  2.3 -0.25 2.1  2.4 -0.25 2.025  2.4 0.0 2.025
2.7 0.0 2.4  2.7 -0.25 2.4  3.3 -0.25 2.4  3.3 0.0 2.4
1.7 0.66 0.6  1.7 0.66 1.425
3.1 0.66 0.825  2.6 0.66 1.425
2.4 0.25 2.025  2.3 0.25 2.1
3.3 0.25 2.4  2.7 0.25 2.4
2.8 0.0 2.475  2.8 -0.25 2.475  3.525 -0.25 2.49375  3.525 0.0 2.49375
2.9 0.0 2.475  2.9 -0.15 2.475  3.45 -0.15 2.5125  3.45 0.0 2.5125
2.8 0.0 2.4  2.8 -0.15 2.4  3.2 -0.15 2.4  3.2 0.0 2.4
3.525 0.25 2.49375  2.8 0.25 2.475
3.45 0.15 2.5125  2.9 0.15 2.475
3.2 0.15 2.4  2.8 0.15 2.4
0.0 0.0 3.15  0.0 -0.002 3.15  0.002 0.0 3.15
0.8 0.0 3.15  0.8 -0.45 3.15  0.45 -0.8 3.15  0.0 -0.8 3.15
0.0 0.0 2.85
0.2 0.0 2.7  0.2 -0.112 2.7  0.112 -0.2 2.7  0.0 -0.2 2.7
-0.002 0.0 3.15  -0.45 -0.8 3.15  -0.8 -0.45 3.15  -0.8 0.0 3.15
-0.112 -0.2 2.7  -0.2 -0.112 2.7  -0.2 0.0 2.7
0.0 0.002 3.15  -0.8 0.45 3.15  -0.45 0.8 3.15  0.0 0.8 3.15
-0.2 0.112 2.7  -0.112 0.2 2.7  0.0 0.2 2.7
0.45 0.8 3.15  0.8 0.45 3.15
0.112 0.2 2.7  0.2 0.112 2.7
0.4 0.0 2.55  0.4 -0.224 2.55  0.224 -0.4 2.55  0.0 -0.4 2.55
1.3 0.0 2.55  1.3 -0.728 2.55  0.728 -1.3 2.55  0.0 -1.3 2.55
1.3 0.0 2.4  1.3 -0.728 2.4  0.728 -1.3 2.4  0.0 -1.3 2.4
-0.224 -0.4 2.55  -0.4 -0.224 2.55  -0.4 0.0 2.55
-0.728 -1.3 2.55  -1.3 -0.728 2.55  -1.3 0.0 2.55
-0.728 -1.3 2.4  -1.3 -0.728 2.4  -1.3 0.0 2.4
-0.4 0.224 2.55  -0.224 0.4 2.55  0.0 0.4 2.55
-1.3 0.728 2.55  -0.728 1.3 2.55  0.0 1.3 2.55
-1.3 0.728 2.4  -0.728 1.3 2.4  0.0 1.3 2.4
0.224 0.4 2.55  0.4 0.224 2.55
0.728 1.3 2.55  1.3 0.728 2.55
0.728 1.3 2.4  1.3 0.728 2.4
0.0 0.0 0.0
1.5 0.0 0.15  1.5 0.84 0.15  0.84 1.5 0.15  0.0 1.5 0.15
1.5 0.0 0.075  1.5 0.84 0.075  0.84 1.5 0.075  0.0 1.5 0.075
1.425 0.0 0.0  1.425 0.798 0.0  0.798 1.425 0.0  0.0 1.425 0.0
-0.84 1.5 0.15  -1.5 0.84 0.15  -1.5 0.0 0.15
-0.84 1.5 0.075  -1.5 0.84 0.075  -1.5 0.0 0.075
-0.798 1.425 0.0  -1.425 0.798 0.0  -1.425 0.0 0.0
-1.5 -0.84 0.15  -0.84 -1.5 0.15  0.0 -1.5 0.15
-1.5 -0.84 0.075  -0.84 -1.5 0.075  0.0 -1.5 0.075
-1.425 -0.798 0.0  -0.798 -1.425 0.0  0.0 -1.425 0.0
0.84 -1.5 0.15  1.5 -0.84 0.15
0.84 -1.5 0.075  1.5 -0.84 0.075
0.798 -1.425 0.0  1.425 -0.798 0.0
"""

_PATCHES = """
1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16
4 17 18 19 8 20 21 22 12 23 24 25 16 26 27 28
19 29 30 31 22 32 33 34 25 35 36 37 28 38 39 40
31 41 42 1 34 43 44 5 37 45 46 9 40 47 48 13
13 14 15 16 49 50 51 52 53 54 55 56 57 58 59 60
16 26 27 28 52 61 62 63 56 64 65 66 60 67 68 69
28 38 39 40 63 70 71 72 66 73 74 75 69 76 77 78
40 47 48 13 72 79 80 49 75 81 82 53 78 83 84 57
57 58 59 60 85 86 87 88 89 90 91 92 93 94 95 96
60 67 68 69 88 97 98 99 92 100 101 102 96 103 104 105
69 76 77 78 99 106 107 108 102 109 110 111 105 112 113 114
78 83 84 57 108 115 116 85 111 117 118 89 114 119 120 93
121 122 123 124 125 126 127 128 129 130 131 132 133 134 135 136
124 137 138 121 128 139 140 125 132 141 142 129 136 143 144 133
133 134 135 136 145 146 147 148 149 150 151 152 69 153 154 155
136 143 144 133 148 156 157 145 152 158 159 149 155 160 161 69
162 163 164 165 166 167 168 169 170 171 172 173 174 175 176 177
165 178 179 162 169 180 181 166 173 182 183 170 177 184 185 174
174 175 176 177 186 187 188 189 190 191 192 193 194 195 196 197
177 184 185 174 189 198 199 186 193 200 201 190 197 202 203 194
204 204 204 204 207 208 209 210 211 211 211 211 212 213 214 215
204 204 204 204 210 217 218 219 211 211 211 211 215 220 221 222
204 204 204 204 219 224 225 226 211 211 211 211 222 227 228 229
204 204 204 204 226 230 231 207 211 211 211 211 229 232 233 212
212 213 214 215 234 235 236 237 238 239 240 241 242 243 244 245
215 220 221 222 237 246 247 248 241 249 250 251 245 252 253 254
222 227 228 229 248 255 256 257 251 258 259 260 254 261 262 263
229 232 233 212 257 264 265 234 260 266 267 238 263 268 269 242
270 270 270 270 279 280 281 282 275 276 277 278 271 272 273 274
270 270 270 270 282 289 290 291 278 286 287 288 274 283 284 285
270 270 270 270 291 298 299 300 288 295 296 297 285 292 293 294
270 270 270 270 300 305 306 279 297 303 304 275 294 301 302 271
"""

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


def control_points() -> np.ndarray:
    """(32, 4, 4, 3) control points [patch, row, column], converted from Z up to +Y up."""
    pts = np.array(_POINTS.split(), dtype=np.float64).reshape(-1, 3)
    idx = np.array(_PATCHES.split(), dtype=np.int64).reshape(32, 4, 4) - 1
    zup = pts[idx]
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
    p = np.einsum("ai,bj,pijk->pabk", bt, bs, cp)
    dt = np.einsum("ai,bj,pijk->pabk", dbt, bs, cp)
    ds = np.einsum("ai,bj,pijk->pabk", bt, dbs, cp)
    return p, np.cross(ds, dt)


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
    _, first, inv = np.unique(vkey, axis=0, return_index=True, return_inverse=True)
    inv = inv.reshape(-1)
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

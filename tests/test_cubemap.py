"""Cube-map math: GL face convention, solid angles, samplers (numpy vs the GPU's samplerCube), filters."""

from __future__ import annotations

import numpy as np
import pytest

from nodeibl.algo import cubemap as cm
from nodeibl.algo import latlong_to_cube


def _random_dirs(rng: np.random.Generator, k: int) -> np.ndarray:
    d = rng.normal(size=(k, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _near_edges_and_corners(rng: np.random.Generator, k: int) -> np.ndarray:
    """Directions within a fraction of a texel of cube edges and corners (where seams matter)."""
    out = []
    signs = rng.choice([-1.0, 1.0], size=(k, 3))
    corners = signs * (1 + rng.uniform(-0.02, 0.02, size=(k, 3)))
    out.append(corners)
    edges = signs * np.abs(rng.uniform(-1, 1, size=(k, 3)))
    axis = rng.integers(0, 3, size=k)
    edges[np.arange(k), axis] = rng.uniform(-1, 1, size=k)  # free coordinate along the edge
    other = (axis + 1) % 3
    edges[np.arange(k), other] = signs[np.arange(k), other] * (1 + rng.uniform(-0.03, 0.03, size=k))
    edges[np.arange(k), (axis + 2) % 3] = signs[np.arange(k), (axis + 2) % 3]
    out.append(edges)
    d = np.concatenate(out)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


# ------------------------------------------------------------------------------ face convention


def test_face_table_matches_gl_spec() -> None:
    # OpenGL 4.6 table 8.19 written out point by point: (direction, face, sc, tc)
    cases = [
        ((1, 0.2, 0.3), 0, -0.3, -0.2),
        ((-1, 0.2, 0.3), 1, 0.3, -0.2),
        ((0.2, 1, 0.3), 2, 0.2, 0.3),
        ((0.2, -1, 0.3), 3, 0.2, -0.3),
        ((0.2, 0.3, 1), 4, 0.2, -0.3),
        ((0.2, 0.3, -1), 5, -0.2, -0.3),
    ]
    for d, face, sc, tc in cases:
        f, s, t = cm.direction_to_face_st(np.array(d, float))
        assert int(f) == face
        assert s == pytest.approx((sc + 1) / 2)
        assert t == pytest.approx((tc + 1) / 2)


def test_face_directions_are_texel_centres() -> None:
    n = 5
    d = cm.face_directions(n)
    assert d.shape == (6, n, n, 3)
    assert np.allclose(np.linalg.norm(d, axis=-1), 1)
    f, s, t = cm.direction_to_face_st(d)
    centres = (np.arange(n) + 0.5) / n
    assert np.array_equal(f, np.broadcast_to(np.arange(6)[:, None, None], (6, n, n)))
    assert np.allclose(s, centres[None, None, :])  # col <-> s
    assert np.allclose(t, centres[None, :, None])  # row <-> t
    # row 0 of +X looks up (t near 0 is -ry), col 0 of +X looks toward +Z (sc = -rz)
    assert d[0, 0, n // 2, 1] > 0.5 and d[0, n // 2, 0, 2] > 0.5


def test_texel_solid_angles_exact() -> None:
    for n in (1, 3, 16, 64):
        w = cm.texel_solid_angles(n)
        assert w.shape == (6, n, n)
        assert w.sum() == pytest.approx(4 * np.pi, rel=1e-12)
    # one texel against a fine numerical integration of dA / (1 + x^2 + y^2)^(3/2)
    n = 4
    w = cm.texel_solid_angles(n)
    k = 2000
    x = -1 + (np.arange(k) + 0.5) * (0.5 / k)  # texel col 0 spans [-1, -0.5]
    y = -0.5 + (np.arange(k) + 0.5) * (0.5 / k)  # row 1 spans [-0.5, 0]
    xx, yy = np.meshgrid(x, y)
    numeric = np.sum((1 + xx**2 + yy**2) ** -1.5) * (0.5 / k) ** 2
    assert w[2, 1, 0] == pytest.approx(numeric, rel=1e-6)
    assert w[0, 0, 0] < w[0, 1, 1]  # corners subtend less than centres


def test_latlong_convention_and_solid_angles() -> None:
    d = cm.latlong_directions(8, 4)
    assert d.shape == (4, 8, 3)
    assert d[0, 4, 1] > 0.9 * np.cos(np.pi / 8)  # top row looks up
    centre = cm.latlong_directions(4, 2)[0, 2] + cm.latlong_directions(4, 2)[1, 2]
    assert centre[2] < -0.9  # image centre is -Z
    u, v = cm.direction_to_latlong_uv(np.array([[1.0, 0, 0], [0, 0, -1], [0, 0, 1], [0, 1, 0]]))
    assert np.allclose(u[:2], [0.75, 0.5]) and u[2] in (0.0, 1.0)  # +X right of centre, +Z at the seam
    assert np.allclose(v, [0.5, 0.5, 0.5, 0.0])
    uu, vv = cm.direction_to_latlong_uv(cm.latlong_directions(16, 8))
    assert np.allclose(uu, (np.arange(16) + 0.5) / 16) and np.allclose(vv.T, (np.arange(8) + 0.5) / 8)
    w = cm.latlong_solid_angles(64, 32)
    assert w.sum() == pytest.approx(4 * np.pi, rel=1e-12)
    assert w[16, 0] > w[0, 0] * 10  # equator rows subtend far more than pole rows


# --------------------------------------------------------------------------------------- samplers


def test_sample_cube_reads_texel_centres_exactly() -> None:
    rng = np.random.default_rng(0)
    faces = rng.random((6, 7, 7, 3)).astype(np.float32)
    d = cm.face_directions(7)
    assert np.array_equal(cm.sample_cube(faces, d, "nearest"), faces)
    assert np.allclose(cm.sample_cube(faces, d, "bilinear"), faces, atol=1e-6)


def test_bilinear_is_seamless_and_reproduces_linear_fields() -> None:
    # a field linear in the direction is reproduced by bilinear filtering up to the curvature of the
    # face parametrisation; across seams there is no jump between the two sides
    n = 32
    g = np.array([0.3, -0.5, 0.2])
    faces = (1 + cm.face_directions(n) @ g)[..., None].astype(np.float32)
    rng = np.random.default_rng(2)
    d = _near_edges_and_corners(rng, 400)
    got = cm.sample_cube(faces, d)[:, 0]
    assert np.abs(got - (1 + d @ g)).max() < 0.02
    # continuity: two directions a hair apart on either side of an edge sample nearly the same value
    eps = 1e-6
    a = np.array([[1.0, 0.3, 1 - eps], [1.0, 0.3, 1 + eps]])
    va = cm.sample_cube(faces, a / np.linalg.norm(a, axis=1, keepdims=True))[:, 0]
    assert abs(va[0] - va[1]) < 1e-4


def test_nearest_reads_the_containing_texel() -> None:
    n = 4
    faces = np.arange(6 * n * n, dtype=np.float32).reshape(6, n, n, 1)
    d = np.array([[0.9, 0.2, -0.7]])  # +X: s = (0.7/0.9 + 1)/2 -> col 3, t = (-0.2/0.9 + 1)/2 -> row 1
    assert cm.sample_cube(faces, d, "nearest")[0, 0] == faces[0, 1, 3, 0]


def test_pad_faces_borders_come_from_neighbours() -> None:
    n = 6
    rng = np.random.default_rng(3)
    faces = rng.random((6, n, n, 1)).astype(np.float32)
    p = cm.pad_faces(faces)
    assert np.array_equal(p[:, 1:-1, 1:-1], faces)
    # the border texel just beyond +X's s=1 edge lies on -Z (sc = -rz: s=1 means z=-1)
    tc = (np.arange(n) + 0.5) * (2.0 / n) - 1
    dirs = cm.face_point(0, np.full(n, 1 + 0.2 / n), tc)  # a hair past s = 1
    assert np.array_equal(p[0, 1:-1, -1, 0], cm.sample_cube(faces, dirs, "nearest")[:, 0])
    # corner: the mean of the three texels meeting at the cube corner
    assert p[0, 0, 0, 0] == pytest.approx((p[0, 1, 0, 0] + p[0, 0, 1, 0] + p[0, 1, 1, 0]) / 3)


def test_sample_latlong_wraps_in_u() -> None:
    img = np.zeros((4, 8, 1), np.float32)
    img[:, 0] = 1.0
    img[:, 7] = 3.0
    d = np.array([[np.sin(1e-9), 0.0, 1.0]])  # +Z: on the u seam, half way between col 7 and col 0
    assert cm.sample_latlong(img, d)[0, 0] == pytest.approx(2.0, abs=1e-5)
    dirs = cm.latlong_directions(8, 4)
    assert np.allclose(cm.sample_latlong(img, dirs), img, atol=1e-6)


def test_sample_cube_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="filter"):
        cm.sample_cube(np.zeros((6, 2, 2, 1)), np.array([[1.0, 0, 0]]), "cubic")
    with pytest.raises(ValueError, match=r"\(6, N, N, C\)"):
        cm.sample_cube(np.zeros((5, 2, 2, 1)), np.array([[1.0, 0, 0]]))


# ---------------------------------------------------------------------------- GPU samplerCube


def _gl_sample(faces: np.ndarray, dirs: np.ndarray, linear: bool) -> np.ndarray:
    import moderngl

    from nodeibl.gl import compute_shader, gl_context

    ctx = gl_context()
    n = faces.shape[1]
    tex = ctx.texture_cube((n, n), 4, np.ascontiguousarray(faces, np.float32).tobytes(), dtype="f4")
    f = moderngl.LINEAR if linear else moderngl.NEAREST
    tex.filter = (f, f)
    ctx.enable_direct(0x884F)  # GL_TEXTURE_CUBE_MAP_SEAMLESS
    prog = compute_shader("cube_sample.comp")
    d4 = np.concatenate([dirs, np.zeros((len(dirs), 1))], axis=1).astype(np.float32)
    dbuf = ctx.buffer(d4.tobytes())
    obuf = ctx.buffer(reserve=len(dirs) * 16)
    try:
        dbuf.bind_to_storage_buffer(0)
        obuf.bind_to_storage_buffer(1)
        tex.use(0)
        prog["cube"] = 0
        prog["count"] = len(dirs)
        prog.run(group_x=(len(dirs) + 63) // 64)
        ctx.finish()
        return np.frombuffer(obuf.read(), np.float32).reshape(-1, 4)
    finally:
        for o in (tex, dbuf, obuf):
            o.release()


@pytest.mark.parametrize("n", [4, 8, 17])
def test_numpy_sampler_matches_gl_samplercube(n: int) -> None:
    rng = np.random.default_rng(n)
    faces = rng.random((6, n, n, 4)).astype(np.float32)
    dirs = np.concatenate([_random_dirs(rng, 3000), _near_edges_and_corners(rng, 1000)])
    # face ties are implementation-defined in GL: keep directions off exact ties
    a = np.sort(np.abs(dirs), axis=1)
    dirs = dirs[a[:, 2] - a[:, 1] > 1e-5]
    gl_near = _gl_sample(faces, dirs, linear=False)
    np_near = cm.sample_cube(faces, dirs, "nearest")
    assert np.mean(np.all(gl_near == np_near, axis=1)) > 0.999  # texel-boundary float rounding only
    gl_lin = _gl_sample(faces, dirs, linear=True)
    np_lin = cm.sample_cube(faces, dirs, "bilinear")
    err = np.abs(gl_lin - np_lin).max(axis=1)
    assert err.max() < 2e-3  # GL's sub-texel weight precision; texel values are O(1)
    assert np.median(err) < 1e-5


# ------------------------------------------------------------------------------------ conversions


def _smooth_latlong(w: int, h: int) -> np.ndarray:
    d = cm.latlong_directions(w, h)
    v = 2 + np.sin(2 * d[..., 0]) * np.cos(d[..., 1]) + 0.5 * d[..., 2]
    return np.stack([v, 0.5 * v + 0.2, v**2 / 4], axis=-1).astype(np.float32)


def test_latlong_cube_round_trip_smooth_within_half_percent() -> None:
    img = _smooth_latlong(256, 128)
    back = cm.cube_to_latlong(cm.latlong_to_cube(img, 64), 256)
    assert back.shape == img.shape
    assert np.max(np.abs(back - img) / img) < 0.005


def test_latlong_to_cube_matches_field() -> None:
    img = _smooth_latlong(512, 256)
    faces = cm.latlong_to_cube(img, 32)
    d = cm.face_directions(32)
    v = 2 + np.sin(2 * d[..., 0]) * np.cos(d[..., 1]) + 0.5 * d[..., 2]
    assert np.max(np.abs(faces[..., 0] - v) / v) < 0.002


def _latlong_to_cube_reference(img: np.ndarray, n: int) -> np.ndarray:
    """Bilinear lat-long -> cube in float64, texel by texel from the written conventions (independent
    of the symmetric plan): direction, u = (1 + atan2(x, -z)/pi)/2, v = acos(y)/pi, pixel centres at
    (i + 1/2)/W, u wraps, rows clamp at the poles."""
    h, w, _ = img.shape
    c = (np.arange(n) + 0.5) * (2.0 / n) - 1
    tc, sc = np.meshgrid(c, c, indexing="ij")
    out = np.empty((6, n, n, img.shape[2]))
    src = img.astype(np.float64)
    for f in range(6):
        p = cm.face_point(f, sc, tc)
        p /= np.linalg.norm(p, axis=-1, keepdims=True)
        x = (0.5 + np.arctan2(p[..., 0], -p[..., 2]) / (2 * np.pi)) * w - 0.5
        y = np.arccos(np.clip(p[..., 1], -1, 1)) / np.pi * h - 0.5
        x0, y0 = np.floor(x), np.floor(y)
        fx, fy = (x - x0)[..., None], (y - y0)[..., None]
        xa, xb = x0.astype(int) % w, (x0.astype(int) + 1) % w
        ya, yb = np.clip(y0.astype(int), 0, h - 1), np.clip(y0.astype(int) + 1, 0, h - 1)
        top = src[ya, xa] * (1 - fx) + src[ya, xb] * fx
        bot = src[yb, xa] * (1 - fx) + src[yb, xb] * fx
        out[f] = top * (1 - fy) + bot * fy
    return out


@pytest.mark.parametrize("w, h, n, ch", [(256, 128, 64, 3), (64, 32, 7, 1), (100, 50, 13, 4), (30, 15, 9, 2),
                                         (130, 65, 31, 3), (6, 3, 5, 1), (4, 2, 3, 1), (2, 1, 4, 1), (8, 4, 1, 3)])
def test_latlong_to_cube_bilinear_matches_reference(w: int, h: int, n: int, ch: int) -> None:
    # odd n puts texels exactly on the poles and on the u seam (+Z's middle column); widths that are
    # not multiples of 4, and 1- or 2-row images, leave the symmetric plan's fast paths
    rng = np.random.default_rng(w * n + ch)
    img = rng.random((h, w, ch)).astype(np.float32)
    got = cm.latlong_to_cube(img, n, "bilinear")
    assert got.shape == (6, n, n, ch) and got.dtype == np.float32
    ref = _latlong_to_cube_reference(img, n)
    d = cm.face_directions(n)
    pole = (d[..., 0] == 0) & (d[..., 2] == 0)  # exactly on a pole u is undefined: compared below
    assert np.abs(got - ref)[~pole].max() < 3e-5  # float32 coordinates only; texel values are O(1)
    # and the generic sampler (float32 directions, the same u at the poles) agrees texel by texel
    assert np.abs(got - cm.sample_latlong(img, cm.face_directions(n, np.float32))).max() < 2e-4


def test_latlong_to_cube_plan_is_a_pure_function_of_sizes(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(5)
    a = rng.random((64, 128, 3)).astype(np.float32)
    b = rng.random((64, 128, 1)).astype(np.float32)
    first = cm.latlong_to_cube(a, 24)
    cm.latlong_to_cube(b, 24)  # same plan, other content and channel count
    assert np.array_equal(cm.latlong_to_cube(a, 24), first)
    cm.clear_caches()
    assert np.array_equal(cm.latlong_to_cube(a, 24), first)
    # many small row blocks on the thread pool give exactly the single-block result
    monkeypatch.setattr(latlong_to_cube, "_TEXELS_PER_TASK", 24 * 3)
    assert np.array_equal(cm.latlong_to_cube(a, 24), first)


def _smooth_part(d: np.ndarray) -> np.ndarray:
    return 1 + 0.5 * d[..., 0] + 0.3 * d[..., 1] ** 2


def _true_box_average(size: int, k: int = 6) -> np.ndarray:
    """Box average of `_smooth_part` over each cube texel: k x k sub-samples weighted by the solid
    angle Jacobian (1 + sc^2 + tc^2)^-3/2 (independent of the splatting code; exact for a smooth map)."""
    sub = (np.arange(k) + 0.5) / k
    e = (np.arange(size)[:, None] + sub[None, :]).ravel() * (2.0 / size) - 1
    tc, sc = np.meshgrid(e, e, indexing="ij")
    jac = (1 + sc * sc + tc * tc) ** -1.5
    out = np.empty((6, size, size))
    for f in range(6):
        p = cm.face_point(f, sc, tc)
        p /= np.linalg.norm(p, axis=-1, keepdims=True)
        num = (_smooth_part(p) * jac).reshape(size, k, size, k).sum(axis=(1, 3))
        out[f] = num / jac.reshape(size, k, size, k).sum(axis=(1, 3))
    return out


def test_area_filter_does_not_alias() -> None:
    # a smooth map plus a one-pixel checker and a near-Nyquist ripple: both average to ~0 over any
    # texel, so the true box average of the whole map is that of the smooth part
    h, w, size = 1024, 2048, 32
    row = np.arange(h)[:, None]
    col = np.arange(w)[None, :]
    checker = ((row + col) % 2) * 2.0 - 1.0
    ripple = np.cos(np.pi * 0.93 * col + 0.3) * np.cos(np.pi * 0.87 * row)
    img = (_smooth_part(cm.latlong_directions(w, h)) + 0.6 * checker + 0.4 * ripple)[..., None]
    img = img.astype(np.float32)
    truth = _true_box_average(size)
    area = cm.latlong_to_cube(img, size, "area")[..., 0]
    auto = cm.latlong_to_cube(img, size, "auto")[..., 0]
    bil = cm.latlong_to_cube(img, size, "bilinear")[..., 0]
    rms = lambda e: float(np.sqrt(np.mean(e**2)))  # noqa: E731
    assert np.array_equal(auto, area)
    assert np.abs(area - truth).max() < 0.04  # high frequencies of amplitude up to 1.0 removed
    assert rms(area - truth) < 0.01
    assert rms(bil - truth) > 10 * rms(area - truth)  # plain bilinear aliases them
    # energy: sum L dw over the cube equals the map's
    wc = cm.texel_solid_angles(size)
    wl = cm.latlong_solid_angles(w, h)
    assert np.sum(area * wc) == pytest.approx(np.sum(img[..., 0] * wl), rel=2e-3)


def test_cube_to_latlong_area_and_resample_cube() -> None:
    n = 64
    faces = (1 + cm.face_directions(n) @ np.array([0.2, 0.4, -0.1]))[..., None].astype(np.float32)
    ll = cm.cube_to_latlong(faces, 32, "area")  # minifies 64-texel faces into a 32x16 map
    d = cm.latlong_directions(32, 16)
    assert np.abs(ll[..., 0] - (1 + d @ np.array([0.2, 0.4, -0.1]))).max() < 0.03
    small = cm.resample_cube(faces, 16, "area")  # exact 4x4 solid-angle-weighted reduction
    wts = cm.texel_solid_angles(n)
    num = (faces[..., 0] * wts)[0, :4, :4].sum() / wts[0, :4, :4].sum()
    assert small[0, 0, 0, 0] == pytest.approx(num, rel=1e-6)
    assert np.sum(small[..., 0] * cm.texel_solid_angles(16)) == pytest.approx(np.sum(faces[..., 0] * wts),
                                                                               rel=1e-6)
    up = cm.resample_cube(faces, 96, "bilinear")
    dd = cm.face_directions(96)
    assert np.abs(up[..., 0] - (1 + dd @ np.array([0.2, 0.4, -0.1]))).max() < 0.01

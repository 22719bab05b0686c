"""The lat-long pyramid and the banded exact area splat (nodeibl.algo.pyramid), CI-small sizes."""

from __future__ import annotations

import numpy as np
import OpenImageIO as oiio
import pytest

from nodeibl.algo import cubemap as cm
from nodeibl.algo import pyramid as pm
from tests.conftest import LATLONG_PROBES, PROBES


def _probe(name: str, width: int | None = None, noise: float = 0.0) -> np.ndarray:
    buf = oiio.ImageBuf(str(PROBES / f"{name}.hdr"))
    if width is not None:
        buf = oiio.ImageBufAlgo.resize(buf, roi=oiio.ROI(0, width, 0, width // 2, 0, 1, 0, 3))
    px = buf.get_pixels(oiio.FLOAT)[:, :, :3]
    if noise:
        px = px * (1 + noise * np.random.default_rng(1).standard_normal(px.shape)).astype(np.float32)
    return np.ascontiguousarray(px, np.float32)


def _rel_rms(a: np.ndarray, b: np.ndarray, n: int) -> float:
    w = cm.texel_solid_angles(n)[..., None]
    return float(np.sqrt(np.sum(w * (a - b) ** 2) / np.sum(w * b ** 2)))


# ---------------------------------------------------------------------------------- block reduction


def _reduce_loop(img: np.ndarray, k: int) -> np.ndarray:
    """Reference: every block's sum L dw / sum dw, pixel by pixel."""
    h, w, c = img.shape
    dw = cm.latlong_solid_angles(w, h)
    out = np.zeros((h // k, w // k, c))
    for r in range(h // k):
        for q in range(w // k):
            blk = (slice(r * k, r * k + k), slice(q * k, q * k + k))
            out[r, q] = (img[blk] * dw[blk][..., None]).sum(axis=(0, 1)) / dw[blk].sum()
    return out


@pytest.mark.parametrize("k", [2, 4])
def test_reduce_latlong_is_the_solid_angle_block_mean(k: int) -> None:
    rng = np.random.default_rng(k)
    img = rng.random((16, 32, 3)).astype(np.float32) * 10
    got = pm.reduce_latlong(img, k)
    assert got.shape == (16 // k, 32 // k, 3)
    np.testing.assert_allclose(got, _reduce_loop(img, k), rtol=1e-5)
    # energy sum L dw is kept, and a constant map stays constant
    e0 = np.sum(img * cm.latlong_solid_angles(32, 16)[..., None])
    e1 = np.sum(got * cm.latlong_solid_angles(32 // k, 16 // k)[..., None])
    assert e1 == pytest.approx(e0, rel=1e-6)
    np.testing.assert_allclose(pm.reduce_latlong(np.full((16, 32, 1), 3.0, np.float32), k), 3.0, rtol=1e-6)


def test_reduce_latlong_strided_input_and_bad_factor() -> None:
    rgba = np.random.default_rng(0).random((8, 16, 4)).astype(np.float32)
    np.testing.assert_allclose(pm.reduce_latlong(rgba[..., :3], 2), _reduce_loop(rgba[..., :3], 2), rtol=1e-5)
    with pytest.raises(ValueError, match="must divide"):
        pm.reduce_latlong(rgba, 3)


def test_reduce_to_width_and_block_factor() -> None:
    img = np.ones((96, 192, 3), np.float32)
    small, scale = pm.reduce_to_width(img, 64)
    assert scale == pytest.approx(1 / 3) and small.shape == (32, 64, 3)
    same, one = pm.reduce_to_width(img, 192)
    assert one == 1.0 and same is img
    # a prime height has no block factor near 262 / 64: resampled to the display width instead
    odd = np.random.default_rng(5).random((131, 262, 3)).astype(np.float32)
    small, scale = pm.reduce_to_width(odd, 64)
    assert small.shape == (32, 64, 3) and scale == pytest.approx(64 / 262)
    assert small.mean() == pytest.approx(odd.mean(), rel=0.05)
    assert pm.block_factor(8192, 4096, 5) == 4
    assert pm.block_factor(100, 50, 7) == 5


def test_reduce_cube_matches_resample_cube_area() -> None:
    faces = np.random.default_rng(2).random((6, 32, 32, 3)).astype(np.float32)
    np.testing.assert_allclose(pm.reduce_cube(faces, 8), cm.resample_cube(faces, 8, "area"), rtol=1e-5)
    assert pm.reduce_cube(faces, 32).shape == faces.shape
    assert pm.reduce_cube(faces, 12).shape == (6, 12, 12, 3)  # not a divisor: the general area path


# ---------------------------------------------------------------------------------- exact area splat


@pytest.mark.parametrize("w,h,n", [(64, 32, 4), (200, 100, 7), (256, 128, 16), (96, 48, 33)])
def test_texel_index_agrees_with_gl_face_selection(w: int, h: int, n: int) -> None:
    tab = pm._IndexTables(w, h, n)
    got = pm._texel_index(tab, 0, h).ravel()
    f, s, t = cm.direction_to_face_st(cm.latlong_directions(w, h).reshape(-1, 3))
    col = np.clip(np.floor(s * n), 0, n - 1).astype(np.int64)
    row = np.clip(np.floor(t * n), 0, n - 1).astype(np.int64)
    want = (f * n + row) * n + col
    assert np.mean(got == want) > 0.999  # only texel edges within float32 rounding may differ


@pytest.mark.parametrize("name", LATLONG_PROBES)
def test_banded_splat_equals_the_exact_area_average(name: str) -> None:
    img = _probe(name)
    for n in (16, 48):
        ref = cm.latlong_to_cube_exact(img, n)
        got = pm.splat_latlong(img, n)
        assert _rel_rms(got, ref, n) < 1e-4
        assert np.max(np.abs(got - ref) / np.maximum(np.abs(ref), 1e-3 * ref.max())) < 1e-3


def test_area_filter_on_a_1k_noisy_probe_is_the_exact_average() -> None:
    # a CI-sized "big" probe: uffizi resized to 1024x512 with 5 % noise; the `area` path of
    # latlong_to_cube (what CrossToCube auto runs here) against the per-pixel reference
    img = _probe("uffizi", 1024, noise=0.05)
    for n in (64, 32):
        got = cm.latlong_to_cube(img, n, "area")
        ref = cm.latlong_to_cube_exact(img, n)
        assert _rel_rms(got, ref, n) < 1e-4  # the goal is 1 %: this is the same sum, banded
        e_ll = np.sum(img * cm.latlong_solid_angles(1024, 512)[..., None])
        e_cube = np.sum(got * cm.texel_solid_angles(n)[..., None])
        assert e_cube == pytest.approx(e_ll, rel=5e-3)


def test_splat_in_many_small_bands_and_rgba_is_the_exact_average(monkeypatch) -> None:
    # bands of 2 rows each (hundreds of tasks, each adding its own texel range into the totals)
    monkeypatch.setattr(pm, "_SPLAT_BAND", 2 * 256)
    rng = np.random.default_rng(3)
    img = _probe("uffizi", 256, noise=0.05)
    img = np.concatenate([img, rng.uniform(0, 1, img.shape[:2] + (1,)).astype(np.float32)], axis=2)
    ref = np.stack([cm.latlong_to_cube_exact(img[..., k:k + 1], 24)[..., 0] for k in range(4)], axis=-1)
    got = pm.splat_latlong(img, 24)
    assert got.shape == (6, 24, 24, 4)
    assert np.max(np.abs(got - ref) / np.maximum(np.abs(ref), 1e-3 * ref.max())) < 1e-3


def test_polar_rank_is_a_permutation_that_keeps_a_band_of_rows_in_a_short_range() -> None:
    n, w, h = 64, 1024, 512
    rank = pm._polar_rank(n, h)
    assert np.array_equal(np.sort(rank), np.arange(6 * n * n))
    tab = pm._IndexTables(w, h, n)
    for r0 in (0, 100, 250, 400, 480):
        where = rank[pm._texel_index(tab, r0, r0 + 8).ravel()]
        assert where.max() - where.min() < 6 * n * n // 8  # a few % of the cube, not all of it


def test_splat_fills_texels_no_pixel_centre_reached() -> None:
    # a 16x8 map into 32^2 faces: most texels get no pixel centre and are sampled bilinearly
    img = (1 + cm.latlong_directions(16, 8) @ np.array([0.3, 0.2, -0.1]))[..., None].astype(np.float32)
    got = pm.splat_latlong(img, 32)
    assert np.isfinite(got).all()
    want = 1 + cm.face_directions(32) @ np.array([0.3, 0.2, -0.1])
    assert np.abs(got[..., 0] - want).max() < 0.1
    d = cm.face_directions(5, np.float32).reshape(-1, 3)
    np.testing.assert_allclose(pm.sample_few(img, d), cm.sample_latlong(img, d), atol=1e-5)


# ---------------------------------------------------------------------------------- median cut


def _sat_cut(energy: np.ndarray, count: int, method: str) -> list[tuple[int, int, int, int]]:
    """Reference cut from float64 summed-area tables (the implementation before the profiles)."""
    import math

    h, w = energy.shape
    xs, ys = np.arange(w) + 0.5, (np.arange(h) + 0.5)[:, None]

    def sat(a):
        s = np.zeros((h + 1, w + 1))
        s[1:, 1:] = np.cumsum(np.cumsum(a, axis=0), axis=1)
        return s

    e, ex, exx, ey, eyy = (sat(a) for a in (energy, energy * xs, energy * xs * xs, energy * ys, energy * ys * ys))
    box = lambda s, x0, y0, x1, y1: s[y1, x1] - s[y0, x1] - s[y1, x0] + s[y0, x0]  # noqa: E731

    def var(x0, y0, x1, y1, s2):
        m = box(e, x0, y0, x1, y1)
        safe = np.where(m > 0, m, 1.0)
        v = s2 * (box(exx, x0, y0, x1, y1) - box(ex, x0, y0, x1, y1) ** 2 / safe) + \
            (box(eyy, x0, y0, x1, y1) - box(ey, x0, y0, x1, y1) ** 2 / safe)
        return np.where(m > 0, np.maximum(v, 0), 0)

    def cut(r):
        x0, y0, x1, y1 = r
        cl = math.sin(math.pi * 0.5 * (y0 + y1) / h)
        if method == "median":
            axis = 0 if ((x1 - x0) * cl >= (y1 - y0) and x1 - x0 >= 2) or y1 - y0 < 2 else 1
            pos = np.arange(x0 + 1, x1) if axis == 0 else np.arange(y0 + 1, y1)
            part = box(e, x0, y0, pos, y1) if axis == 0 else box(e, x0, y0, x1, pos)
            return axis, int(pos[int(np.argmin(np.abs(part - 0.5 * box(e, x0, y0, x1, y1))))])
        best = (np.inf, 0, 0)
        if x1 - x0 >= 2:
            pos = np.arange(x0 + 1, x1)
            c = np.maximum(var(x0, y0, pos, y1, cl * cl), var(pos, y0, x1, y1, cl * cl))
            best = min(best, (float(c.min()), 0, int(pos[np.argmin(c)])))
        if y1 - y0 >= 2:
            pos = np.arange(y0 + 1, y1)
            c = np.maximum(var(x0, y0, x1, pos, cl * cl), var(x0, pos, x1, y1, cl * cl))
            if float(c.min()) < best[0]:
                best = (float(c.min()), 1, int(pos[np.argmin(c)]))
        return best[1], best[2]

    regions = [(0, 0, w, h)]
    while len(regions) < count:
        nxt = []
        for x0, y0, x1, y1 in regions:
            if x1 - x0 < 2 and y1 - y0 < 2:
                nxt.append((x0, y0, x1, y1))
                continue
            axis, p = cut((x0, y0, x1, y1))
            nxt += [(x0, y0, p, y1), (p, y0, x1, y1)] if axis == 0 else [(x0, y0, x1, p), (x0, p, x1, y1)]
        regions = nxt
    return regions


@pytest.mark.parametrize("method,count", [("median", 64), ("variance", 16)])
def test_profile_cut_equals_the_summed_area_table_cut(method: str, count: int) -> None:
    from nodeibl.algo import mediancut

    img = _probe("pisa", 512, noise=0.05)
    res = mediancut.median_cut(img, count, method)
    h, w = img.shape[:2]
    dw = mediancut._row_geometry(w, h)[0]
    energy = np.maximum(mediancut.luminance(img), 0) * dw[:, None].astype(np.float32)
    ref = _sat_cut(energy.astype(np.float64), count, method)
    assert [tuple(r) for r in res.regions.tolist()] == ref

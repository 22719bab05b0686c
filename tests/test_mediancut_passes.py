"""MedianCut's fewer passes over a big probe give the same numbers: the energy pass that also makes the
overlay's block level (`kernels.energy_level`), the lights' pass that makes the energies from the pixels
(`region_lights`), and the profiles a cut's halves inherit from it (`_Tables.keep`)."""

from __future__ import annotations

import numpy as np
import pytest

from nodeibl.algo import kernels
from nodeibl.algo import mediancut as mc
from nodeibl.algo import pyramid as pm
from tests.test_pyramid import _probe

pytestmark = pytest.mark.skipif(not kernels.available(), reason="the compiled kernels are not built")


def _img(h: int, w: int, c: int, seed: int = 0) -> np.ndarray:
    return (np.random.default_rng(seed).exponential(1.0, (h, w, c)) - 0.2).astype(np.float32)


@pytest.mark.parametrize("w,h,k,block,c", [(256, 128, 4, 16, 3), (600, 300, 3, 16, 4), (160, 520, 8, 0, 3),
                                           (64, 32, 32, 8, 5), (48, 24, 0, 16, 3), (50, 26, 0, 0, 3)])
def test_energy_pass_is_the_energy_map_the_block_level_and_the_lights_table(w: int, h: int, k: int, block: int,
                                                                             c: int) -> None:
    img = _img(h, w, c, seed=k)
    dw, sin_t, cos_t, cols = mc._row_geometry(w, h)
    rw = pm.block_row_weights(h, w, k) if k else None
    energy, finite, level, table = kernels.energy_pass(img, dw, k, rw, block, (cols, sin_t, cos_t))
    want_e, want_finite = kernels.energy_map(img, dw)
    assert finite and want_finite
    np.testing.assert_array_equal(energy, want_e)  # the same energies bit for bit, and the same level
    assert (energy == 0).any() and energy.max() > 0
    if k:
        np.testing.assert_array_equal(level, pm.reduce_latlong(img, k))
        assert level.shape == (h // k, w // k, c)
    else:
        assert level is None
    if block:  # each whole block's table entry is its region_lights sums (here numpy's, in float64)
        assert table.shape == (h // block, w // block, 4 + c)
        e64, px = want_e.astype(np.float64), img.astype(np.float64)
        for by, bx in [(0, 0), (h // block - 1, w // block - 1), (h // block // 2, 1)]:
            ys, xs = slice(by * block, (by + 1) * block), slice(bx * block, (bx + 1) * block)
            e = e64[ys, xs]
            st, ct, sp, mcp = sin_t[ys, None], cos_t[ys, None], cols[xs, 0], cols[xs, 1]
            want = [(st * e * sp).sum(), (ct * e).sum(), (st * e * mcp).sum(), e.sum(),
                    *(dw[ys, None, None] * px[ys, xs]).sum(axis=(0, 1))]
            # float32 sums over a block's rows, float64 across its columns: float32 rounding of the block's energy
            np.testing.assert_allclose(table[by, bx], want, rtol=1e-6, atol=1e-7 * e.sum())
    else:
        assert table is None
    bad = img.copy()
    bad[h - 1, w - 1, c - 1] = np.inf  # the last sample of the last band
    assert not kernels.energy_pass(bad, dw, k, rw, block, (cols, sin_t, cos_t))[1]


def test_energy_pass_refuses_bad_bands() -> None:
    img = _img(32, 64, 3)
    dw = mc._row_geometry(64, 32)[0].astype(np.float32)
    rw = pm.block_row_weights(32, 64, 4)
    e, lv, none = np.empty((32, 64), np.float32), np.empty((8, 16, 3), np.float32), np.zeros(1)
    with pytest.raises(ValueError, match="sizes"):
        kernels._kernels.energy_pass(img, 32, 64, 3, dw, e, 4, rw, lv, 0, none, none, none, 2, 8)  # off a block row
    with pytest.raises(ValueError, match="sizes"):
        kernels._kernels.energy_pass(img, 32, 64, 3, dw, e, 5, rw, lv, 0, none, none, none, 0, 30)  # k not dividing
    with pytest.raises(ValueError, match="level"):
        kernels._kernels.energy_pass(img, 32, 64, 3, dw, e, 4, rw, lv[:4], 0, none, none, none, 0, 32)
    with pytest.raises(ValueError, match="table"):
        kernels._kernels.energy_pass(img, 32, 64, 3, dw, e, 0, none, none, 16, np.zeros(128), np.zeros(96),
                                     np.zeros(7), 0, 32)


@pytest.mark.parametrize("w,h,c", [(1024, 512, 3), (1000, 500, 4), (520, 260, 3)])
def test_table_lights_are_the_region_sums(w: int, h: int, c: int) -> None:
    img = _probe("grace", w, noise=0.05) if c == 3 and w == 2 * h else _img(h, w, c, seed=w) + 0.2
    img[:40, :100] = 0.0  # an all-black region
    dw, sin_t, cos_t, cols = mc._row_geometry(w, h)
    energy, _, _, table = kernels.energy_pass(img, dw, 0, None, 16, (cols, sin_t, cos_t))
    regions = mc.cut_regions(energy, 64) + [(0, 0, w, h), (3, 5, 40, 33), (0, 0, 15, 15), (0, 0, 100, 40),
                                            (w - 20, h - 37, w, h)]
    want = kernels.region_lights(img, regions, cols, dw, sin_t, cos_t)
    got = kernels.table_lights(img, table, 16, regions, cols, dw, sin_t, cos_t)
    scale = want[:, 3:4]  # direction sums against the region's energy (they cancel in a uniform map)
    np.testing.assert_allclose(got[:, 3:], want[:, 3:], rtol=1e-6)
    assert np.abs(got[:-5, :3] - want[:-5, :3]).max(axis=1).max() < 1e-6 * scale[:-5].min()
    assert got[-2, 3] == 0.0 and (got[-2] == 0).all()


@pytest.mark.parametrize("c", [3, 4, 6])
def test_region_lights_from_the_pixels_are_the_sums_from_the_map(c: int) -> None:
    img = _img(96, 160, c, seed=c)
    img[:30, :50] = -1.0  # an all-black (negative luminance) region
    dw, sin_t, cos_t, cols = mc._row_geometry(160, 96)
    energy, _ = kernels.energy_map(img, dw)
    regions = mc.cut_regions(energy, 13) + [(0, 0, 50, 30), (159, 95, 160, 96)]
    got = kernels.region_lights(img, regions, cols, dw, sin_t, cos_t)
    dirs, colors, energies = mc._region_lights(img, energy, regions, dw, sin_t, cos_t, cols)  # numpy, the map's
    np.testing.assert_allclose(got[:, 3], energies, rtol=1e-5)
    np.testing.assert_allclose(got[:, 4:], colors, rtol=1e-5)
    unit = got[:-2, :3] / np.linalg.norm(got[:-2, :3], axis=1, keepdims=True)
    assert np.degrees(np.arccos(np.clip(np.sum(unit * dirs[:-2], axis=1), -1, 1))).max() < 1e-3
    assert got[-2, 3] == 0.0 and got[:-2, 3].min() > 0
    with pytest.raises(ValueError, match="region"):
        kernels._kernels.region_sums_image(img, 96, 160, c, 5, 5, 5, 9, cols.astype(np.float32),
                                           dw.astype(np.float32), dw, sin_t, cos_t, np.empty(4 + c))


def _cut_without_kept_profiles(energy: np.ndarray, count: int, method: str, monkeypatch) -> list:
    with monkeypatch.context() as m:
        m.setattr(mc._Tables, "keep", lambda self, r, axis, pos, prof: None)
        return mc.cut_regions(energy, count, method)


@pytest.mark.parametrize("env", ["", "1"])
@pytest.mark.parametrize("count", [64, 100])
def test_kept_profiles_are_the_profiles_a_pass_would_read(env: str, count: int, monkeypatch) -> None:
    if env:
        monkeypatch.setenv("NODEIBL_NO_KERNELS", env)
    img = _probe("uffizi", 1024, noise=0.05)
    h, w = img.shape[:2]
    dw = mc._row_geometry(w, h)[0]
    energy = np.maximum(mc.luminance(img), 0) * dw[:, None].astype(np.float32)
    kept: list[tuple[tuple[int, int, int, int], int, np.ndarray]] = []
    keep = mc._Tables.keep

    def spy(self, r, axis, pos, prof):
        keep(self, r, axis, pos, prof)
        kept.extend((half, axis, self._next[(half, axis)]) for half in mc._split(r, axis, pos))

    monkeypatch.setattr(mc._Tables, "keep", spy)
    regions = mc.cut_regions(energy, count)
    monkeypatch.undo()
    if env:
        monkeypatch.setenv("NODEIBL_NO_KERNELS", env)
    fresh = mc._Tables(energy, moments=False)
    for half, axis, prof in kept:  # every inherited slice is the sum a pass over the half reads
        np.testing.assert_array_equal(prof, fresh.profile(half, axis))
    assert len(kept) == 2 * (count - 1)
    assert regions == _cut_without_kept_profiles(energy, count, "median", monkeypatch)


def test_half_the_passes_inherit_their_profile(monkeypatch) -> None:
    img = _probe("grace", 1024, noise=0.05)
    energy, _ = kernels.energy_map(img, mc._row_geometry(1024, 512)[0])
    read = []
    profile = kernels.region_profile
    monkeypatch.setattr(kernels, "region_profile", lambda e, r, a: read.append(r) or profile(e, r, a))
    regions = mc.cut_regions(energy, 64)
    assert len(regions) == 64
    assert 3 < len(read) <= 40  # of 63 cuts (32 here): the first two passes read, later about half do


@pytest.mark.parametrize("w,h,width", [(1024, 512, 256), (1000, 500, 256), (998, 499, 256), (512, 256, 512)])
def test_median_cut_level_is_reduce_to_width(w: int, h: int, width: int, monkeypatch) -> None:
    img = _img(h, w, 3, seed=w)
    res = mc.median_cut(img, 16, level_width=width)
    small, scale = pm.reduce_to_width(img, width)
    np.testing.assert_array_equal(res.level[0], small)
    assert res.level[1] == scale and mc.median_cut(img, 16).level is None
    with monkeypatch.context() as m:
        m.setenv("NODEIBL_NO_KERNELS", "1")
        ref = mc.median_cut(img, 16, level_width=width)
    np.testing.assert_allclose(ref.level[0], small, rtol=2e-6)
    np.testing.assert_array_equal(ref.regions, res.regions)


@pytest.mark.parametrize("method", ["median", "variance"])
def test_median_cut_with_the_table_gives_the_same_lights(method: str, monkeypatch) -> None:
    img = _probe("uffizi", 1024, noise=0.05)
    plain = mc.median_cut(img, 64, method, level_width=256)
    with monkeypatch.context() as m:
        m.setenv("NODEIBL_NO_KERNELS", "1")
        ref = mc.median_cut(img, 64, method, level_width=256)
    monkeypatch.setattr(mc, "_TABLE_PIXELS", 0)  # the big-map path on a 1K probe
    table = mc.median_cut(img, 64, method, level_width=256)
    monkeypatch.setattr(mc, "_PARALLEL_PIXELS", 0)
    threaded = mc.median_cut(img, 64, method, level_width=256)
    for got in (table, threaded):
        np.testing.assert_array_equal(got.regions, plain.regions)
        np.testing.assert_array_equal(got.regions, ref.regions)
        np.testing.assert_allclose(got.colors, plain.colors, rtol=1e-6)
        np.testing.assert_allclose(got.energies, plain.energies, rtol=1e-6)
        np.testing.assert_allclose(got.directions, plain.directions, atol=1e-6)
        np.testing.assert_allclose(got.colors, ref.colors, rtol=1e-5)
        np.testing.assert_array_equal(got.level[0], plain.level[0])
    np.testing.assert_array_equal(threaded.directions, table.directions)  # the same sums whatever the threads

"""MedianCut's fewer passes over a big probe give the same numbers: the energy pass that also makes the
overlay's block level (`kernels.energy_level`), the lights' pass that makes the energies from the pixels
(`region_lights(energy=None)`), and the profiles a cut's halves inherit from it (`_Tables.keep`)."""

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


@pytest.mark.parametrize("w,h,k,c", [(256, 128, 4, 3), (600, 300, 3, 4), (160, 520, 8, 3), (64, 32, 32, 5),
                                     (48, 24, 1, 3)])
def test_energy_level_is_the_energy_map_and_the_block_level_bit_for_bit(w: int, h: int, k: int, c: int) -> None:
    img = _img(h, w, c, seed=k)
    dw = mc._row_geometry(w, h)[0]
    energy, finite, level = kernels.energy_level(img, dw, k, pm.block_row_weights(h, w, k))
    want_e, want_finite = kernels.energy_map(img, dw)
    assert finite and want_finite
    np.testing.assert_array_equal(energy, want_e)
    np.testing.assert_array_equal(level, pm.reduce_latlong(img, k))
    assert level.shape == (h // k, w // k, c) and (energy == 0).any() and energy.max() > 0
    bad = img.copy()
    bad[h - 1, w - 1, c - 1] = np.inf  # the last sample of the last band
    assert not kernels.energy_level(bad, dw, k, pm.block_row_weights(h, w, k))[1]


def test_energy_level_refuses_bad_bands() -> None:
    img = _img(32, 64, 3)
    dw = mc._row_geometry(64, 32)[0].astype(np.float32)
    rw = pm.block_row_weights(32, 64, 4)
    e, lv = np.empty((32, 64), np.float32), np.empty((8, 16, 3), np.float32)
    with pytest.raises(ValueError, match="sizes"):
        kernels._kernels.energy_level(img, 32, 64, 3, dw, e, 4, rw, lv, 2, 8)  # a band not on a block row
    with pytest.raises(ValueError, match="sizes"):
        kernels._kernels.energy_level(img, 32, 64, 3, dw, e, 5, rw, lv, 0, 30)  # k not dividing the sides
    with pytest.raises(ValueError, match="level"):
        kernels._kernels.energy_level(img, 32, 64, 3, dw, e, 4, rw, lv[:4], 0, 32)


@pytest.mark.parametrize("c", [3, 4, 6])
def test_region_lights_from_the_pixels_are_the_sums_from_the_map(c: int) -> None:
    img = _img(96, 160, c, seed=c)
    img[:30, :50] = -1.0  # an all-black (negative luminance) region
    dw, sin_t, cos_t, cols = mc._row_geometry(160, 96)
    energy, _ = kernels.energy_map(img, dw)
    regions = mc.cut_regions(energy, 13) + [(0, 0, 50, 30), (159, 95, 160, 96)]
    got = kernels.region_lights(img, None, regions, cols, dw, sin_t, cos_t)
    np.testing.assert_array_equal(got, kernels.region_lights(img, energy, regions, cols, dw, sin_t, cos_t))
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

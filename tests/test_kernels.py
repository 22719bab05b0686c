"""The compiled CrossToCube loops (nodeibl/_kernels.c via nodeibl.algo.kernels) against their numpy
references: the same taps and weights (bilinear), the same texel for every pixel (area)."""

from __future__ import annotations

import numpy as np
import pytest

from nodeibl.algo import cubemap as cm
from nodeibl.algo import kernels
from nodeibl.algo import latlong_to_cube as l2c
from nodeibl.algo import pyramid as pm
from tests.test_pyramid import _probe


def test_the_compiled_kernels_are_built() -> None:
    # `pip install -e .` compiles them (setup.py); without a compiler the numpy paths run, and
    # this test says so instead of the comparisons below silently comparing numpy with itself
    assert kernels._kernels is not None, "nodeibl._kernels was not built: install with a C compiler"
    assert kernels.available()


def _numpy_splat(img: np.ndarray, n: int, monkeypatch) -> np.ndarray:
    with monkeypatch.context() as m:
        m.setenv("NODEIBL_NO_KERNELS", "1")
        assert not kernels.available()
        return pm.splat_latlong(img, n)


def _random(h: int, w: int, c: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(0.1, 2.0, (h, w, c)).astype(np.float32)


@pytest.mark.parametrize("w,h,n,c", [(256, 128, 64, 3), (256, 128, 7, 3), (250, 125, 33, 4), (64, 32, 1, 1),
                                     (512, 256, 129, 3), (8, 4, 16, 3), (2, 2, 5, 2)])
def test_bilinear_kernel_has_the_numpy_taps_and_weights(w: int, h: int, n: int, c: int) -> None:
    img = _random(h, w, c)
    got = kernels.latlong_to_cube_bilinear(img, n)
    ref = l2c._latlong_to_cube_bilinear(img, n)
    assert got.shape == ref.shape == (6, n, n, c)
    # coordinates are float32 (u w up to w): 1e-4 pixel moves a value of this noise by < 2e-4
    assert np.abs(got - ref).max() < 5e-4
    assert np.sqrt(np.mean((got - ref) ** 2)) < 2e-5


def test_bilinear_kernel_on_a_real_probe_and_through_latlong_to_cube() -> None:
    img = _probe("uffizi", 1024, noise=0.05)
    got = cm.latlong_to_cube(img, 256, "bilinear")  # the kernel (built)
    ref = l2c._latlong_to_cube_bilinear(img, 256)
    rel = np.sqrt(np.mean((got - ref) ** 2) / np.mean(ref ** 2))
    assert rel < 1e-5
    # the pole texels of an odd face: atan2's signed zeros decide which column the pole reads
    np.testing.assert_allclose(kernels.latlong_to_cube_bilinear(img, 33), l2c._latlong_to_cube_bilinear(img, 33),
                               rtol=1e-4, atol=1e-4 * float(img.max()))


@pytest.mark.parametrize("w,h,n,c", [(256, 128, 16, 3), (256, 128, 48, 3), (250, 125, 17, 3), (256, 128, 5, 4),
                                     (120, 60, 64, 1), (64, 32, 1, 3), (1024, 512, 64, 3)])
def test_area_kernel_puts_every_pixel_in_the_numpy_texel(w: int, h: int, n: int, c: int, monkeypatch) -> None:
    img = _random(h, w, c, seed=n)
    got = pm.splat_latlong(img, n)
    ref = _numpy_splat(img, n, monkeypatch)
    assert got.shape == ref.shape == (6, n, n, c)
    assert np.isfinite(got).all()
    # same pixels in the same texels: only the float32 run sums' order differs
    np.testing.assert_allclose(got, ref, rtol=2e-6)


def test_area_kernel_on_a_real_probe_is_the_exact_average(monkeypatch) -> None:
    img = _probe("grace", 1024, noise=0.05)
    for n in (64, 31):
        got = cm.latlong_to_cube(img, n, "area")
        np.testing.assert_allclose(got, _numpy_splat(img, n, monkeypatch), rtol=2e-6, atol=0)
        ref = cm.latlong_to_cube_exact(img, n)
        assert np.sqrt(np.mean((got - ref) ** 2) / np.mean(ref ** 2)) < 1e-4


def test_area_kernel_fills_empty_texels_and_falls_back_for_strided_input(monkeypatch) -> None:
    img = _random(8, 16, 3)
    got = pm.splat_latlong(img, 32)  # most texels get no pixel centre: bilinear there
    np.testing.assert_allclose(got, _numpy_splat(img, 32, monkeypatch), rtol=2e-6)
    rgba = _random(128, 256, 4)
    view = rgba[..., :3]  # not contiguous: the banded numpy pass reads it without a copy
    np.testing.assert_allclose(pm.splat_latlong(view, 16), pm.splat_latlong(np.ascontiguousarray(view), 16),
                               rtol=2e-6)


def test_kernels_refuse_buffers_of_the_wrong_size() -> None:
    k = kernels._kernels
    img = _random(8, 16, 3)
    out = np.empty((6, 4, 4, 3), np.float32)
    with pytest.raises(ValueError, match="src"):
        k.latlong_to_cube_bilinear(img, 8, 15, 3, out, 4, 0, 4, kernels._FACES)
    with pytest.raises(ValueError, match="out"):
        k.latlong_to_cube_bilinear(img, 8, 16, 3, out, 5, 0, 5, kernels._FACES)
    with pytest.raises(ValueError, match="sizes"):
        k.latlong_to_cube_bilinear(img, 8, 16, 3, out, 4, 0, 9, kernels._FACES)
    bad = np.zeros(36, np.int32)  # every face's axes the same
    with pytest.raises(ValueError, match="face table"):
        k.latlong_to_cube_bilinear(img, 8, 16, 3, out, 4, 0, 4, bad)
    tab = pm._IndexTables(16, 8, 4)
    rows = pm.row_solid_angles(8, 16)
    args = (np.zeros(2, np.int32), tab.side_base, tab.g, tab.m, tab.na, tab.nb, tab.cot, tab.tan, rows,
            tab.m_min, tab.m_max)
    with pytest.raises(ValueError, match="face"):
        k.splat_face(img, 8, 16, 3, 4, 6, out[0], *args)
    with pytest.raises(ValueError, match="column range"):
        k.splat_face(img, 8, 16, 3, 4, 0, out[0], np.array([0, 17], np.int32), *args[1:])
    with pytest.raises(ValueError, match="cot"):
        k.splat_face(img, 8, 16, 3, 4, 0, out[0], *args[:6], tab.cot[:-1], *args[7:])


def test_region_profile_is_numpys_float64_sum() -> None:
    energy = np.random.default_rng(5).exponential(1.0, (96, 160)).astype(np.float32)
    for region in [(0, 0, 160, 96), (3, 7, 41, 90), (159, 0, 160, 96), (10, 95, 150, 96)]:
        x0, y0, x1, y1 = region
        sub = energy[y0:y1, x0:x1]
        np.testing.assert_array_equal(kernels.region_profile(energy, region, 0), sub.sum(axis=0, dtype=np.float64))
        np.testing.assert_allclose(kernels.region_profile(energy, region, 1), sub.sum(axis=1, dtype=np.float64),
                                   rtol=1e-13)
    with pytest.raises(ValueError, match="region"):
        kernels.region_profile(energy, (5, 5, 5, 9), 0)
    with pytest.raises(ValueError, match="region"):
        kernels.region_profile(energy, (0, 0, 161, 9), 1)


def _numpy_reduce(img: np.ndarray, k: int, monkeypatch) -> np.ndarray:
    with monkeypatch.context() as m:
        m.setenv("NODEIBL_NO_KERNELS", "1")
        return pm.reduce_latlong(img, k)


@pytest.mark.parametrize("w,h,k,c", [(256, 128, 4, 3), (240, 120, 3, 4), (64, 32, 32, 1), (16, 8, 1, 3)])
def test_reduce_kernel_is_the_numpy_block_mean(w: int, h: int, k: int, c: int, monkeypatch) -> None:
    img = _random(h, w, c, seed=k)
    got = pm.reduce_latlong(img, k)
    np.testing.assert_allclose(got, _numpy_reduce(img, k, monkeypatch), rtol=2e-6)


def test_median_cut_regions_are_the_same_with_the_kernels(monkeypatch) -> None:
    from nodeibl.algo import mediancut as mc

    img = _probe("uffizi", 1024, noise=0.05)
    got = mc.median_cut(img, 64)
    with monkeypatch.context() as m:
        m.setenv("NODEIBL_NO_KERNELS", "1")
        ref = mc.median_cut(img, 64)
    np.testing.assert_array_equal(got.regions, ref.regions)
    np.testing.assert_allclose(got.colors, ref.colors, rtol=1e-6)


@pytest.mark.parametrize("method", ["median", "variance"])
def test_median_cut_passes_cut_on_threads_give_the_serial_regions(method: str, monkeypatch) -> None:
    from nodeibl.algo import mediancut as mc

    img = _probe("grace", 512, noise=0.05)
    serial = mc.median_cut(img, 37, method)
    monkeypatch.setattr(mc, "_PARALLEL_PIXELS", 0)
    threaded = mc.median_cut(img, 37, method)
    np.testing.assert_array_equal(threaded.regions, serial.regions)
    np.testing.assert_array_equal(threaded.directions, serial.directions)


def test_energy_kernel_is_the_luminance_times_the_solid_angle() -> None:
    from nodeibl.algo import mediancut as mc

    img = _random(64, 128, 4, seed=9) - 0.3  # some negative luminance: clamped to 0
    dw = pm.row_solid_angles(64, 128)
    got = kernels.energy_map(img, dw)
    want = np.maximum(mc.luminance(img), 0) * dw[:, None].astype(np.float32)
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-6 * float(want.max()))  # ulps near Y = 0
    assert (got >= 0).all() and (got == 0).any()
    with pytest.raises(ValueError, match="sizes"):
        kernels._kernels.energy_map(img[..., :2].copy(), 64, 128, 2, dw.astype(np.float32), got, 0, 64)

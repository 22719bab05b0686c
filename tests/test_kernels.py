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
    got, finite = kernels.energy_map(img, dw)
    assert finite
    want = np.maximum(mc.luminance(img), 0) * dw[:, None].astype(np.float32)
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-6 * float(want.max()))  # ulps near Y = 0
    assert (got >= 0).all() and (got == 0).any()
    with pytest.raises(ValueError, match="sizes"):
        kernels._kernels.energy_map(img[..., :2].copy(), 64, 128, 2, dw.astype(np.float32), got, 0, 64)


def test_region_lights_kernel_is_the_numpy_sums(monkeypatch) -> None:
    from nodeibl.algo import mediancut as mc

    img = _probe("pisa", 512, noise=0.05)
    img[:40, :100] = 0.0  # an all-black region: its direction is the solid-angle centroid
    dw, sin_t, cos_t, cols = mc._row_geometry(512, 256)
    energy, _ = kernels.energy_map(img, dw)
    regions = mc.cut_regions(energy, 40) + [(0, 0, 100, 40)]
    got = mc.median_cut(img, 40)
    sums = kernels.region_lights(img, regions, cols, dw, sin_t, cos_t)
    dirs, colors, energies = mc._region_lights(img, energy, regions, dw, sin_t, cos_t, cols)
    np.testing.assert_allclose(sums[:, 3], energies, rtol=1e-5)
    np.testing.assert_allclose(sums[:, 4:], colors, rtol=1e-5)
    unit = sums[:-1, :3] / np.linalg.norm(sums[:-1, :3], axis=1, keepdims=True)
    assert np.degrees(np.arccos(np.clip(np.sum(unit * dirs[:-1], axis=1), -1, 1))).max() < 1e-3
    assert sums[-1, 3] == 0.0
    np.testing.assert_allclose(got.directions, dirs[:-1], atol=1e-6)
    with monkeypatch.context() as m:
        m.setenv("NODEIBL_NO_KERNELS", "1")
        black = mc.median_cut(np.zeros((64, 128, 3), np.float32), 4)
    np.testing.assert_allclose(mc.median_cut(np.zeros((64, 128, 3), np.float32), 4).directions, black.directions,
                               atol=1e-9)



@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_energy_kernel_sees_every_non_finite_sample(bad: float, monkeypatch) -> None:
    from nodeibl.algo import mediancut as mc

    img = _random(300, 600, 4, seed=3)
    dw = pm.row_solid_angles(300, 600)
    assert kernels.energy_map(img, dw)[1]
    for where in [(0, 0, 0), (299, 599, 3), (150, 17, 1)]:  # first and last sample, alpha, one channel
        img2 = img.copy()
        img2[where] = bad
        assert not kernels.energy_map(img2, dw)[1]
        for env in ("", "1"):  # the compiled pass and numpy's check refuse it alike
            with monkeypatch.context() as m:
                if env:
                    m.setenv("NODEIBL_NO_KERNELS", env)
                with pytest.raises(mc.NonFinitePixels):
                    mc.median_cut(img2, 8)


def test_median_cut_node_names_the_fix_for_non_finite_pixels() -> None:
    from nodeibl import registry
    from nodeibl.context import CancelToken, ComputeContext
    from nodeibl.datatypes import Image
    from nodeibl.errors import InputError
    from nodeibl.testing import coerce_params

    registry.catalogue()
    img = _random(64, 128, 3)
    img[10, 20, 1] = np.nan
    ctx = ComputeContext("t", "MedianCut", None, CancelToken(), diagnostics=False)
    with pytest.raises(InputError, match="nonfinite=repair"):
        registry.get("MedianCut")().compute(ctx, {"image": Image(img), "cube": None},
                                            coerce_params("MedianCut", {"count": 4}))

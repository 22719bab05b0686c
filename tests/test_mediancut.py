"""Median cut and variance cut light sampling: partitions, energy, accuracy on the probes, the node."""

from __future__ import annotations

import math

import numpy as np
import OpenImageIO as oiio
import pytest

from nodeibl.algo import cubemap, irradiance, mediancut
from nodeibl.datatypes import Cube, Image
from nodeibl.errors import InputError
from nodeibl.nodes.mediancut import lights_error
from nodeibl.testing import run_node
from tests.conftest import LATLONG_PROBES, PROBES
from tests.test_sh import small_sun


def load(name: str) -> np.ndarray:
    return oiio.ImageBuf(str(PROBES / f"{name}.hdr")).get_pixels(oiio.FLOAT)[:, :, :3]


def total_power(img: np.ndarray) -> np.ndarray:
    h, w = img.shape[:2]
    return (img.astype(np.float64) * cubemap.latlong_solid_angles(w, h)[..., None]).sum(axis=(0, 1))


def assert_partition(regions: np.ndarray, w: int, h: int) -> None:
    cover = np.zeros((h, w), int)
    for x0, y0, x1, y1 in regions:
        assert 0 <= x0 < x1 <= w and 0 <= y0 < y1 <= h
        cover[y0:y1, x0:x1] += 1
    assert np.all(cover == 1)


@pytest.mark.parametrize("count", [1, 2, 4, 16, 64, 256, 1024])
def test_power_of_two_counts_give_exactly_that_many_regions(count):
    img = load("grace")
    res = mediancut.median_cut(img, count)
    assert len(res.regions) == count
    assert_partition(res.regions, 256, 128)


@pytest.mark.parametrize("count", [3, 5, 100, 4096])
def test_any_count_is_met(count):
    res = mediancut.median_cut(load("pisa"), count)
    assert len(res.regions) == count
    assert_partition(res.regions, 256, 128)


def test_non_power_count_splits_the_brightest_regions():
    img = load("grace")
    four = mediancut.median_cut(img, 4)
    five = mediancut.median_cut(img, 5)
    brightest = tuple(four.regions[int(np.argmax(four.energies))])
    kept = {tuple(r) for r in five.regions}
    assert brightest not in kept and len(kept & {tuple(r) for r in four.regions}) == 3


@pytest.mark.parametrize("name", LATLONG_PROBES)
@pytest.mark.parametrize("method", ["median", "variance"])
def test_energy_is_conserved(name, method):
    img = load(name)
    res = mediancut.median_cut(img, 64, method)
    assert np.allclose(res.colors.sum(axis=0), total_power(img), rtol=1e-3)  # the brief asks 0.1%
    assert np.allclose(res.colors.sum(axis=0), total_power(img), rtol=1e-6)  # exact up to float32 sums
    assert np.allclose(np.linalg.norm(res.directions, axis=1), 1.0)


@pytest.mark.parametrize("name", LATLONG_PROBES)
def test_64_lights_irradiance_vs_exact(name, record_property):
    img = load(name)
    res = mediancut.median_cut(img, 64)
    err = lights_error(img, res.directions, res.colors)
    var = mediancut.median_cut(img, 64, "variance")
    err_v = lights_error(img, var.directions, var.colors)
    record_property("median64_rel_rms", err)
    record_property("variance64_rel_rms", err_v)
    print(f"{name}: 64 lights irradiance relative RMS median {err:.4f} variance {err_v:.4f}")
    assert err < 0.02 and err_v < 0.02


@pytest.mark.parametrize("method", ["median", "variance"])
def test_one_sun_gets_a_light_on_it(method):
    img, power, s = small_sun(256, 0.04)
    img += 0.01  # a dim sky, so the cuts have something else to divide
    res = mediancut.median_cut(img, 16, method)
    k = int(np.argmax(res.colors[:, 0]))
    assert math.acos(min(1.0, float(res.directions[k] @ s))) < 0.04  # the brightest light is on the sun
    on_sun = res.directions @ s > math.cos(0.04 + math.pi / 128)  # within the disc (+ a pixel)
    assert res.colors[on_sun, 0].sum() > 0.9 * power[0]  # lights on the sun carry its power
    u, v = cubemap.direction_to_latlong_uv(s)
    assert res.pixels[k] == pytest.approx([u * 256, v * 128], abs=3.0)


def test_median_cut_halves_the_energy():
    rng = np.random.default_rng(3)
    e = rng.random((16, 32))
    (a, b) = mediancut.cut_regions(e, 2)
    ea, eb = e[a[1]:a[3], a[0]:a[2]].sum(), e[b[1]:b[3], b[0]:b[2]].sum()
    assert a[2] == b[0] and a[1] == 0 and a[3] == 16  # 32 wide at the equator: a vertical cut
    assert abs(ea - eb) <= e[:, a[2] - 1:a[2] + 1].sum(axis=0).max()


def test_longest_side_uses_cos_latitude():
    # a 64x8 polar band is "wide" in pixels but narrow in angle: it must be cut across its rows
    e = np.ones((64, 128))
    e[8:] = 0.0
    t = mediancut._Tables(e, moments=False)
    axis, _ = mediancut._median_cut(t, (0, 0, 16, 8))  # 16 px at latitude ~84 deg: 1.6 px wide
    assert axis == 1
    axis, _ = mediancut._median_cut(t, (0, 28, 16, 36))  # same box at the equator: 16 px wide
    assert axis == 0


def test_variance_cut_matches_brute_force():
    rng = np.random.default_rng(7)
    e = rng.random((12, 20)) ** 4
    t = mediancut._Tables(e, moments=True)
    r = (2, 1, 18, 11)
    s2 = t.cos_lat(r) ** 2

    def var(x0, y0, x1, y1):
        sub = e[y0:y1, x0:x1]
        ys, xs = np.mgrid[y0:y1, x0:x1] + 0.5
        m = sub.sum()
        cx, cy = (sub * xs).sum() / m, (sub * ys).sum() / m
        return (sub * (s2 * (xs - cx) ** 2 + (ys - cy) ** 2)).sum()

    best = min([(max(var(2, 1, x, 11), var(x, 1, 18, 11)), 0, x) for x in range(3, 18)]
               + [(max(var(2, 1, 18, y), var(2, y, 18, 11)), 1, y) for y in range(2, 11)])
    assert mediancut._variance_cut(t, r) == (best[1], best[2])


def test_variance_keeps_two_lights_apart():
    # two equal suns side by side: the variance cut separates them at the first cut
    h, w = 64, 128
    e = np.zeros((h, w))
    e[30:34, 50:54] = 1.0
    e[30:34, 70:74] = 1.0
    a, b = mediancut.cut_regions(e, 2, "variance")
    assert a[2] == b[0] and 54 <= a[2] <= 70


def test_bad_arguments():
    with pytest.raises(ValueError, match="1..4096"):
        mediancut.median_cut(np.ones((8, 16, 3)), 0)
    with pytest.raises(ValueError, match="method"):
        mediancut.median_cut(np.ones((8, 16, 3)), 4, "kmeans")
    with pytest.raises(ValueError, match="RGB"):
        mediancut.median_cut(np.ones((8, 16)), 4)


def test_tiny_map_gives_fewer_regions_not_an_error():
    res = mediancut.median_cut(np.ones((2, 4, 3), np.float32), 64)
    assert len(res.regions) == 8


def test_overlay_draws_borders_and_markers():
    img = load("uffizi")
    res = mediancut.median_cut(img, 8)
    over = mediancut.overlay(img, res.regions, res.pixels, brightness=5.0)
    assert over.shape == img.shape
    x0, y0, x1, y1 = res.regions[3]
    assert np.allclose(over[y0, x0 + 1], [0, 5, 0]) and np.allclose(over[y0 + 1, x0], [0, 5, 0])
    px, py = res.pixels[0].astype(int)
    assert np.allclose(over[py, px], [5, 0, 0])
    drawn = np.zeros(img.shape[:2], bool)
    for x0, y0, x1, y1 in res.regions:
        drawn[y0, x0:x1] = drawn[y0:y1, x0] = drawn[y0:y1, x1 - 1] = drawn[y1 - 1, x0:x1] = True
    for px, py in res.pixels.astype(int):
        drawn[max(0, py - 1):py + 2, max(0, px - 1):px + 2] = True  # markers: 1 px radius at 256 wide
    assert np.array_equal(over[~drawn], img[~drawn])


# ------------------------------------------------------------------------------------ the node


def test_median_cut_node_on_a_probe():
    img = Image(load("wells"))
    out, ctx = run_node("MedianCut", {"image": img}, count=32)
    lights = out["lights"]
    assert len(lights) == 32
    assert np.allclose(lights.colors.sum(axis=0), total_power(img.pixels), rtol=1e-6)
    assert ctx.stats["lights"] == 32 and ctx.stats["energy_ratio"] == pytest.approx([1, 1, 1])
    assert 0 < ctx.stats["irradiance_rel_rms_vs_exact"] < 0.05
    doc = lights.to_json()
    assert set(doc[0]) == {"direction", "color", "pixel", "region"}
    assert out["overlay"].pixels.shape == img.pixels.shape


def test_median_cut_node_on_a_cube():
    cube = Cube(cubemap.latlong_to_cube(load("pisa"), 32, "auto"))
    out, ctx = run_node("MedianCut", {"cube": cube}, count=16, method="variance")
    assert len(out["lights"]) == 16
    assert ctx.stats["resampled_to"] == [128, 64]
    total = (cube.faces * cubemap.texel_solid_angles(32)[..., None]).sum(axis=(0, 1, 2))
    assert np.allclose(out["lights"].colors.sum(axis=0), total, rtol=0.02)  # resampling, not the cut
    e_lights = irradiance.irradiance(out["lights"].directions, out["lights"].colors, cubemap.face_directions(8))
    e_exact = irradiance.exact_cube(cube.faces, 8) * math.pi
    assert irradiance.relative_rms(e_lights, e_exact) < 0.05


def test_median_cut_node_needs_exactly_one_source():
    from nodeibl.registry import get

    node = get("MedianCut")()
    assert node.check({}, set()) and node.check({}, {"cube", "image"}) and not node.check({}, {"image"})
    with pytest.raises(InputError, match="exactly one"):
        run_node("MedianCut", {})

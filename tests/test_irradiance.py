"""Exact irradiance (matrix product over a down-sampled source) and the DiffuseConvolve node."""

from __future__ import annotations

import math

import numpy as np
import OpenImageIO as oiio
import pytest

from nodeibl.algo import cubemap, irradiance
from nodeibl.datatypes import Cube, Image
from nodeibl.errors import InputError
from nodeibl.testing import run_node
from tests.conftest import PROBES
from tests.test_sh import AXIS, latlong_of, small_sun


def load(name: str) -> np.ndarray:
    return oiio.ImageBuf(str(PROBES / f"{name}.hdr")).get_pixels(oiio.FLOAT)[:, :, :3]


def test_uniform_map_gives_e_over_pi_equal_l():
    L = np.array([0.25, 1.0, 3.0], np.float32)
    ll = np.broadcast_to(L, (128, 256, 3)).copy()
    assert np.allclose(irradiance.exact_latlong(ll, 8), L, rtol=1e-4)
    cube = np.broadcast_to(L, (6, 64, 64, 3)).copy()
    assert np.allclose(irradiance.exact_cube(cube, 8), L, rtol=1e-4)


def test_source_keeps_all_energy():
    img = load("grace")
    h, w = img.shape[:2]
    total = (img * cubemap.latlong_solid_angles(w, h)[..., None]).sum(axis=(0, 1))
    for rows in (16, 32, 64, 128):
        _, power = irradiance.latlong_source(img, rows)
        assert np.allclose(power.sum(axis=0), total, rtol=1e-6)
    cube = cubemap.latlong_to_cube(img, 64, "auto")
    ctotal = (cube * cubemap.texel_solid_angles(64)[..., None]).sum(axis=(0, 1, 2))
    _, power = irradiance.cube_source(cube, 16)
    assert np.allclose(power.sum(axis=0), ctotal, rtol=1e-6)


def test_small_sun_is_exact():
    img, power, s = small_sun()
    n = cubemap.face_directions(8)
    want = np.maximum(0.0, n @ s)[..., None] * power / math.pi
    got = irradiance.exact_latlong(img, 8)
    assert np.allclose(got, want, atol=5e-3 * power.max())  # worst where the disc meets the horizon
    assert irradiance.relative_rms(got, want) < 5e-3


def test_cube_and_latlong_sources_agree():
    img = latlong_of(lambda d: np.stack([1 + d[..., 0], 2 + d[..., 1] * d[..., 2], np.exp(d @ AXIS)], -1))
    cube = cubemap.latlong_to_cube(img, 64)
    a = irradiance.exact_latlong(img, 8)
    b = irradiance.exact_cube(cube, 8)
    assert irradiance.relative_rms(b, a) < 2e-3


def test_downsampled_source_is_close_to_full_resolution():
    img = load("ennis")
    h, w = img.shape[:2]
    out = cubemap.face_directions(8)
    full = irradiance.irradiance(cubemap.latlong_directions(w, h).reshape(-1, 3),
                                 (img * cubemap.latlong_solid_angles(w, h)[..., None]).reshape(-1, 3), out)
    low = irradiance.irradiance(*irradiance.latlong_source(img, 64), out)
    assert irradiance.relative_rms(low, full) < 2e-3  # energy centroids keep the sun where it is


def test_chunking_does_not_change_the_result():
    d, p = irradiance.latlong_source(load("pisa"), 16)
    out = cubemap.face_directions(4)
    assert np.allclose(irradiance.irradiance(d, p, out, chunk_bytes=4096), irradiance.irradiance(d, p, out),
                       rtol=1e-6)


def test_awkward_sizes_still_work():
    L = np.float32(2.0)
    odd_ll = np.full((125, 250, 3), L, np.float32)  # 125 rows: no divisor near 64
    assert np.allclose(irradiance.exact_latlong(odd_ll, 4, 64), L, rtol=1e-3)
    odd_cube = np.full((6, 37, 37, 3), L, np.float32)  # prime face size
    d, _ = irradiance.cube_source(odd_cube, 16)
    assert len(d) == 6 * 16 * 16
    assert np.allclose(irradiance.exact_cube(odd_cube, 4, 16), L, rtol=1e-3)


def test_relative_rms():
    a = np.ones((4, 3))
    assert irradiance.relative_rms(a, a) == 0.0
    assert irradiance.relative_rms(1.1 * a, a) == pytest.approx(0.1)


# ------------------------------------------------------------------------------------ the node


def test_diffuse_convolve_needs_exactly_one_source():
    from nodeibl.registry import get

    node = get("DiffuseConvolve")()
    assert node.check({}, set()) and node.check({}, {"cube", "image"})
    assert node.check({}, {"image"}) == [] and node.check({}, {"cube"}) == []
    img = Image(np.ones((8, 16, 3), np.float32))
    cube = Cube(np.ones((6, 4, 4, 3), np.float32))
    with pytest.raises(InputError, match="exactly one"):
        run_node("DiffuseConvolve", {"image": img, "cube": cube})
    with pytest.raises(InputError, match="neither"):
        run_node("DiffuseConvolve", {})


@pytest.mark.parametrize("method", ["sh9", "exact"])
def test_diffuse_convolve_uniform(method):
    L = np.array([0.5, 1.0, 2.0], np.float32)
    for inputs in ({"image": Image(np.broadcast_to(L, (32, 64, 3)).copy())},
                   {"cube": Cube(np.broadcast_to(L, (6, 16, 16, 3)).copy())}):
        out, ctx = run_node("DiffuseConvolve", inputs, method=method, size=4)
        assert out["irradiance"].faces.shape == (6, 4, 4, 3)
        assert np.allclose(out["irradiance"].faces, L, rtol=2e-3)
        assert out["sh"].coefficients[0] == pytest.approx(math.sqrt(4 * math.pi) * L, rel=2e-3)
        assert ctx.stats["method"] == method


def test_diffuse_convolve_stats_on_a_probe():
    img = Image(load("uffizi"))
    out, ctx = run_node("DiffuseConvolve", {"image": img}, method="sh9", size=16)
    err = ctx.stats["sh9_rel_rms_vs_exact"]
    assert 0.001 < err < 0.08
    assert ctx.stats["sh_negative"] is False and ctx.stats["sh_min_irradiance_over_pi"] > 0
    ex, ctx2 = run_node("DiffuseConvolve", {"image": img}, method="exact", size=16)
    full = irradiance.relative_rms(out["irradiance"].faces, ex["irradiance"].faces,
                                   cubemap.texel_solid_angles(16))
    assert abs(full - err) < 0.02  # the cheap low-resolution check tells the truth
    assert ctx2.stats["exact_source_texels"] == 128 * 64


def test_diffuse_convolve_flags_negative_sh():
    img, _, _ = small_sun(64, 0.1)  # a lone sun: SH9 rings below zero on the far side
    out, ctx = run_node("DiffuseConvolve", {"image": Image(img)}, size=8)
    assert ctx.stats["sh_negative"] is True and ctx.stats["sh_min_irradiance_over_pi"] < 0
    assert any("negative" in m for m in ctx.messages)

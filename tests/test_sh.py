"""SH9 projection and irradiance (Ramamoorthi & Hanrahan 2001) against closed forms and `exact`."""

from __future__ import annotations

import json
import math

import numpy as np
import OpenImageIO as oiio
import pytest

from nodeibl.algo import cubemap, irradiance, sh
from tests.conftest import LATLONG_PROBES, PROBES


def load(name: str) -> np.ndarray:
    return oiio.ImageBuf(str(PROBES / f"{name}.hdr")).get_pixels(oiio.FLOAT)[:, :, :3]


def latlong_of(fn, width: int = 256) -> np.ndarray:
    d = cubemap.latlong_directions(width, width // 2)
    return np.asarray(fn(d), dtype=np.float32)


AXIS = np.array([0.48, 0.6, -0.64])  # unit


def test_basis_is_orthonormal():
    # project every basis function: the Gram matrix must be the identity
    h = 256
    d = cubemap.latlong_directions(2 * h, h)
    g = sh.project_latlong(sh.basis(d).astype(np.float64))
    assert np.allclose(g, np.eye(9), atol=1e-4)  # basis sampled at pixel centres: O(1/H^2)


def test_basis_constants_are_rh2001():
    y = sh.basis(np.array([0.0, 0.0, 1.0]))
    assert y[0] == pytest.approx(0.282095, abs=1e-6)
    assert y[2] == pytest.approx(0.488603, abs=1e-6)
    assert y[6] == pytest.approx(2 * 0.315392, abs=1e-6)
    y = sh.basis(np.array([1.0, 1.0, 0.0]) / math.sqrt(2))
    assert y[4] == pytest.approx(1.092548 / 2, abs=1e-6)
    assert y[8] == pytest.approx(0.0, abs=1e-12)


def test_uniform_radiance_gives_pi_l():
    L = np.array([0.5, 1.0, 2.0])
    img = np.broadcast_to(L.astype(np.float32), (64, 128, 3)).copy()
    c = sh.project_latlong(img)
    assert np.allclose(c[0], math.sqrt(4 * math.pi) * L, rtol=1e-6)
    assert np.abs(c[1:]).max() < 1e-5
    dirs = cubemap.face_directions(8)
    assert np.allclose(sh.irradiance(c, dirs), math.pi * L, rtol=1e-5)  # white Lambertian: E = pi L
    assert np.allclose(sh.irradiance_cube(c, 8), L, rtol=1e-5)  # stored as E / pi
    cube = np.broadcast_to(L.astype(np.float32), (6, 16, 16, 3))
    assert np.allclose(sh.irradiance(sh.project_cube(cube), dirs), math.pi * L, rtol=1e-3)


def test_separable_latlong_projection_matches_direct_sum():
    img = load("uffizi")
    h, w = img.shape[:2]
    direct = sh.project(cubemap.latlong_directions(w, h), img, cubemap.latlong_solid_angles(w, h))
    assert np.allclose(sh.project_latlong(img), direct, atol=1e-3 * np.abs(direct).max())


def test_cube_and_latlong_projections_agree_on_a_smooth_map():
    img = latlong_of(lambda d: np.stack([1 + d[..., 0], 2 + d[..., 1] * d[..., 2], 1 + d[..., 2] ** 2], -1))
    cube = cubemap.latlong_to_cube(img, 64)
    assert np.allclose(sh.project_cube(cube), sh.project_latlong(img), atol=5e-3)


def test_linear_radiance_is_exact():
    # L = 1 + w.a is band-limited to l <= 1: E(n) = pi + (2 pi / 3) n.a, both for sh9 and exact
    img = latlong_of(lambda d: np.repeat((1.0 + d @ AXIS)[..., None], 3, -1))
    n = cubemap.face_directions(8)
    want = math.pi + 2 * math.pi / 3 * (n @ AXIS)
    assert np.allclose(sh.irradiance(sh.project_latlong(img), n)[..., 0], want, atol=1e-4)
    ex = irradiance.exact_latlong(img, 8)[..., 0] * math.pi
    assert np.allclose(ex, want, atol=2e-3)


def test_cosine_lobe_matches_funk_hecke_closed_form():
    # L = max(0, w.a): its SH9 irradiance is pi/4 + (pi/3) cos g + (5 pi/64) P2(cos g) (Funk-Hecke with
    # A_l), the exact irradiance is (2/3)((pi - g) cos g + sin g)
    img = latlong_of(lambda d: np.repeat(np.maximum(0.0, d @ AXIS)[..., None], 3, -1), 512)
    n = cubemap.face_directions(8)
    cg = np.clip(n @ AXIS, -1, 1)
    g = np.arccos(cg)
    sh9 = math.pi / 4 + math.pi / 3 * cg + 5 * math.pi / 64 * (3 * cg * cg - 1) / 2
    assert np.allclose(sh.irradiance(sh.project_latlong(img), n)[..., 0], sh9, atol=1e-3)
    exact = 2.0 / 3.0 * ((math.pi - g) * cg + np.sin(g))
    assert np.allclose(irradiance.exact_latlong(img, 8)[..., 0] * math.pi, exact, atol=3e-3)
    err = irradiance.relative_rms(sh9, exact)
    assert 0.002 < err < 0.05  # the known SH9 truncation error of a clamped cosine lobe


def small_sun(width: int = 256, radius: float = 0.05,
              value: float = 1000.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Black map with a disc of `value` around AXIS; returns (image, power per channel, centroid)."""
    h = width // 2
    d = cubemap.latlong_directions(width, h)
    disc = (d @ AXIS) > math.cos(radius)
    img = np.zeros((h, width, 3), np.float32)
    img[disc] = (value, 0.5 * value, 0.25 * value)
    dw = cubemap.latlong_solid_angles(width, h)
    power = (img * dw[..., None]).sum(axis=(0, 1))
    c = (d * (dw * disc)[..., None]).sum(axis=(0, 1))
    return img, power, c / np.linalg.norm(c)


def test_small_sun_sh9_matches_delta_closed_form():
    img, power, s = small_sun()
    n = cubemap.face_directions(8)
    t = n @ s
    p = [np.ones_like(t), t, (3 * t * t - 1) / 2]
    k = sum(sh.A_L[l] * (2 * l + 1) / (4 * math.pi) * p[l] for l in range(3))  # SH9 of a delta
    want = k[..., None] * power
    got = sh.irradiance(sh.project_latlong(img), n)
    assert np.allclose(got, want, atol=5e-3 * power.max())
    exact = np.maximum(0.0, t)[..., None] * power
    assert irradiance.relative_rms(got, exact) > 0.05  # SH9 rings on a sun: why `exact` exists


@pytest.mark.parametrize("name", LATLONG_PROBES)
def test_sh9_vs_exact_on_probes(name, record_property):
    img = load(name)
    n = cubemap.face_directions(16)
    dw = cubemap.texel_solid_angles(16)
    exact = irradiance.exact_latlong(img, 16)
    err = irradiance.relative_rms(sh.irradiance_cube(sh.project_latlong(img), 16), exact, dw)
    record_property("sh9_rel_rms", err)
    print(f"{name}: sh9 vs exact relative RMS {err:.4f}")
    assert err < 0.08
    # SH9 can ring below zero (ennis's bright window does); the value is what the node reports
    low = sh.irradiance(sh.project_latlong(img), n).min()
    record_property("sh9_min_irradiance", float(low))
    assert low > -0.1 * exact.mean() * math.pi


def test_sh_to_json():
    c = np.arange(27, dtype=float).reshape(9, 3)
    doc = sh.sh_to_json(c)
    assert set(doc) == {"coefficients", "order", "normalisation", "axes"}
    assert doc["coefficients"][4] == [12.0, 13.0, 14.0]
    assert doc["order"] == ["L00", "L1-1", "L10", "L11", "L2-2", "L2-1", "L20", "L21", "L22"]
    assert "0.282095" in doc["normalisation"] and "+Y up" in doc["axes"]
    assert json.loads(json.dumps(doc)) == doc
    with pytest.raises(ValueError, match="9, 3"):
        sh.sh_to_json(np.zeros((4, 3)))

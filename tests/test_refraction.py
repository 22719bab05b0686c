"""Two-interface refraction for closed meshes: GL against the numpy reference, the model's limits, and
against the path tracer (which refracts through every interface exactly)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from nodeibl.algo import material as mat
from nodeibl.algo import render_gl as rg
from nodeibl.algo import render_ref as rr
from nodeibl.algo import shapes
from nodeibl.algo.cubemap import sample_cube

sys.path.insert(0, str(Path(__file__).parent))
from test_render import CAM, ENV, SIZE, SPHERE, obj, rel_rms, settings  # noqa: E402


def env(d):
    return sample_cube(ENV.faces, d)[..., :3].astype(np.float64)


@pytest.mark.parametrize("shader", ["refraction", "chromatic_dispersion"])
@pytest.mark.parametrize("interfaces", ["one", "two"])
def test_gl_matches_reference(shader, interfaces):
    o = obj(shader, fresnel="dielectric", interfaces=interfaces)
    gl = rg.render_scene([o], ENV, None, settings())
    ref = rr.render_reference([rr.Sphere((0, 0, 0), 1.0, o)], CAM, SIZE, SIZE, background=ENV)
    on = ref[..., 3] == 1
    assert rel_rms(gl[on][:, :3], ref[on][:, :3]) < 0.01


def test_two_interfaces_differ_from_one():
    one, two = (rg.render_scene([obj("refraction", interfaces=k)], ENV, None, settings()) for k in ("one", "two"))
    on = one[..., 3] == 1
    assert rel_rms(two[on][:, :3], one[on][:, :3]) > 0.1  # a glass ball shows the world inverted


def test_exit_radiance_limits():
    t = np.array([[0.0, 0.0, 1.0], [0.0, 0.6, 0.8]])
    n = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    # matched index: the ray leaves unbent and nothing is reflected
    assert np.allclose(mat.exit_radiance(env, t, n, 1.0), env(t))
    # head-on exit from glass: 4 % reflected back inside, bouncing along the axis: 0.96 leaves forward,
    # 0.04 * 0.96 backward at the next hit, 0.04^2 * 0.96 forward, and the rest, 0.04^3, backward
    out = mat.exit_radiance(env, t[:1], n[:1], 1 / 1.5)
    f = 0.04
    assert np.allclose(out, (1 - f + f * f * (1 - f)) * env(t[:1]) + (f * (1 - f) + f**3) * env(-t[:1]), atol=1e-6)
    # one bounce followed: what reflects leaves at the next hit, straight back
    assert np.allclose(mat.exit_radiance(env, t[:1], n[:1], 1 / 1.5, bounces=1),
                       0.96 * env(t[:1]) + 0.04 * env(-t[:1]), atol=1e-6)
    # past the critical angle (sin 0.6 * 1.5 = 0.9 < 1 is inside; 0.8 * 1.5 > 1 is not): no sphere there,
    # the light is trapped and shows the environment's mean (test_glass_meshes.py)
    tir = np.array([[0.0, 0.8, 0.6]])
    assert np.allclose(mat.exit_radiance(env, tir, n[:1], 1 / 1.5), mat.mean_radiance(env))
    # normal given inward is flipped: the same result
    assert np.allclose(mat.exit_radiance(env, t, -n, 1 / 1.5), mat.exit_radiance(env, t, n, 1 / 1.5))


def _sphere_series(b: float, eta: float, env) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t1, n2, exact light leaving a unit sphere through the far side and every internal bounce) for the
    ray along -z hitting it at x = b: the exit after k internal reflections deviates from the incoming
    ray by D_k = 2 (i - t) + k (pi - 2 t) (Descartes's rainbow formula) and carries (1 - F) F^k."""
    ti, tt = np.arcsin(b), np.arcsin(eta * b)
    p = np.array([[b, 0.0, np.sqrt(1 - b * b)]])
    t1 = mat.refract(np.array([[0.0, 0.0, -1.0]]), p, eta)
    n2 = p - 2 * np.sum(p * t1) * t1
    f = float(mat.dielectric_fresnel(np.array(np.cos(ti)), eta))
    k = np.arange(2000)
    dev = 2 * (ti - tt) + k * (np.pi - 2 * tt)
    out = np.stack([-np.sin(dev), np.zeros_like(dev), -np.cos(dev)], -1)
    return t1, n2, (((1 - f) * f**k)[:, None] * env(out)).sum(axis=0)


@pytest.mark.parametrize("b, tol", [(0.5, 0.005), (0.9, 0.005), (0.99, 0.1)])
def test_exit_radiance_follows_a_spheres_internal_bounces(b, tol):
    """Towards the rim most light leaves after internal bounces; the seed model (one bounce, leaving
    along the inward R2, a direction the sphere never shows there) is 34-96 % off on this sky."""
    a = np.array([1.0, 0.3, 0.5]) / np.linalg.norm([1.0, 0.3, 0.5])

    def sky(d):
        return np.exp(4.0 * (d @ a))[..., None] * np.ones(3)

    t1, n2, exact = _sphere_series(b, 1 / 1.5, sky)
    assert abs(mat.exit_radiance(sky, t1, n2, 1 / 1.5)[0, 0] / exact[0] - 1) < tol
    f2 = float(mat.dielectric_fresnel(np.array(np.sum(t1 * n2)), 1.5))
    seed = (1 - f2) * sky(mat.refract(t1, -n2, 1.5)) + f2 * sky(mat.reflect(t1, -n2))
    assert abs(seed[0, 0] / exact[0] - 1) > 0.3


def test_gl_rim_matches_reference():
    """The pixels near the silhouette, where the internal bounces carry most of the light."""
    o = obj("refraction", fresnel="dielectric", eta=1 / 1.5)
    gl = rg.render_scene([o], ENV, None, settings())
    ref = rr.render_reference([rr.Sphere((0, 0, 0), 1.0, o)], CAM, SIZE, SIZE, background=ENV)
    d = CAM.ray_directions(SIZE, SIZE, (0.5, 0.5))
    oc = CAM.eye
    b = np.sqrt(np.maximum(np.sum(oc * oc) - (d @ oc) ** 2, 0.0))  # each ray's distance from the centre
    rim = (ref[..., 3] == 1) & (b > 0.8)
    assert rim.sum() > 100
    assert rel_rms(gl[rim][:, :3], ref[rim][:, :3]) < 0.02


def test_open_meshes_keep_one_interface():
    teapot = shapes.make("teapot", 4)
    assert not rg.watertight(teapot.positions, teapot.indices)
    assert rg.watertight(SPHERE.positions, SPHERE.indices)  # its seam and poles weld shut
    cube = shapes.make("cube")
    assert rg.watertight(cube.positions, cube.indices)  # split normals, welded positions
    inward = SPHERE.indices[:, ::-1]
    assert not rg.watertight(SPHERE.positions, inward)


def test_eta_one_still_vanishes_through_both():
    o = obj("refraction", fresnel="dielectric", eta=1.0)
    gl = rg.render_scene([o], ENV, None, settings())
    sky = rg.render_scene([], ENV, None, settings())
    on = gl[..., 3] == 1
    assert rel_rms(gl[on][:, :3], sky[on][:, :3]) < 0.01


def test_closer_to_the_path_tracer_than_one_interface():
    """The committed comparison in miniature (docs/accuracy.md has the full one): a glass ball in a smooth
    environment, 32^2 at 64 spp against Mitsuba's smooth dielectric."""
    pytest.importorskip("mitsuba")
    from nodeibl.algo import compare as cmp
    from nodeibl.algo import pathtrace as pt

    size = 32
    glass = {k: obj("refraction", fresnel="dielectric", eta=1 / 1.5, interfaces=k) for k in ("one", "two")}
    truth, _ = pt.path_trace([glass["two"]], ENV, ENV, pt.TraceSettings(size, size, CAM, spp=64, max_depth=16))
    stats = {}
    for k, o in glass.items():
        big = rg.render_scene([o], ENV, None, settings(width=4 * size, height=4 * size))
        rt = big.reshape(size, 4, size, 4, 4).mean(axis=(1, 3))
        stats[k] = cmp.compare(rt, truth)[1]
    # with the internal bounces 0.995 and 7 % (64 spp of noise in it); one bounce leaving along R2: 0.947, 9 %
    assert abs(stats["two"]["luminance_ratio"] - 1) < 0.03
    assert stats["two"]["rms"] < 0.08
    assert stats["two"]["rms"] < 0.5 * stats["one"]["rms"]

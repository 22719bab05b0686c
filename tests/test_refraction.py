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
    # head-on exit from glass: 4 % reflected back inside (taken as leaving along R2)
    out = mat.exit_radiance(env, t[:1], n[:1], 1 / 1.5)
    assert np.allclose(out, 0.96 * env(t[:1]) + 0.04 * env(-t[:1]), atol=1e-6)
    # past the critical angle (sin 0.6 * 1.5 = 0.9 < 1 is inside; 0.8 * 1.5 > 1 is not): all reflected
    tir = np.array([[0.0, 0.8, 0.6]])
    assert np.allclose(mat.exit_radiance(env, tir, n[:1], 1 / 1.5), env(np.array([[0.0, 0.8, -0.6]])))
    # normal given inward is flipped: the same result
    assert np.allclose(mat.exit_radiance(env, t, -n, 1 / 1.5), mat.exit_radiance(env, t, n, 1 / 1.5))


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
    assert abs(stats["two"]["luminance_ratio"] - 1) < 0.15
    assert stats["two"]["rms"] < 0.30
    assert stats["two"]["rms"] < 0.5 * stats["one"]["rms"]

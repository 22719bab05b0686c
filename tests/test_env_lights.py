"""pbr's env lights (env_lights.py), visible-normal sampling (pbr_vndf.py) and the brute-force integrator
(ggx_truth.py): numbers checked against independent integrals, GL against the numpy reference."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from nodeibl.algo import env_lights as el
from nodeibl.algo import ggx_truth as gt
from nodeibl.algo import material as mat
from nodeibl.algo import pbr_vndf, specular
from nodeibl.algo import render_gl as rg
from nodeibl.algo import render_ref as rr
from nodeibl.algo.camera import OrbitCamera
from nodeibl.algo.cubemap import face_directions, texel_solid_angles
from nodeibl.datatypes import Cube

sys.path.insert(0, str(Path(__file__).parent))
from test_render import CAM, IRR, SIZE, SPHERE, rel_rms, settings  # noqa: E402

SUN = np.array([0.3, 0.8, -0.52]) / np.linalg.norm([0.3, 0.8, -0.52])


def sun_env(size: int = 32) -> Cube:
    """A dim gradient plus a small sun ~200x brighter: the case the lights exist for."""
    d = face_directions(size)
    sun = np.exp((d @ SUN - 1.0) / 0.002)[..., None]
    return Cube(((0.3 + 0.2 * d) + 200.0 * sun * np.array([1.0, 0.9, 0.8])).astype(np.float32))


def _energy(faces: np.ndarray) -> np.ndarray:
    return (faces[..., :3].astype(np.float64) * texel_solid_angles(faces.shape[1])[..., None]).sum(axis=(0, 1, 2))


def test_extract_keeps_the_energy_and_finds_the_sun():
    env = sun_env()
    dirs, energies, residual = el.extract(env.faces, 16)
    assert 1 <= len(dirs) <= 16
    assert np.allclose(_energy(residual) + energies.sum(axis=0), _energy(env.faces), rtol=1e-5)
    assert float(dirs[0] @ SUN) > 0.999  # the strongest light sits on the sun
    y = residual[..., :3] @ el.LUMINANCE
    # what is left has a small dynamic range (the sun's faint rim, below MIN_SHARE, stays in it)
    assert y.max() < 0.05 * (env.faces[..., :3] @ el.LUMINANCE).max()
    none, _, same = el.extract(np.full((6, 8, 8, 3), 2.0, np.float32), 16)
    assert len(none) == 0 and np.array_equal(same, np.full((6, 8, 8, 3), 2.0, np.float32))


def test_ggx_light_integrates_to_the_dfg_energy():
    """A uniform white environment as texel-sized lights: sum f (n.l) dw is the DFG table's A + B."""
    n = 96
    d = face_directions(n).reshape(-1, 3)
    dw = texel_solid_angles(n).reshape(-1)
    for nov, r in ((0.9, 0.5), (0.5, 0.6), (0.7, 0.8)):
        v = np.array([np.sqrt(1 - nov * nov), 0.0, nov])
        f = el.ggx_light(np.broadcast_to([0.0, 0.0, 1.0], d.shape), np.broadcast_to(v, d.shape), d,
                         np.ones(3), r)[:, 0]
        ab = mat.sample_2d(mat.brdf_lut(), np.array([nov]), np.array([r]))[0]
        assert float((f * dw).sum()) == pytest.approx(float(ab.sum()), rel=0.02)


def test_prefilter_kernel_predicts_the_prefiltered_sun():
    """What a light adds to a prefiltered level (the kernel) against SpecularConvolve's numpy prefilter."""
    env = sun_env(64)
    dirs, energies, residual = el.extract(env.faces, 16)
    levels, rough = specular.prefilter(env.faces, 32, 3, 256)
    res_levels, _ = specular.prefilter(residual, 32, 3, 256)
    r = face_directions(levels[2].shape[1]).reshape(-1, 3)
    near = r @ SUN > 0.9
    full = levels[2].reshape(-1, 3)[near].astype(np.float64)
    rest = res_levels[2].reshape(-1, 3)[near].astype(np.float64)
    consts = el.kernel_constants(rough, 2, 2)
    left = el.take_out(full, r[near], dirs, energies, consts, 0.0)
    assert rel_rms(left, rest) < 0.1  # the sun is taken out of the read ...
    assert rel_rms(full, rest) > 1.0  # ... where it dominated it


def test_vndf_estimator_is_the_dfg_energy():
    """E[G2 / G1(v)] over visible normals is the directional albedo the DFG table holds (F = 1)."""
    q = pbr_vndf.sample_table(4096).astype(np.float64)
    for nov, r in ((0.95, 0.3), (0.3, 0.6)):
        alpha = r * r
        v = np.array([[np.sqrt(1 - nov * nov), 0.0, nov]])
        tot = 0.0
        for row in q:
            h = pbr_vndf.vndf(v, alpha, row, np.zeros((1, 2)))
            l_ = 2 * (v * h).sum(-1, keepdims=True) * h - v
            if l_[0, 2] > 0:
                tot += float(gt.smith_g2_correlated(np.array(nov), l_[0, 2], alpha) / gt.smith_g1(np.array(nov), alpha))
        ab = mat.sample_2d(mat.brdf_lut(), np.array([nov]), np.array([r]))[0]
        assert tot / len(q) == pytest.approx(float(ab.sum()), rel=0.01)


def test_pixel_shift_spreads_and_repeats():
    y, x = np.mgrid[0:32, 0:32]
    s = pbr_vndf.pixel_shift(x, y)
    assert s.shape == (32, 32, 2) and s.min() >= 0 and s.max() < 1
    assert np.array_equal(s, pbr_vndf.pixel_shift(x, y))
    assert abs(float(s.mean()) - 0.5) < 0.05 and len(np.unique(s[..., 0])) > 1000


def test_integrator_separable_is_darker_than_correlated():
    """ggx_truth: a uniform environment gives each pixel the lobe's directional albedo: ~the DFG table's
    with the height-correlated G, a little less with Mitsuba's separable G (most at grazing views)."""
    cube = np.full((6, 8, 8, 3), 1.0, np.float32)
    cam = OrbitCamera(0.0, 0.0, 3.0, 45.0)
    cor = gt.render_sphere(cube, cam, 12, 0.6, samples=256, g="correlated")
    sep = gt.render_sphere(cube, cam, 12, 0.6, samples=256, g="separable")
    on = cor[..., 3] == 1
    centre = cor[6, 6, 0]
    ab = mat.sample_2d(mat.brdf_lut(), np.array([1.0]), np.array([0.6]))[0]
    assert centre == pytest.approx(float(ab.sum()), rel=0.02)
    assert np.all(sep[on][:, 0] <= cor[on][:, 0] + 1e-9)
    assert float((cor[on][:, 0] / sep[on][:, 0]).max()) > 1.01  # 12 px: the rim pixels are not grazing


@pytest.mark.parametrize("quality", ["realtime", "accurate"])
def test_gl_matches_reference_with_lights(quality):
    env = sun_env()
    levels, rough = specular.prefilter(env.faces, 32, 4, 64)
    pre = Cube(levels[0], mips=tuple(levels[1:]), roughness=tuple(rough))
    from nodeibl.datatypes import Object

    def obj(**kw):
        return Object(SPHERE, "pbr", {**mat.DEFAULTS, "metallic": 1.0, "roughness": 0.45, "quality": quality, **kw},
                      specular=env, diffuse=IRR, prefiltered=pre)

    o = obj()
    gl = rg.render_scene([o], env, None, settings())
    ref = rr.render_reference([rr.Sphere((0, 0, 0), 1.0, o)], CAM, SIZE, SIZE, background=env)
    on = ref[..., 3] == 1
    assert rel_rms(gl[on][:, :3], ref[on][:, :3]) < 0.01
    off = rg.render_scene([obj(env_lights=0)], env, None, settings())
    assert rel_rms(off[on][:, :3], gl[on][:, :3]) > 0.02  # the lights change the picture


def test_residual_prefilter_is_the_residual_at_the_roughness():
    """Realtime's own level: the residual (source less the lights) GGX-prefiltered at exactly the material's
    roughness, against the brute-force integral; None where the chain path stays; cached."""
    env = sun_env()
    levels, rough = specular.prefilter(env.faces, 32, 4, 64)
    pre = Cube(levels[0], mips=tuple(levels[1:]), roughness=tuple(rough))
    dirs, energies, level = el.residual_prefilter(pre, 64, 0.45)
    d0, e0, residual = el.extract(levels[0], 64, el.THRESHOLD_OWN, min_share=el.MIN_SHARE_OWN)
    assert np.allclose(dirs, d0) and np.allclose(energies, e0)
    assert level.shape[1] == levels[1].shape[1]  # the size of the chain's level below 0.45 (1/3)
    want = specular.prefilter_reference(residual[..., :3], face_directions(level.shape[1]), 0.45)
    got = level[..., :3].reshape(-1, 3)
    assert float(np.abs(got - want).max() / want.max()) < 0.03
    assert float(np.abs(got.mean(0) - want.mean(0)).max() / want.mean()) < 0.01
    # the residual has no sun left: its level is far darker than the chain's near the sun
    i = int(np.argmax(face_directions(level.shape[1]).reshape(-1, 3) @ SUN))
    assert got[i, 0] < 0.2 * rr.sample_cube(levels[1], SUN[None])[0, 0]
    assert el.residual_prefilter(pre, 64, 0.45)[2] is level  # cached
    assert el.residual_prefilter(pre, 64, 0.1) is None  # under level 1: the lights fade (`realtime_lights`)
    assert el.residual_prefilter(pre, 0, 0.45) is None


def test_residual_prefilter_on_the_gpu_equals_numpy():
    """RenderToFBO prefilters the residual with the GPU pass (a roughness drag must not cost a numpy
    prefilter a move); it takes the same samples and lods as numpy's, so the levels agree closely."""
    from nodeibl.gl import gl_context

    env = sun_env()
    levels, rough = specular.prefilter(env.faces, 32, 4, 64)
    pre = Cube(levels[0], mips=tuple(levels[1:]), roughness=tuple(rough))
    el._RESIDUAL_CACHE.clear()
    want = el.residual_prefilter(pre, 64, 0.55)[2]
    el._RESIDUAL_CACHE.clear()
    got = el.residual_prefilter(pre, 64, 0.55, gl_context())[2]
    el._RESIDUAL_CACHE.clear()
    assert got.shape == want.shape and got is not want
    assert float(np.abs(got - want).max() / np.abs(want).max()) < 1e-4


def test_lights_fade_out_toward_a_mirror():
    """Between the unfiltered level 0 and level 1 only the blend's filtered share becomes lights (a mirror
    level keeps its sun texels): at roughness 0 the lights change nothing, at 0.1 GL still equals numpy."""
    env = sun_env()
    levels, rough = specular.prefilter(env.faces, 32, 4, 64)
    pre = Cube(levels[0], mips=tuple(levels[1:]), roughness=tuple(rough))
    from nodeibl.datatypes import Object

    def obj(r, **kw):
        return Object(SPHERE, "pbr", {**mat.DEFAULTS, "metallic": 1.0, "roughness": r, **kw},
                      specular=env, diffuse=IRR, prefiltered=pre)

    assert el.realtime_lights(pre, 64, 0.0) is None
    assert el.realtime_lights(pre, 64, 0.1)[3] == pytest.approx(0.3)  # 0.1 of the way to level 1's 1/3
    on_ = rg.render_scene([obj(0.0)], env, None, settings())
    off = rg.render_scene([obj(0.0, env_lights=0)], env, None, settings())
    assert np.array_equal(on_, off)
    o = obj(0.1)
    gl = rg.render_scene([o], env, None, settings())
    ref = rr.render_reference([rr.Sphere((0, 0, 0), 1.0, o)], CAM, SIZE, SIZE, background=env)
    m = ref[..., 3] == 1
    # a 0.01-alpha highlight of a tiny sun: the mesh's interpolated normals against numpy's exact ones move
    # a few pixels (that holds without lights as well), so the bound is on the 95th percentile
    err = np.abs(gl[m][:, :3] - ref[m][:, :3]).sum(-1) / ref[m][:, :3].sum(-1)
    assert np.percentile(err, 95) < 0.01 and np.median(err) < 0.002
    assert len(el.accurate_lights(env.faces, 64, 0.1)[0]) == 0  # accurate: the samples see a near-mirror's sun
    assert len(el.accurate_lights(env.faces, 64, 0.3)[0]) > 0


def test_residual_level_size_follows_the_lobe():
    """The residual's own level is the chain's level below the roughness, capped at the power of two whose
    face-centre texel is r / 8 radians: a 256^2 chain's r 0.3 level is 64^2 (as a 128^2 chain's), not 128^2;
    on a 128^2 six-level chain (where the accuracy figures are measured) the cap never bites."""
    assert [el.residual_size(1024, r) for r in (0.2, 0.3, 0.4, 0.6, 0.8, 1.0)] == [128, 64, 64, 32, 32, 16]
    assert el.residual_size(16, 0.3) == 16 and el.residual_size(1, 0.9) == 1  # never above the chain's level
    for r in (0.2, 0.3, 0.45, 0.6, 0.9):
        n = el.residual_size(4096, r)
        assert 2 / n <= el.RESIDUAL_PITCH * r < 4 / n  # the smallest power of two that holds
    rough = specular.level_roughness(6)
    for r in np.linspace(0.201, 1.0, 80):
        lo = mat.prefilter_levels(rough, 6, float(r))[0]
        assert el.residual_size(128 >> lo, float(r)) == 128 >> lo
    from nodeibl.gl import gl_context

    env = sun_env(256)  # a 256^2 chain (only level 0 and the sizes are read)
    pre = Cube(env.faces, mips=tuple(np.zeros((6, 256 >> i, 256 >> i, 3), np.float32) for i in range(1, 6)),
               roughness=tuple(specular.level_roughness(6)))
    el._RESIDUAL_CACHE.clear()
    level = el.residual_prefilter(pre, 64, 0.3, gl_context())[2]
    el._RESIDUAL_CACHE.clear()
    assert level.shape == (6, 64, 64, 3) and pre.level_size(1) == 128

"""PathTrace (Mitsuba 3) against the numpy reference renderer and closed forms; tiny images, few spp."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from nodeibl.algo import irradiance as irr
from nodeibl.algo import material as mat
from nodeibl.algo import pathtrace as pt
from nodeibl.algo import render_ref as rr
from nodeibl.algo.camera import OrbitCamera
from nodeibl.context import CancelToken, ComputeContext
from nodeibl.datatypes import Cube, Object
from nodeibl.errors import Cancelled, InputError
from nodeibl.registry import get
from nodeibl.testing import coerce_params, run_node

sys.path.insert(0, str(Path(__file__).parent))
from test_render import smooth_env, uniform_cube, uv_sphere  # noqa: E402

pytest.importorskip("mitsuba")  # in the dev extra; skipped only where someone installed without it

ENV = smooth_env(32)
IRR = Cube(irr.exact_cube(ENV.faces, 16, 32).astype(np.float32))
SPHERE = uv_sphere(rings=64)
CAM = OrbitCamera(yaw=30.0, pitch=10.0, distance=3.0, fov=45.0)


def make(shader: str, mesh=SPHERE, **material) -> Object:
    return Object(mesh, shader, {**mat.DEFAULTS, **material}, specular=ENV, diffuse=IRR)


def trace(objects, w=32, h=32, spp=16, background=ENV, env=ENV, **kw) -> np.ndarray:
    s = pt.TraceSettings(width=w, height=h, camera=kw.pop("camera", CAM), spp=spp, **kw)
    return pt.path_trace(objects, background, env, s)[0]


def reference(o: Object, w=32, h=32, camera=CAM) -> np.ndarray:
    return rr.render_reference([rr.Sphere((0, 0, 0), 1.0, o)], camera, w, h, background=ENV, supersample=4)


def rel_rms(a, b) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.mean(np.abs(b)))


def test_envmap_grid_matches_mitsuba_convention():
    d = pt.envmap_directions(8, 5)
    assert np.allclose(d[0, :], [0, 1, 0]) and np.allclose(d[-1, :], [0, -1, 0])  # rows include the poles
    assert np.allclose(d[2, 0], [0, 0, -1]) and np.allclose(d[2, 2], [1, 0, 0])  # u = 0: -Z, u = 0.25: +X
    assert np.allclose(d[2, 4], [0, 0, 1])  # u = 0.5 at +Z


def test_mirror_matches_reference_nonsquare():
    """Orientation, camera, envmap conventions: a perfect mirror has no Monte Carlo noise to hide behind."""
    o = make("reflection")
    img = trace([o], 40, 24, spp=16)
    ref = reference(o, 40, 24)
    on = (ref[..., 3] == 1) & (img[..., 3] > 0.999)
    assert on.sum() > 200
    assert rel_rms(img[on][:, :3], ref[on][:, :3]) < 0.03
    sky = ref[..., 3] == 0
    assert rel_rms(img[sky][:, :3], ref[sky][:, :3]) < 1e-3  # the composited background
    assert np.mean(np.abs(img[..., 3] - ref[..., 3])) < 0.02  # coverage


def test_diffuse_matches_exact_irradiance():
    o = make("diffuse", albedo=[0.8, 0.6, 0.4])
    img = trace([o], 24, 24, spp=64)
    ref = reference(o, 24, 24)
    on = (ref[..., 3] == 1) & (img[..., 3] > 0.999)
    ratio = (img[on][:, :3] @ mat.LUMINANCE).sum() / (ref[on][:, :3] @ mat.LUMINANCE).sum()
    assert abs(ratio - 1) < 0.02  # no pi or cosine error
    assert rel_rms(img[on][:, :3], ref[on][:, :3]) < 0.12  # Monte Carlo noise at 64 spp


def test_lossless_glass_in_uniform_light_is_invisible():
    """A smooth dielectric (both interfaces, internal bounces) conserves radiance in a uniform
    environment: every pixel is the environment's value, per channel for dispersion too."""
    env = Cube(np.full((6, 8, 8, 3), [1.0, 0.5, 0.25], np.float32))
    objs = [Object(SPHERE, "refraction", {**mat.DEFAULTS, "eta": 1 / 1.5}, specular=env),
            Object(SPHERE, "chromatic_dispersion", {**mat.DEFAULTS}, specular=env)]
    for o in objs:
        img = trace([o], 16, 16, spp=16, background=env, env=env, max_depth=32)
        on = img[..., 3] > 0.999
        assert on.sum() > 40
        assert np.allclose(img[on][:, :3].mean(axis=0), [1.0, 0.5, 0.25], rtol=0.03)


def test_ground_shadow_ratio_matches_form_factor():
    """A black unit sphere resting on the catcher in uniform light: the unoccluded share of the cosine-
    weighted irradiance at horizontal distance x from the contact point is 1 - 1/(1 + x^2)^1.5."""
    env = uniform_cube(2.0)
    ball = Object(uv_sphere((0.0, 1.0, 0.0), rings=48), "diffuse", {**mat.DEFAULTS, "albedo": [0, 0, 0]})
    cam = OrbitCamera(yaw=0.0, pitch=50.0, distance=6.0, fov=50.0, target=(0.0, 0.5, 0.0))
    w = h = 32
    img = trace([ball], w, h, spp=128, background=env, env=env, ground=True, camera=cam)
    d = cam.ray_directions(w, h)
    t = -cam.eye[1] / d[..., 1]
    p = cam.eye + d * t[..., None]
    x2 = p[..., 0] ** 2 + p[..., 2] ** 2
    expect = 2.0 * (1 - 1 / (1 + x2) ** 1.5)
    # pixels none of whose rays meets the ball (the catcher's value is a pixel average, the formula a point)
    ball_cov = rr.render_reference([rr.Sphere((0, 1, 0), 1.0, ball)], cam, w, h, supersample=4)[..., 3]
    near = ball_cov > 0
    near[1:] |= near[:-1]
    near[:-1] |= near[1:]
    near[:, 1:] |= near[:, :-1]
    near[:, :-1] |= near[:, 1:]
    sel = ~near & (t > 0) & (x2 > 1.2)
    assert sel.sum() > 300
    got = img[sel][:, :3] @ mat.LUMINANCE / mat.LUMINANCE.sum()
    assert abs(np.mean(got - expect[sel])) < 0.005 * 2.0  # no bias
    assert np.mean(np.abs(got - expect[sel])) < 0.03 * 2.0  # noise at 128 spp
    shadow = ~near & (t > 0) & (x2 < 4)
    assert np.mean(img[shadow][:, 3]) > 0.1  # the shadow is there
    assert np.mean(np.abs(img[sel][:, 3] - (1 - expect[sel] / 2.0))) < 0.03  # alpha = shadow opacity


def test_node_progress_and_cancellation():
    token = CancelToken()
    seen: list[float] = []

    def progress(f: float, msg: str) -> None:
        seen.append(f)
        if f > 0.0:
            token.cancel()

    ctx = ComputeContext("pt", "PathTrace", Path("."), token, progress=progress)
    values = coerce_params("PathTrace", {"width": 8, "height": 8, "spp": 8})
    with pytest.raises(Cancelled):
        get("PathTrace")().compute(ctx, {"objects": [make("diffuse")], "background": ENV, "environment": None},
                                   values)
    assert seen[0] == 0.0 and 0.0 < seen[-1] < 1.0


def test_node_runs_and_reports():
    out, ctx = run_node("PathTrace", {"objects": [make("reflection")], "background": ENV}, width=12, height=10,
                        spp=4, yaw=30.0, pitch=10.0, distance=3.0)
    img = out["image"]
    assert (img.width, img.height, img.channels) == (12, 10, 4)
    assert ctx.stats["renders"] == 1 and ctx.stats["spp"] == 4
    assert 0.2 < ctx.stats["coverage"] < 0.9


def test_without_mitsuba_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "mitsuba", None)
    with pytest.raises(InputError, match="pip install"):
        run_node("PathTrace", {"objects": [make("diffuse")], "background": ENV}, width=4, height=4, spp=1)


def test_bad_objects_are_named():
    from nodeibl.datatypes import Mesh

    bad = Mesh(np.array([[0, 0, 0], [1, 0, 0], [np.nan, 1, 0]]), np.tile([0, 0, 1.0], (3, 1)), np.zeros((3, 2)),
               np.array([[0, 1, 2]]))
    with pytest.raises(InputError, match=r"objects\[0\]: mesh has NaN"):
        run_node("PathTrace", {"objects": [make("diffuse", mesh=bad)], "background": ENV}, width=4, height=4, spp=1)
    with pytest.raises(InputError, match="variant"):
        pt.mitsuba("cuda_ad_rgb")


def test_every_shader_maps_to_a_bsdf():
    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    for shader in mat.SHADERS:
        for rough in (0.0, 0.5):
            d = pt.bsdf_for(make(shader, roughness=rough, metallic=0.5), channel=2)
            assert mi.load_dict(d) is not None


@pytest.mark.skipif(pt.find_libllvm() is None, reason="no libLLVM >= 16 for llvm_ad_rgb")
def test_llvm_variant_agrees_with_the_reference():
    o = make("reflection")
    img = trace([o], 24, 24, spp=32, variant="llvm_ad_rgb")
    ref = reference(o, 24, 24)
    on = (ref[..., 3] == 1) & (img[..., 3] > 0.999)
    assert on.sum() > 100
    assert rel_rms(img[on][:, :3], ref[on][:, :3]) < 0.03

"""RenderToFBO's depth output (GL vs the ray-cast reference), DepthOfField and Glare."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nodeibl.algo import dof, glare, lens_gl
from nodeibl.algo import material as mat
from nodeibl.algo import render_ref as rr
from nodeibl.algo.camera import OrbitCamera
from nodeibl.algo.depth_gl import depth_reference
from nodeibl.datatypes import Image, Object
from nodeibl.errors import InputError
from nodeibl.testing import run_node
from tests.test_render import ENV, uv_sphere

# ------------------------------------------------------------------------------------------ depth


@pytest.mark.parametrize("samples", [0, 4])
def test_render_depth_matches_ray_cast(samples):
    spheres = [((0.0, 0.0, 0.0), 1.0), ((1.6, 0.2, -1.5), 0.6)]
    objects = [Object(uv_sphere(c, r, rings=64), "diffuse", dict(mat.DEFAULTS), diffuse=ENV) for c, r in spheres]
    cam = dict(yaw=20.0, pitch=10.0, distance=4.0, fov=45.0)
    out, ctx = run_node("RenderToFBO", {"objects": objects, "background": ENV}, width=64, height=48,
                        samples=samples, format="rgba32f", **cam)
    got = out["depth"].pixels[:, :, 0]
    ref = depth_reference([rr.Sphere(c, r, objects[0]) for c, r in spheres], OrbitCamera(**cam), 64, 48)
    both = np.isfinite(ref) & np.isfinite(got)
    assert (np.isfinite(ref) != np.isfinite(got)).mean() < 0.02  # silhouettes agree but for edge pixels
    assert np.abs(got[both] - ref[both]).max() < 0.01 * ref[both].max()  # tessellation only
    assert np.isinf(got[~np.isfinite(ref)]).mean() > 0.95
    assert out["depth"].meta["camera"]["fov"] == 45.0


# ------------------------------------------------------------------------------------ depth of field


def test_coc_formula():
    f, n, zf, sensor, h = 50.0, 2.0, 3.0, 24.0, 480
    z = np.array([1.5, 3.0, 6.0, np.inf])
    c = dof.coc_pixels(z, zf, n, f, sensor, h)
    fm = f / 1000
    k = (fm / n) * fm / (zf - fm) * h / (sensor / 1000)
    want = np.append(k * np.abs(z[:-1] - zf) / z[:-1], k)  # |z - z_f| / z -> 1 at infinity
    assert np.allclose(c, want, rtol=1e-5)
    assert c[1] == 0
    assert dof.focal_length_from_fov(2 * math.degrees(math.atan(12 / 50)), 24) == pytest.approx(50)
    with pytest.raises(ValueError, match="focal length"):
        dof.coc_pixels(z, 0.01, n, f, sensor, h)


def _spot_radius(out: np.ndarray, cy: int, cx: int) -> float:
    """Radius of a uniform disc from its second moment (E[rho^2] = r^2 / 2), antialiased edge aside."""
    y, x = np.mgrid[: out.shape[0], : out.shape[1]]
    w = out[..., 0]
    m2 = float((w * ((y - cy) ** 2 + (x - cx) ** 2)).sum() / w.sum())
    return math.sqrt(2 * m2)


def test_blur_radius_follows_the_thin_lens_model():
    """A point at depth z blurs into a disc of diameter c(z) ~ |1/z - 1/z_f|, keeping its energy."""
    zf, f, n, sensor, h = 2.0, 50.0, 0.2, 24.0, 96
    radii, wants = [], []
    for z in (1.2, 1.4, 3.0, 8.0):
        img = np.zeros((h, h, 3), np.float32)
        img[48, 48] = 100.0
        depth = np.full((h, h, 1), z, np.float32)
        out, ctx = run_node("DepthOfField", {"image": Image(img), "depth": Image(depth)}, focus_distance=zf,
                            f_stop=n, focal_length=f, sensor_height=sensor, max_radius=32)
        c = float(dof.coc_pixels(np.array([z]), zf, n, f, sensor, h)[0])
        assert 8 < c < 40
        px = out["image"].pixels
        assert px.sum() == pytest.approx(img.sum(), rel=1e-4)  # energy kept
        radii.append(_spot_radius(px, 48, 48))
        wants.append(c / 2)
        assert ctx.stats["max_coc_px"] == pytest.approx(c, rel=1e-3)
    assert np.allclose(radii, wants, rtol=0.06), (radii, wants)
    k = np.array(radii) / np.abs(1 / np.array([1.2, 1.4, 3.0, 8.0]) - 1 / zf)
    assert np.ptp(k) / k.mean() < 0.06  # the same constant: radius is linear in |1/z - 1/z_f|


def test_focus_plane_is_unchanged():
    rng = np.random.default_rng(3)
    img = rng.random((40, 50, 4)).astype(np.float32) * 5
    depth = np.full((40, 50, 1), 3.5, np.float32)
    out, _ = run_node("DepthOfField", {"image": Image(img), "depth": Image(depth)}, focus_distance=3.5,
                      f_stop=0.5, focal_length=80.0)
    assert np.allclose(out["image"].pixels, img, rtol=0.01)
    assert np.array_equal(out["image"].pixels[..., 3], img[..., 3])  # alpha passes through


def test_no_halo_at_depth_edges():
    """Sharp bright foreground (in focus) over a blurred dark background: neither bleeds into the other."""
    h, w = 32, 64
    img = np.full((h, w, 3), 0.2, np.float32)
    img[:, :32] = 4.0
    rng = np.random.default_rng(0)
    img[:, :32] *= 1 + 0.2 * rng.random((h, 32, 1)).astype(np.float32)  # textured: blur would show
    depth = np.full((h, w, 1), np.inf, np.float32)
    depth[:, :32] = 2.0
    out, ctx = run_node("DepthOfField", {"image": Image(img), "depth": Image(depth)}, focus_distance=2.0,
                        f_stop=0.1, focal_length=50.0, max_radius=8)
    px = out["image"].pixels
    assert ctx.stats["max_coc_px"] > 10
    assert np.allclose(px[:, :32], img[:, :32], rtol=0.01)  # foreground unchanged up to the edge
    assert np.allclose(px[:, 32:], 0.2, rtol=1e-4)  # background: its own blur only, no bright halo


def test_blurred_foreground_spreads_over_the_background():
    h, w = 24, 48
    img = np.zeros((h, w, 3), np.float32)
    img[:, :24] = 1.0
    depth = np.full((h, w, 1), 10.0, np.float32)
    depth[:, :24] = 0.5  # near, out of focus; background at the focus distance
    out, _ = run_node("DepthOfField", {"image": Image(img), "depth": Image(depth)}, focus_distance=10.0,
                      f_stop=1.0, focal_length=50.0, max_radius=6)
    row = out["image"].pixels[12, :, 0]
    assert 0.05 < row[25] < 0.95 and row[40] == 0  # partial occlusion just past the edge, sharp farther


def test_dof_refusals():
    img = Image(np.zeros((8, 8, 3), np.float32))
    with pytest.raises(InputError, match="must match"):
        run_node("DepthOfField", {"image": img, "depth": Image(np.ones((4, 4, 1), np.float32))}, focal_length=50)
    with pytest.raises(InputError, match="focal_length"):
        run_node("DepthOfField", {"image": img, "depth": Image(np.ones((8, 8, 1), np.float32))})


# ------------------------------------------------------------------------------------------- glare


def test_ray_weights_sum_to_one():
    for length in (3.0, 24.0, 150.0):
        assert glare.star_kernel_sum(length) == pytest.approx(1.0)


def test_glare_conserves_energy_and_draws_a_star():
    img = np.full((129, 129, 3), 0.1, np.float32)
    img[64, 64] = 500.0
    out, ctx = run_node("Glare", {"image": Image(img)}, threshold=1.0, strength=0.3, streaks=4, angle=0.0,
                        length=6.0)
    px = out["image"].pixels
    assert px.sum() == pytest.approx(img.sum(), rel=1e-4)  # energy moved, not added
    bright = 500.0 * (1 - 1.0 / 500.0)
    assert px[64, 64, 0] == pytest.approx(500.0 - 0.3 * bright * (1 - 1 / ((1 - math.exp(-64 / 6)) /
                                                                          (1 - math.exp(-1 / 6)))), rel=1e-3)
    # four rays along +-x and +-y with an exponential falloff a^t; nothing on the diagonals
    a = math.exp(-1 / 6)
    for dy, dx in ((0, 5), (0, -5), (5, 0), (-5, 0)):
        ratio = (px[64 + dy, 64 + dx, 0] - 0.1) / (px[64 + dy // 5 * 4, 64 + dx // 5 * 4, 0] - 0.1)
        assert ratio == pytest.approx(a, rel=1e-3)
    assert np.allclose(px[60, 60], 0.1)
    assert np.allclose(out["glare"].pixels[0, 0], 0)


def test_glare_below_threshold_is_identity():
    rng = np.random.default_rng(5)
    img = rng.random((16, 16, 4)).astype(np.float32) * 0.5
    out, _ = run_node("Glare", {"image": Image(img)}, threshold=1.0, strength=1.0)
    assert np.array_equal(out["image"].pixels, img)


def test_diagonal_rays_follow_their_angle():
    img = np.zeros((65, 65, 3), np.float32)
    img[32, 32] = 100.0
    _, layer = glare.glare(img, 1.0, 1.0, 1, 45.0, 8.0)
    lum = layer[..., 0]
    assert lum[32 - 6, 32 + 6] > 10 * lum[32 + 6, 32 - 6] + 1e-6  # up-right (counter-clockwise from +x)


# ------------------------------------------------------------------------------- GL vs the references


def _dof_scene(h: int, w: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Textured HDR image (a 5000 sun) over near/far/in-focus/infinite depths with sharp edges."""
    rng = np.random.default_rng(7)
    img = rng.random((h, w, 3)).astype(np.float32) * 4
    img[h // 3, w // 3] = 5000.0
    img[h - 3, 2] = 800.0  # near the border: off-image taps must add nothing
    y, x = np.mgrid[:h, :w]
    depth = np.where(x < w // 2, 1.0, 8.0).astype(np.float32) + 0.01 * y
    depth[: h // 4] = np.inf
    depth[h // 2:h // 2 + 12, w // 2:w // 2 + 12] = 3.5  # in focus
    depth[5:9, 40:70] = 0.4  # very near: clipped at max_radius
    return img, dof.coc_pixels(depth, 3.5, 1.0, 50.0, 24.0, 500), depth


@pytest.mark.parametrize("max_radius", [3, 16])
def test_dof_gl_matches_numpy(max_radius):
    img, coc, depth = _dof_scene(72, 96)
    ref, ref_info = dof.depth_of_field(img, coc, depth, max_radius)
    got, info = lens_gl.depth_of_field_gl(img, coc, depth, max_radius)
    assert info["taps"] == ref_info["taps"] and info["max_coc_px"] == ref_info["max_coc_px"]
    assert info["max_coc_px"] == 2 * max_radius  # some sources clipped, so the tile bounds are exercised
    rel = np.abs(got - ref) / np.maximum(np.abs(ref), 1e-2)
    assert rel.max() < 2e-5, rel.max()  # float32 sums in another order (prefix sums exact to float32)
    assert np.abs(got - ref).max() < 1e-3


def test_dof_gl_in_focus_and_uniform_blur():
    """r = 0 everywhere: the image itself; one constant radius: a plain disc average (prefix-sum spans)."""
    img, _, _ = _dof_scene(40, 52)
    depth = np.full((40, 52), 2.0, np.float32)
    got, _ = lens_gl.depth_of_field_gl(img, np.zeros((40, 52), np.float32), depth, 8)
    assert np.array_equal(got, img)
    coc = np.full((40, 52), 12.0, np.float32)
    img[:, 0] = 1e5  # a sun column at the start of every row, dark texture far from it
    img[:, 10:] *= 1e-3
    got, _ = lens_gl.depth_of_field_gl(img, coc, depth, 8)
    ref, _ = dof.depth_of_field(img, coc, depth, 8)
    far = ref[:, 20:]
    assert np.abs(got - ref).max() < 2e-5 * np.abs(ref).max()
    assert (np.abs(got[:, 20:] - far) / far).max() < 1e-5  # spans far from the sun: no cancellation


def test_dof_node_backends_agree():
    img, _, depth = _dof_scene(48, 64)
    inputs = {"image": Image(img), "depth": Image(depth[..., None])}
    params = dict(focus_distance=3.5, f_stop=1.4, focal_length=50.0, max_radius=10)
    gpu, gctx = run_node("DepthOfField", inputs, **params)
    cpu, cctx = run_node("DepthOfField", inputs, backend="numpy", **params)
    assert (gctx.stats["backend"], cctx.stats["backend"]) == ("gpu", "numpy")
    a, b = gpu["image"].pixels, cpu["image"].pixels
    assert np.abs(a - b).max() < 2e-5 * np.abs(b).max()
    assert np.array_equal(gpu["coc"].pixels, cpu["coc"].pixels)


@pytest.mark.parametrize("args", [(1.0, 0.1, 4, 45.0, 24.0), (0.5, 0.3, 6, 10.0, 5.0), (2.0, 1.0, 3, -30.0, 100.0),
                                  (1.0, 0.5, 1, 0.0, 0.7)])
def test_glare_gl_matches_numpy(args):
    rng = np.random.default_rng(1)
    img = rng.random((50, 70, 3)).astype(np.float32)
    img[20, 30], img[45, 3], img[1, 68] = 200.0, 50.0, 30.0
    ref, ref_layer = glare.glare(img, *args)
    got, layer = lens_gl.glare_gl(img, *args)
    scale = float(np.abs(ref_layer).max())
    assert scale > 1
    assert np.abs(layer - ref_layer).max() < 2e-5 * scale  # bilinear weights of the sampler: float on llvmpipe
    assert np.abs(got - ref).max() < 2e-5 * scale


def test_glare_node_backends_agree():
    img = np.full((33, 41, 4), 0.1, np.float32)
    img[16, 20, :3] = 300.0
    gpu, gctx = run_node("Glare", {"image": Image(img)}, strength=0.4, streaks=6, angle=15.0, length=9.0)
    cpu, _ = run_node("Glare", {"image": Image(img)}, strength=0.4, streaks=6, angle=15.0, length=9.0,
                      backend="numpy")
    assert gctx.stats["backend"] == "gpu"
    assert np.abs(gpu["image"].pixels - cpu["image"].pixels).max() < 1e-4
    assert np.array_equal(gpu["image"].pixels[..., 3], img[..., 3])
    assert np.abs(gpu["glare"].pixels - cpu["glare"].pixels).max() < 1e-4


def test_lens_nodes_fall_back_to_numpy_without_gl_or_past_the_texture_limit(monkeypatch):
    import nodeibl.nodes.lens as mod
    from nodeibl.gl import GLUnavailable

    def no_gl() -> int:
        raise GLUnavailable("no EGL here")

    img, _, depth = _dof_scene(24, 32)
    inputs = {"image": Image(img), "depth": Image(depth[..., None])}
    monkeypatch.setattr(mod, "max_texture_size", no_gl)
    out, ctx = run_node("DepthOfField", inputs, focal_length=50.0, f_stop=1.4, max_radius=4)
    assert ctx.stats["backend"] == "numpy" and any("no EGL here" in m for m in ctx.messages)
    ref, _ = dof.depth_of_field(img, out["coc"].pixels[..., 0], depth, 4)
    assert np.array_equal(out["image"].pixels, ref)
    monkeypatch.setattr(mod, "max_texture_size", lambda: 33)  # 32 + 2: fits Glare's frame, not DOF's pad of 8
    out, ctx = run_node("DepthOfField", inputs, focal_length=50.0, f_stop=1.4, max_radius=4)
    assert ctx.stats["backend"] == "numpy" and any("texture limit 33" in m for m in ctx.messages)
    _, ctx = run_node("Glare", {"image": Image(img[:, :31])})
    assert ctx.stats["backend"] == "gpu" and not ctx.messages


def test_dof_tile_bounds_are_conservative():
    """Per tile, R covers every source whose disc reaches a tile pixel, and every source within m - 0.5
    of a tile pixel has radius >= m (so the prefix-sum inner spans are exact); m is not trivially 0."""
    rng = np.random.default_rng(11)
    h, w, big = 37, 45, 9
    r = (6.0 + 3.0 * rng.random((h, w))).astype(np.float32)
    r[20:30, 5:15] = 0.0
    r[3, 40], r[33, 30] = 0.2, 1.5
    b = lens_gl._tile_bounds(r, big)
    t = lens_gl.TILE
    y, x = np.mgrid[:h, :w]
    for ty in range(b.shape[0]):
        for tx in range(b.shape[1]):
            big_r, m = b[ty, tx]
            py, px = np.mgrid[ty * t:min(h, ty * t + t), tx * t:min(w, tx * t + t)]
            d = np.sqrt((y[None] - py.reshape(-1, 1, 1)) ** 2 + (x[None] - px.reshape(-1, 1, 1)) ** 2).min(axis=0)
            assert r[d < r + 0.5].max(initial=0.0) <= big_r  # every reaching source
            assert r[d <= m - 0.5].min(initial=np.inf) >= m  # the inner disc: full coverage
    assert np.mean(b[..., 1] > 3) > 0.3

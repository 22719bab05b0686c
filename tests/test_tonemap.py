"""Tone mapping and post (SCurve, Retinex, Bloom, Exposure): every GL pass against its numpy reference,
the formulas against independent evaluations, bloom identity and energy, bad values, odd sizes, borders."""

from __future__ import annotations

import numpy as np
import OpenImageIO as oiio
import pytest

from nodeibl.algo import blur as B
from nodeibl.algo import gpu_image
from nodeibl.algo import tonemap as T
from nodeibl.algo import tonemap_gl as G
from nodeibl.algo.gpu_image import GpuPasses
from nodeibl.datatypes import Image
from nodeibl.errors import InputError
from nodeibl.gl import GLUnavailable
from nodeibl.io.images import linear_to_srgb
from nodeibl.testing import run_node
from tests.conftest import LATLONG_PROBES, PROBES

REL_TOL = 2e-5   # GL vs numpy, relative to the image's peak (float32 evaluation order only)
ABS_TOL = 1e-4   # GL vs numpy on display-range [0, 1] outputs


def probe(name: str) -> np.ndarray:
    return oiio.ImageBuf(str(PROBES / f"{name}.hdr")).get_pixels(oiio.FLOAT)[:, :, :3]


def fake_render(h: int = 96, w: int = 128) -> np.ndarray:
    """A lit sphere on black with a tiny, very bright highlight: what bloom sees around a teapot."""
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    cx, cy, r = w * 0.5, h * 0.5, min(h, w) * 0.35
    nx, ny = (x - cx) / r, (y - cy) / r
    inside = nx**2 + ny**2 < 1.0
    nz = np.sqrt(np.clip(1.0 - nx**2 - ny**2, 0.0, 1.0))
    lam = np.clip(0.3 * nx - 0.5 * ny + 0.8 * nz, 0.0, None)
    spec = np.clip(-0.3 * nx - 0.3 * ny + 0.9 * nz, 0.0, None) ** 200 * 500.0
    img = np.stack([lam * 0.8, lam * 0.6, lam * 0.4], axis=2) + spec[..., None]
    return (img * inside[..., None]).astype(np.float32)


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a.astype(np.float64) - b).max() / max(float(np.abs(b).max()), 1e-30))


def all_passes(rgb: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray, str]]:
    """name -> (GL result, numpy result, how to compare)."""
    out = {
        "scurve": (G.scurve(rgb, 0.9, 0.5), T.scurve(rgb, 0.9, 0.5), "abs"),
        "scurve_adapt": (G.scurve(rgb, 1.3, 0.7, 1.5, True), T.scurve(rgb, 1.3, 0.7, 1.5, True), "abs"),
        "retinex": (G.retinex(rgb)[0], T.retinex(rgb)[0], "abs"),
        "retinex_none": (G.retinex(rgb, normalize="none", f=0.2, scales=3)[0],
                         T.retinex(rgb, normalize="none", f=0.2, scales=3)[0], "rel"),
        "srgb": (G.display(rgb, 1.0, "srgb"), T.display(rgb, 1.0, "srgb"), "rel"),
        "gamma": (G.display(rgb, -1.0, "gamma", 1.8, True), T.display(rgb, -1.0, "gamma", 1.8, True), "abs"),
    }
    for m in T.BLOOM_METHODS:
        for karis in (False, True):
            out[f"bloom_{m}_{karis}"] = (G.bloom(rgb, m, 0.8, 0.4, 0.7, 6.0, 5, karis),
                                         T.bloom(rgb, m, 0.8, 0.4, 0.7, 6.0, 5, karis), "rel")
    out["blur_wide"] = (G.blur(rgb, 40.0), B.blur(rgb, 40.0), "rel")
    return out


def check_close(rgb: np.ndarray) -> None:
    for name, (gl_out, np_out, how) in all_passes(rgb).items():
        assert gl_out.shape == np_out.shape == rgb.shape, name
        assert np.isfinite(gl_out).all(), name
        err = rel_err(gl_out, np_out) if how == "rel" else float(np.abs(gl_out - np_out).max())
        assert err <= (REL_TOL if how == "rel" else ABS_TOL), f"{name}: GL vs numpy error {err:.3g}"


# ------------------------------------------------------------------------------- GL vs numpy


@pytest.mark.parametrize("name", [*LATLONG_PROBES, "grace_angular"])
def test_gl_matches_numpy_on_probes(name):
    check_close(probe(name))


def test_gl_matches_numpy_on_render():
    check_close(fake_render())


@pytest.mark.parametrize("shape", [(1, 1), (3, 1000), (1000, 3), (767, 1023)])
def test_gl_matches_numpy_at_odd_sizes(shape):
    rng = np.random.default_rng(sum(shape))
    rgb = (rng.random((*shape, 3)) ** 6 * 4.0).astype(np.float32)
    if shape == (767, 1023):  # the full set is slow in numpy at this size: the passes with levels
        for m in T.BLOOM_METHODS:
            assert rel_err(G.bloom(rgb, m, 1.0, 0.5, 0.5, 20.0, 8), T.bloom(rgb, m, 1.0, 0.5, 0.5, 20.0, 8)) < REL_TOL
        assert np.abs(G.retinex(rgb)[0] - T.retinex(rgb)[0]).max() < ABS_TOL
        return
    check_close(rgb)


@pytest.mark.parametrize("shape", [(1, 1), (3, 1000), (1000, 3), (767, 1023), (2, 7)])
def test_upload_pass_readback_keeps_rows_and_sizes(shape):
    """An identity pass (linear display, 0 stops) returns the array bit for bit: row order, alignment."""
    h, w = shape
    rgb = (np.arange(h * w * 3, dtype=np.float32).reshape(h, w, 3) + 0.25)
    assert np.array_equal(G.display(rgb, 0.0, "linear"), rgb)


@pytest.mark.parametrize("channels", [1, 2, 3, 4])
def test_upload_keeps_its_channels_and_is_never_a_target(channels):
    """Uploads keep the array's channel count (missing colour reads 0); a freed RGB/RG/R upload is not
    pooled as an rgba32f render target."""
    rgb = np.arange(5 * 7 * channels, dtype=np.float32).reshape(5, 7, channels) + 0.5
    with GpuPasses() as g:
        tex = g.upload(rgb)
        back = g.read(tex, 3)
        assert np.array_equal(back[..., : min(channels, 3)], rgb[..., :3])
        assert not back[..., min(channels, 3):].any()
        out = G.display_tex(g, tex, 0.0, "linear", 2.2, False)
        assert out.components == 4 and np.array_equal(g.read(out, 3), back)
        g.free(tex)
        assert (g.target(7, 5) is tex) == (channels == 4)


def test_box_grids_pass_writes_both_targets_and_they_are_released():
    """The bloom's one-pass box grids (a two-output pass) equal the reference's even and odd 2x2 boxes of
    the reflected source, and the scope releases both targets and their framebuffer."""
    from nodeibl.algo.blur import mirror_index

    rgb = (np.arange(5 * 7 * 3, dtype=np.float32).reshape(5, 7, 3) * 0.37) % 2.0
    with GpuPasses() as g:
        even, odd = g.run_multi("bloom_boxes.frag", (6, 5), 2, {"src": g.upload(rgb)},
                                {"threshold": 0.0, "knee": 0.0}, {"BRIGHT": 0})
        got_even, got_odd = g.read(even, 3), g.read(odd, 3)
        assert g.live > 0
    assert g.live == 0 and all(type(t.mglo).__name__ == "InvalidObject" or gpu_image.is_kept(t) for t in (even, odd))
    for got, first in ((got_even, -2), (got_odd, -1)):
        ys = mirror_index(np.arange(2 * 5) + first, 5)
        xs = mirror_index(np.arange(2 * 6) + first, 7)
        a = rgb[ys][:, xs]
        want = ((a[0::2, 0::2] + a[1::2, 0::2]) + (a[0::2, 1::2] + a[1::2, 1::2])) * np.float32(0.25)
        assert np.abs(got - want).max() < 1e-6


def test_gpu_scope_releases_everything(monkeypatch):
    made = []
    original = GpuPasses._track

    def track(self, tex):
        made.append(tex)
        return original(self, tex)

    monkeypatch.setattr(GpuPasses, "_track", track)
    img = Image(fake_render(33, 47))
    for node, params in (("SCurve", {}), ("Retinex", {}), ("Bloom", {"method": "seed"}), ("Bloom", {}),
                         ("Exposure", {})):
        run_node(node, {"image": img}, **params)
    assert len(made) > 20
    # released, or kept for the next scope on this thread (bounded: KEEP_BYTES in all)
    assert all(type(t.mglo).__name__ == "InvalidObject" or gpu_image.is_kept(t) for t in made)
    assert 0 < gpu_image.kept_bytes() <= gpu_image.KEEP_BYTES
    gpu_image.release_kept()
    assert gpu_image.kept_bytes() == 0 and all(type(t.mglo).__name__ == "InvalidObject" for t in made)


def test_kept_textures_are_reused_and_bounded(monkeypatch):
    """A scope's textures are left for the next scope of the same size (an editor drag re-runs one
    node on the same-sized image), never more than KEEP_BYTES, and the results stay exact."""
    gpu_image.release_kept()
    monkeypatch.setattr(gpu_image, "KEEP_BYTES", 100_000)  # one 64x96 rgba32f target (98 304 B), not two
    rgb = fake_render(64, 96)
    with GpuPasses() as g:
        first = G.scurve_tex(g, g.upload(rgb), 0.9, 0.5)
        want = g.read(first, 3)
    assert gpu_image.is_kept(first) and gpu_image.kept_bytes() <= 100_000
    with GpuPasses() as g:
        again = G.scurve_tex(g, g.upload(rgb * 2), 0.9, 0.5)
        assert again is first  # written over, not allocated
        got = g.read(again, 3)
    assert np.array_equal(G.scurve(rgb, 0.9, 0.5), want)
    assert gpu_image.kept_bytes() <= 100_000
    gpu_image.release_kept()
    assert gpu_image.kept_bytes() == 0 and type(first.mglo).__name__ == "InvalidObject"
    assert np.array_equal(got, G.scurve(rgb * 2, 0.9, 0.5))  # the same bits as in fresh textures


# ---------------------------------------------------------------------------------- S-curve


@pytest.mark.parametrize("backend", ["gpu", "numpy"])
def test_scurve_is_the_formula_pixel_for_pixel(backend):
    rgb = probe("grace")
    for n, sigma, exposure in ((0.9, 0.5, 0.0), (0.2, 0.05, 2.0), (2.0, 3.0, -1.5)):
        out, ctx = run_node("SCurve", {"image": Image(rgb)}, n=n, sigma=sigma, exposure=exposure,
                            backend=backend)
        x = rgb.astype(np.float64) * 2.0**exposure
        want = x**n / (x**n + sigma**n)
        assert np.abs(out["image"].pixels - want).max() < 1e-6
        assert ctx.stats["backend"] == backend and ctx.stats["sigma_used"] == sigma


@pytest.mark.parametrize("backend", ["gpu", "numpy"])
def test_scurve_adapt_uses_log_average_luminance(backend):
    rgb = probe("uffizi")
    out, ctx = run_node("SCurve", {"image": Image(rgb)}, adapt=True, sigma=0.5, exposure=1.0, backend=backend)
    x = rgb.astype(np.float64) * 2.0
    lum = x[..., 0] * 0.2126 + x[..., 1] * 0.7152 + x[..., 2] * 0.0722
    s = 0.5 * np.exp(np.mean(np.log(1e-6 + lum)))
    assert ctx.stats["sigma_used"] == pytest.approx(s, rel=1e-6)
    assert np.abs(out["image"].pixels - x**0.9 / (x**0.9 + s**0.9)).max() < 1e-6


def test_scurve_extremes():
    x = np.array([[[0.0, 1e30, 1e-30]]], np.float32)
    for f in (G.scurve, T.scurve):
        r = f(x, 2.0, 0.5)
        assert r[0, 0, 0] == 0.0 and r[0, 0, 1] == pytest.approx(1.0) and r[0, 0, 2] == pytest.approx(0.0, abs=1e-30)


# ---------------------------------------------------------------------------------- Retinex


def test_retinex_weights_and_sigmas():
    assert np.allclose(T.retinex_weights(4, 0.0), 0.25)
    w = T.retinex_weights(3, 0.3)
    assert w.sum() == pytest.approx(1.0) and w[0] > w[1] > w[2]
    assert w[0] / w[2] == pytest.approx(3.0**0.3)
    assert T.retinex_sigmas(3, 2.0, 4.0) == [2.0, 8.0, 32.0]


def direct_gaussian(img: np.ndarray, sigma: float) -> np.ndarray:
    """Independent float64 Gaussian with reflected borders, 4 sigma wide (np.pad 'symmetric')."""
    r = int(np.ceil(4 * sigma))
    x = np.arange(-r, r + 1)
    g = np.exp(-0.5 * (x / sigma) ** 2)
    g /= g.sum()
    p = np.pad(img.astype(np.float64), ((r, r), (r, r), (0, 0)), mode="symmetric")
    h, w = img.shape[:2]
    p = sum(g[i] * p[:, i:i + w] for i in range(2 * r + 1))
    return sum(g[i] * p[i:i + h] for i in range(2 * r + 1))


def test_retinex_is_equation_10_with_small_surrounds():
    """With surrounds narrow enough to be blurred at full resolution, Retinex is the formula exactly."""
    rgb = probe("pisa")[:64, :96] + 1e-3
    sig = [1.0, 1.5]
    wn = T.retinex_weights(2, -0.2)
    want = sum(w * (np.log(rgb) - 0.7 * np.log(direct_gaussian(rgb, s))) for w, s in zip(wn, sig, strict=True))
    for f in (G.retinex, T.retinex):
        out, _ = f(rgb, scales=2, f=-0.2, k=0.7, sigma_min=1.0, sigma_ratio=1.5, epsilon=1e-6, normalize="none")
        assert np.abs(np.log(out) - want).max() < 2e-3


@pytest.mark.parametrize("backend", ["gpu", "numpy"])
@pytest.mark.parametrize("normalize", ["percentile", "none"])
def test_retinex_of_a_constant_image_is_constant(backend, normalize):
    out, ctx = run_node("Retinex", {"image": Image(np.full((37, 50, 3), 0.3, np.float32))},
                        normalize=normalize, backend=backend)
    px = out["image"].pixels
    want = 0.5 if normalize == "percentile" else 0.3 ** (1 - 0.8)
    assert np.abs(px - want).max() < 1e-5


def test_retinex_percentile_range_maps_to_unit_interval():
    rgb = probe("ennis")
    out, ctx = run_node("Retinex", {"image": Image(rgb)}, clip_low=2.0, clip_high=98.0)
    px = out["image"].pixels
    assert px.min() == 0.0 and px.max() == 1.0
    log_r = T.retinex_log(rgb, 4, 0.0, 0.8, 5.0, 3.0, 1e-4)
    lo, hi = np.percentile(log_r[::1, ::1], [2.0, 98.0])
    assert ctx.stats["log_low"] == pytest.approx(lo, abs=1e-4) and ctx.stats["log_high"] == pytest.approx(hi, abs=1e-4)
    frac_low = (px == 0.0).mean()
    assert 0.01 < frac_low < 0.03


def test_retinex_rejects_crossed_percentiles():
    with pytest.raises(InputError, match="clip_low"):
        run_node("Retinex", {"image": Image(np.ones((4, 4, 3), np.float32))}, clip_low=50.0, clip_high=50.0)


# ------------------------------------------------------------------------------------ blurs


def test_pyramid_blur_approximates_a_gaussian_and_keeps_energy():
    rng = np.random.default_rng(3)
    smooth = direct_gaussian(rng.random((128, 160, 1)), 3.0).astype(np.float32)
    impulse = np.zeros((128, 160, 1), np.float32)
    impulse[64, 80] = 1.0
    for sigma in (1.5, 5.0, 12.0, 30.0):
        want = direct_gaussian(smooth, sigma)
        assert rel_err(B.blur(smooth, sigma), want) < 0.01
        got = B.blur(impulse, sigma)
        assert rel_err(got, direct_gaussian(impulse, sigma)) < 0.15
        assert got.sum(dtype=np.float64) == pytest.approx(1.0, abs=1e-5)


# ------------------------------------------------------------------------------------- bloom


@pytest.mark.parametrize("backend", ["gpu", "numpy"])
@pytest.mark.parametrize("method", T.BLOOM_METHODS)
def test_bloom_below_threshold_is_the_identity(backend, method):
    rng = np.random.default_rng(5)
    px = np.concatenate([rng.random((45, 61, 3)) * 1.5, rng.random((45, 61, 1))], axis=2).astype(np.float32)
    out, _ = run_node("Bloom", {"image": Image(px)}, method=method, threshold=1.5, knee=0.0, backend=backend)
    assert np.array_equal(out["image"].pixels, px)


@pytest.mark.parametrize("backend", ["gpu", "numpy"])
@pytest.mark.parametrize("method", T.BLOOM_METHODS)
@pytest.mark.parametrize("shape", [(64, 128), (45, 67)])
def test_bloom_adds_intensity_times_the_bright_energy(backend, method, shape):
    """sum(out - in) = intensity * sum(bright part), at odd sizes and with Karis too."""
    rgb = fake_render(*shape)
    bright = T.bright_part(rgb, method, 1.0, 0.5).sum(dtype=np.float64)
    for intensity, karis in ((0.3, False), (2.0, True)):
        out, _ = run_node("Bloom", {"image": Image(rgb)}, method=method, threshold=1.0, knee=0.5,
                          intensity=intensity, radius=4.0, levels=5, karis=karis, backend=backend)
        added = (out["image"].pixels.astype(np.float64) - rgb).sum()
        assert added == pytest.approx(intensity * bright, rel=1e-4)


def test_multiscale_chain_itself_conserves_energy_at_divisible_sizes():
    """Before renormalisation: 13-tap down and tent up chains keep the energy (reflected borders)."""
    rgb = fake_render(64, 128)
    rgb[0, 0] = rgb[-1, 5] = 300.0  # lights on the border too
    bright, glow = T.bloom_multiscale_raw(rgb, 1.0, 0.5, 5, karis=False)
    assert glow.sum(dtype=np.float64) == pytest.approx(bright.sum(dtype=np.float64), rel=1e-5)
    _, glow_k = T.bloom_multiscale_raw(rgb, 1.0, 0.5, 5, karis=True)
    assert glow_k.sum(dtype=np.float64) < 0.9 * bright.sum(dtype=np.float64)  # Karis tames the fireflies


@pytest.mark.parametrize("method", T.BLOOM_METHODS)
def test_bloom_is_symmetric_at_the_borders(method):
    """A light in one corner blooms like its mirror image in the opposite corner (no edge artefacts)."""
    rgb = np.zeros((64, 64, 3), np.float32)
    rgb[0, 0] = 200.0
    rgb[5, 1] = 50.0
    a = G.bloom(rgb, method, 1.0, 0.0, 1.0, 5.0, 5)
    b = G.bloom(rgb[::-1, ::-1].copy(), method, 1.0, 0.0, 1.0, 5.0, 5)
    assert rel_err(b[::-1, ::-1], a) < 1e-5
    assert (a >= rgb).all() and a[:8, :8].min() > 0.0


# ------------------------------------------------------------------------------- bad values


def poisoned(h: int = 96, w: int = 128) -> np.ndarray:
    rgb = fake_render(h, w)
    rgb[40:48, 60:68] = np.inf
    rgb[20:28, 30:38] = np.nan
    rgb[60:64, 20:24] = 1e30
    rgb[0:8, 0:8] = 0.0
    rgb[-8:, -8:] = -5.0
    rgb[50, 100, 1] = -np.inf
    return rgb


def no_black_blocks(out: np.ndarray, clean: np.ndarray) -> bool:
    """No 4x4 block is all zero where the sanitised input was positive there."""
    h, w = out.shape[:2]
    for y in range(0, h - 3, 2):
        for x in range(0, w - 3, 2):
            if (clean[y:y + 4, x:x + 4] > 0).all() and not (out[y:y + 4, x:x + 4] > 0).any():
                return False
    return True


def test_black_block_detector_finds_blocks():
    clean = np.ones((16, 16, 3), np.float32)
    holed = clean.copy()
    holed[6:11, 3:8] = 0.0
    assert no_black_blocks(clean, clean) and not no_black_blocks(holed, clean)


@pytest.mark.parametrize("backend", ["gpu", "numpy"])
@pytest.mark.parametrize("node,params", [("SCurve", {}), ("SCurve", {"adapt": True}), ("Retinex", {}),
                                         ("Bloom", {"method": "seed"}), ("Bloom", {"method": "multiscale"}),
                                         ("Exposure", {"exposure": 3.0})])
def test_inf_nan_huge_zero_negative_inputs(backend, node, params):
    rgb = poisoned()
    clean, rep = T.sanitize(rgb)
    out, ctx = run_node(node, {"image": Image(rgb)}, backend=backend, **params)
    px = out["image"].pixels
    assert np.isfinite(px).all() and (px >= 0).all()
    assert ctx.stats["sanitised_nan"] == 8 * 8 * 3 and ctx.stats["sanitised_posinf"] == 8 * 8 * 3
    assert ctx.stats["sanitised_negative"] == 8 * 8 * 3 and ctx.stats["sanitised_neginf"] == 1
    assert any("sanitised" in m and "NaN" in m for m in ctx.messages)
    assert no_black_blocks(px, clean)
    if node == "Bloom":
        assert (px >= clean).all()
    if node == "SCurve":
        assert ((px > 0) == (clean > 0)).all()


@pytest.mark.parametrize("shape", [(1, 1), (3, 1000), (1, 5)])
@pytest.mark.parametrize("node", ["SCurve", "Retinex", "Bloom", "Exposure"])
def test_bad_values_at_odd_sizes(shape, node):
    rgb = np.full((*shape, 3), 2.0, np.float32)
    rgb.reshape(-1, 3)[0] = (np.nan, np.inf, -1.0)
    out, ctx = run_node(node, {"image": Image(rgb)})
    assert out["image"].pixels.shape == rgb.shape and np.isfinite(out["image"].pixels).all()
    assert ctx.stats["sanitised_nan"] == 1 and ctx.stats["sanitised_posinf"] == 1


def test_sanitize_rules():
    x = np.array([[[np.nan, np.inf, -np.inf], [-2.0, 7.0, 3e30]]], np.float32)
    y, rep = T.sanitize(x)
    assert y.tolist() == [[[0.0, np.float32(1e30), 0.0], [0.0, 7.0, np.float32(1e30)]]]
    assert (rep.nan, rep.posinf, rep.neginf, rep.negative, rep.large) == (1, 1, 1, 1, 1)
    y, rep = T.sanitize(np.array([[[np.inf, 0.5, 2.0]]], np.float32))
    assert y[0, 0, 0] == 2.0 and rep.posinf_value == 2.0 and "+Inf -> 2" in rep.message()
    clean = np.ones((2, 2, 3), np.float32)
    y, rep = T.sanitize(clean)
    assert y is clean and rep.total == 0 and rep.message() == ""


# ------------------------------------------------------------------------------- channels


@pytest.mark.parametrize("node", ["SCurve", "Retinex", "Bloom", "Exposure"])
def test_alpha_passes_through_and_grey_stays_grey(node):
    rgb = fake_render(24, 32)
    alpha = np.linspace(0, 1, 24 * 32, dtype=np.float32).reshape(24, 32, 1)
    out, _ = run_node(node, {"image": Image(np.concatenate([rgb, alpha], axis=2))})
    rgb_out, _ = run_node(node, {"image": Image(rgb)})
    assert np.array_equal(out["image"].pixels[..., 3:], alpha)
    assert np.array_equal(out["image"].pixels[..., :3], rgb_out["image"].pixels)
    grey = rgb[..., 1:2]
    g_out, _ = run_node(node, {"image": Image(np.concatenate([grey, alpha], axis=2))})
    want, _ = run_node(node, {"image": Image(np.repeat(grey, 3, axis=2))})
    assert g_out["image"].pixels.shape == (24, 32, 2)
    assert np.array_equal(g_out["image"].pixels[..., :1], want["image"].pixels[..., :1])


def test_unconnected_image_is_an_input_error():
    with pytest.raises(InputError, match="image"):
        run_node("SCurve", {})


def test_falls_back_to_numpy_without_gl(monkeypatch):
    import nodeibl.nodes.tonemap as mod

    def no_gl() -> int:
        raise GLUnavailable("no EGL here")

    rgb = fake_render(20, 30)
    monkeypatch.setattr(mod, "max_texture_size", no_gl)
    out, ctx = run_node("Bloom", {"image": Image(rgb)})
    assert ctx.stats["backend"] == "numpy" and any("no EGL here" in m for m in ctx.messages)
    assert np.array_equal(out["image"].pixels, T.bloom(rgb, "multiscale", 1.0, 0.5, 0.5, 10.0, 6))
    monkeypatch.setattr(mod, "max_texture_size", lambda: 16)
    out, ctx = run_node("SCurve", {"image": Image(rgb)})
    assert ctx.stats["backend"] == "numpy" and any("texture limit 16" in m for m in ctx.messages)


# ---------------------------------------------------------------------------------- display


@pytest.mark.parametrize("backend", ["gpu", "numpy"])
def test_exposure_and_display_transforms(backend):
    x = np.linspace(0.0, 1.0, 300, dtype=np.float32).reshape(10, 10, 3)
    out, _ = run_node("Exposure", {"image": Image(x)}, transform="srgb", backend=backend)
    assert np.abs(out["image"].pixels - linear_to_srgb(x)).max() < 1e-6
    out, _ = run_node("Exposure", {"image": Image(x)}, exposure=-1.0, transform="gamma", gamma=2.0, backend=backend)
    assert np.abs(out["image"].pixels - np.sqrt(x * 0.5)).max() < 1e-6
    out, _ = run_node("Exposure", {"image": Image(x)}, exposure=2.0, transform="linear", clamp=True, backend=backend)
    assert np.abs(out["image"].pixels - np.minimum(x * 4.0, 1.0)).max() < 1e-7
    out, _ = run_node("Exposure", {"image": Image(x * 10)}, transform="srgb", backend=backend)
    assert out["image"].pixels.max() > 1.0  # unclamped: HDR stays HDR


def test_contact_sheet_places_tiles_and_labels():
    from nodeibl.algo.contact_sheet import contact_sheet

    a = np.full((40, 30, 3), 0.25, np.float32)
    b = np.full((20, 50, 1), 0.75, np.float32)
    sheet = contact_sheet([("original", a), ("S-curve", b)], gap=4, font_size=12, background=(0, 0, 0))
    label_h = int(12 * 1.6)
    assert sheet.shape == (4 + 40 + label_h + 4, 4 + 30 + 4 + 50 + 4, 3)
    assert np.all(sheet[4:44, 4:34] == 0.25) and np.all(sheet[4:24, 38:88] == 0.75)
    assert sheet[44:44 + label_h, 4:34].max() > 0.5 and sheet[44:44 + label_h, 38:88].max() > 0.5


@pytest.mark.parametrize("channels", [3, 4])
def test_pointwise_passes_in_bands_equal_one_whole_image_pass(monkeypatch, channels):
    """A big image runs the S-curve and display passes band by band (bounded GL memory): the same
    bits as one pass over the whole image, at a band height that does not divide the image."""
    rng = np.random.default_rng(11)
    px = (rng.random((37, 29, channels)) ** 3 * 8).astype(np.float32)
    whole_s = G.scurve(px, 0.8, 0.6, 0.5, read_channels=channels)
    whole_d = G.display(px, 0.5, "srgb", 2.2, False, read_channels=channels)
    monkeypatch.setattr(G, "BAND_TEXELS", 29 * 5)  # 5 rows a band: 8 bands, the last of 2 rows
    calls = []
    real = GpuPasses.upload
    monkeypatch.setattr(GpuPasses, "upload", lambda self, a: calls.append(a.shape[0]) or real(self, a))
    assert np.array_equal(G.scurve(px, 0.8, 0.6, 0.5, read_channels=channels)[..., :3], whole_s[..., :3])
    assert np.array_equal(G.display(px, 0.5, "srgb", 2.2, False, read_channels=channels)[..., :3],
                          whole_d[..., :3])
    assert calls == [5] * 7 + [2] + [5] * 7 + [2]
    assert np.abs(whole_s[..., :3] - T.scurve(px[..., :3], 0.8, 0.6, 0.5)).max() < 2e-6
    with GpuPasses() as g, pytest.raises(ValueError, match="contiguous float32"):
        g.read(g.upload(px), 3, out=np.empty((37, 29, 4), np.float32))


def test_is_clean_agrees_with_sanitize_on_every_kind_of_bad_value(monkeypatch):
    """The bit-pattern check says clean exactly when sanitize would change nothing (a -0.0 or a
    strided view may say "not sure": then sanitize checks the slow way), in any chunk."""
    monkeypatch.setattr(T, "_CLEAN_CHUNK", 7)  # values land in different chunks
    base = np.linspace(0.0, 5.0, 4 * 5 * 4, dtype=np.float32).reshape(4, 5, 4)
    assert T.is_clean(base) and T.is_clean(np.zeros((0, 3, 3), np.float32))
    tiny = np.finfo(np.float32).tiny
    for bad in (np.nan, np.inf, -np.inf, -1.0, 2e30, tiny / 2, np.float32(1e-45)):
        for at in ((0, 0, 0), (3, 4, 3), (2, 1, 2)):
            a = base.copy()
            a[at] = bad
            assert not T.is_clean(a), (bad, at)
            out, rep = T.sanitize(a)
            assert out is not a  # sanitize changed it
    for ok in (tiny, 1e30, 0.0):
        a = base.copy()
        a[1, 1, 1] = ok
        assert T.is_clean(a) and T.sanitize(a)[0] is a
    neg0 = base.copy()
    neg0[0, 0, 1] = -0.0
    assert not T.is_clean(neg0)  # not sure: sanitize's own checks then pass it (-0.0 == 0)
    assert T.sanitize(neg0)[1].total == 0 and np.array_equal(T.sanitize(neg0)[0], neg0)
    assert not T.is_clean(base[:, :, :3]) and not T.is_clean(base.astype(np.float64))

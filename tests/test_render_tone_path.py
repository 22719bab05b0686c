"""A render on the shadow-catching ground goes through the tone nodes' fast path (issue 10): its alpha is
never below 0 (the ground's shadow ratio is clamped at 1, GL and reference), so it passes `is_clean`, and
Bloom takes the clean RGBA frame as is with the same colours as the sliced RGB path."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from nodeibl.algo import render_gl as rg
from nodeibl.algo import render_ref as rr
from nodeibl.algo import tonemap as T
from nodeibl.algo import tonemap_gl as G
from nodeibl.datatypes import Image, Lights
from nodeibl.testing import run_node

sys.path.insert(0, str(Path(__file__).parent))
from test_render import ABOVE, ENV, IRR, SHADOW_CAM, SIZE, material_node, settings  # noqa: E402


def _lights(k: int = 24) -> Lights:
    rng = np.random.default_rng(5)
    d = rng.normal(size=(k, 3))
    d[:, 1] = np.abs(d[:, 1]) + 0.3
    return Lights(d / np.linalg.norm(d, axis=1, keepdims=True), rng.uniform(0.05, 1.0, (k, 3)))


@pytest.mark.parametrize("samples,fmt", [(4, "rgba16f"), (0, "rgba32f")])
def test_ground_render_alpha_is_never_negative(samples, fmt):
    o = material_node("diffuse", diffuse=IRR, mesh=ABOVE)
    img = rg.render_scene([o], ENV, _lights(), settings(camera=SHADOW_CAM, ground=True, shadow_lights=16,
                                                         samples=samples, format=fmt, width=128, height=128))
    a = img[..., 3]
    assert a.min() >= 0.0 and a.max() <= 1.0
    assert 0.05 < float((a > 0).mean()) < 0.9  # shadows and objects, and unshadowed ground with alpha 0
    assert T.is_clean(img)


def test_reference_ground_alpha_is_never_negative():
    o = material_node("diffuse", diffuse=IRR, mesh=ABOVE)
    ref = rr.render_reference([rr.Sphere((0, 1, 0), 1.0, o)], SHADOW_CAM, SIZE, SIZE, background=ENV,
                              lights=_lights(), ground=True, shadow_lights=16)
    assert ref[..., 3].min() >= 0.0 and ref[..., 3].max() > 0.2


def _frame(h: int = 40, w: int = 52) -> np.ndarray:
    rng = np.random.default_rng(9)
    px = (rng.random((h, w, 4)) ** 6 * 12).astype(np.float32)
    px[..., 3] = rng.random((h, w))
    return px


@pytest.mark.parametrize("method", ["multiscale", "seed"])
def test_gl_bloom_reads_only_rgb(method):
    px = _frame()
    args = (method, 1.0, 0.5, 0.5, 3.0, 4, True)
    rgb = G.bloom(np.ascontiguousarray(px[..., :3]), *args)
    rgba = G.bloom(px, *args, read_channels=4)
    assert rgba.shape == px.shape
    assert np.array_equal(rgba[..., :3], rgb)
    other = px.copy()
    other[..., 3] = 0.25
    assert np.array_equal(G.bloom(other, *args, read_channels=4)[..., :3], rgb)


@pytest.mark.parametrize("method", ["multiscale", "seed"])
def test_bloom_node_on_a_clean_rgba_frame_equals_the_sanitising_path(method):
    """Clean RGBA in: the whole frame goes up and RGBA comes back (alpha copied from the input); a frame
    with one negative alpha takes the old path (RGB slice, 3-channel read, alpha merged): same numbers."""
    px = _frame()
    out, ctx = run_node("Bloom", {"image": Image(px, {})}, method=method)
    assert ctx.stats["backend"] == "gpu"
    got = out["image"].pixels
    dirty = px.copy()
    dirty[0, 0, 3] = -1e-7
    slow = run_node("Bloom", {"image": Image(dirty, {})}, method=method)[0]["image"].pixels
    assert got.shape == px.shape and np.array_equal(got[..., 3], px[..., 3])
    assert np.array_equal(got[..., :3], slow[..., :3])
    want = T.bloom(px[..., :3], method, 1.0, 0.5, 0.5, 10.0, 6, True)
    assert np.abs(got[..., :3] - want).max() <= 2e-5 * float(want.max())

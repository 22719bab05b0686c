"""nodeibl.color: the one sRGB curve, luminance and grey broadcast, and its GLSL twin (shaders/color.glsl)."""

from __future__ import annotations

import numpy as np
import pytest

from nodeibl import color
from nodeibl.datatypes import Image


def test_srgb_encode_known_values():
    x = np.array([0.0, 0.0031308, 0.18, 0.5, 1.0, 4.0, -0.01], np.float32)
    want = [0.0, 0.0031308 * 12.92, 0.4613561, 0.7353570, 1.0, 1.055 * 4.0 ** (1 / 2.4) - 0.055, -0.1292]
    np.testing.assert_allclose(color.srgb_encode(x), want, rtol=2e-6, atol=1e-7)


def test_srgb_decode_inverts_encode_over_the_hdr_range():
    x = np.concatenate([np.linspace(0.0, 0.01, 101), np.geomspace(0.01, 1000.0, 400)]).astype(np.float32)
    np.testing.assert_allclose(color.srgb_decode(color.srgb_encode(x)), x, rtol=2e-5, atol=1e-8)
    # 8-bit code values: the familiar table entries
    np.testing.assert_allclose(color.srgb_decode(np.array([0, 10, 128, 255], np.float32) / 255),
                               [0.0, 0.0030353, 0.2158605, 1.0], rtol=1e-5, atol=1e-7)


def test_gamma_curves_are_inverse_and_finite_below_zero():
    x = np.array([-1.0, 0.0, 0.25, 1.0, 9.0], np.float32)
    enc = color.gamma_encode(x, 2.2)
    assert np.isfinite(enc).all() and enc[0] == 0.0
    np.testing.assert_allclose(color.gamma_decode(enc, 2.2)[1:], x[1:], rtol=1e-5)


def test_luminance_weights_and_grey():
    assert color.REC709_Y.sum() == pytest.approx(1.0, abs=1e-6)
    assert color.luminance(np.array([1.0, 0.0, 0.0], np.float32)) == pytest.approx(0.2126)
    assert color.luminance(np.ones((2, 2, 4), np.float32)).shape == (2, 2)
    grey = np.full((2, 3, 1), 0.7, np.float32)
    np.testing.assert_allclose(color.luminance(grey), 0.7)


@pytest.mark.parametrize("channels", [1, 2, 3, 4])
def test_as_rgb_broadcasts_grey_and_drops_alpha(channels):
    px = np.arange(2 * 2 * channels, dtype=np.float32).reshape(2, 2, channels)
    rgb = color.as_rgb(px)
    assert rgb.shape == (2, 2, 3)
    if channels < 3:
        np.testing.assert_array_equal(rgb, np.repeat(px[..., :1], 3, axis=-1))
    else:
        np.testing.assert_array_equal(rgb, px[..., :3])


def test_image_display_referred_flag():
    px = np.zeros((1, 1, 3), np.float32)
    assert not Image(px).display_referred
    assert Image(px, {"encoding": color.DISPLAY_ENCODING}).display_referred


def test_glsl_twin_matches_numpy():
    """shaders/color.glsl evaluated by the GPU equals nodeibl.color on the same values."""
    from nodeibl import gl

    ctx = gl.gl_context()
    x = np.concatenate([np.linspace(-0.05, 0.01, 64), np.geomspace(0.01, 500.0, 192)]).astype(np.float32)
    n = x.size
    src = gl.GLSL_VERSION + gl.shader_source("color.glsl") + """
layout(local_size_x = 64) in;
layout(std430, binding = 0) readonly buffer In { float xs[]; };
layout(std430, binding = 1) writeonly buffer Out { vec4 ys[]; };
void main() {
    uint i = gl_GlobalInvocationID.x;
    float v = xs[i];
    vec3 e = srgb_encode(vec3(v));
    ys[i] = vec4(e.x, srgb_decode(e).x, gamma_encode(vec3(v), 1.0 / 2.2).x, dot(vec3(v, 0.5 * v, 2.0 * v), LUMA));
}
"""
    prog = ctx.compute_shader(src)
    inp = ctx.buffer(x.tobytes())
    out = ctx.buffer(reserve=n * 16)
    try:
        inp.bind_to_storage_buffer(0)
        out.bind_to_storage_buffer(1)
        prog.run(n // 64)
        ctx.finish()
        got = np.frombuffer(out.read(), np.float32).reshape(n, 4)
    finally:
        inp.release()
        out.release()
        prog.release()
    np.testing.assert_allclose(got[:, 0], color.srgb_encode(x), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(got[:, 1], color.srgb_decode(color.srgb_encode(x)), rtol=2e-5, atol=1e-6)
    np.testing.assert_allclose(got[:, 2], color.gamma_encode(x, 2.2), rtol=1e-5, atol=1e-6)
    rgb = np.stack([x, 0.5 * x, 2.0 * x], axis=-1)
    np.testing.assert_allclose(got[:, 3], color.luminance(rgb), rtol=1e-5, atol=1e-6)


def test_srgb_decode_in_float64_is_the_float64_formula() -> None:
    # camera-response fitting (algo/merge.py) decodes in float64: the same curve, not rounded to float32
    z = np.linspace(0.0, 1.0, 256)
    got = color.srgb_decode(z, np.float64)
    assert got.dtype == np.float64
    np.testing.assert_array_equal(got, np.where(z <= 0.04045, z / 12.92, ((z + 0.055) / 1.055) ** 2.4))
    assert color.srgb_decode(z).dtype == np.float32

"""The viewer's display transform: the numpy reference (exposure, gamma, channel isolation, false
colour) and the GL shader compared against it, A/B wipe included; cube pixel readout."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from nodeibl.ui import preview
from tests._ui import render_rgb8


def test_display_reference_numbers():
    px = np.array([[[0.18, 0.5, 2.0]]], np.float32)
    assert preview.display(px).tolist() == preview.to_srgb8(px).tolist()
    # gamma 2 on 0.25 -> 0.5 before the sRGB curve
    assert preview.display(np.full((1, 1, 3), 0.25, np.float32), gamma=2.0)[0, 0, 0] == preview.to_srgb8(
        np.full((1, 1, 3), 0.5, np.float32))[0, 0, 0]
    # channels: r, g, b as grey; luminance with Rec. 709 weights; alpha from the alpha plane
    assert preview.display(px, channel="g")[0, 0].tolist() == [preview.to_srgb8(np.float32(0.5))] * 3
    lum = 0.2126 * 0.18 + 0.7152 * 0.5 + 0.0722 * 2.0
    assert preview.display(px, channel="luminance")[0, 0, 0] == preview.to_srgb8(np.float32(lum))
    assert preview.display(px, channel="a", alpha=np.array([[0.5]], np.float32))[0, 0, 0] == 188
    assert preview.display(px, channel="a")[0, 0, 0] == 255  # no alpha plane: opaque
    # false colour: middle grey sits mid-ramp (green-yellow boundary), +6 EV is white, -6 EV dark blue
    grey = np.full((1, 1, 3), 0.18, np.float32)
    assert preview.display(grey, false_colour=True)[0, 0].tolist() == [128, 230, 26]  # half of key 2 -> 3
    assert preview.display(grey * 64, false_colour=True)[0, 0].tolist() == [255, 255, 255]
    assert preview.display(grey / 64, false_colour=True)[0, 0].tolist() == [0, 0, 128]
    assert preview.display(grey / 64, exposure=6.0, false_colour=True)[0, 0].tolist() == [128, 230, 26]
    with pytest.raises(ValueError, match="unknown channel"):
        preview.display(px, channel="z")


@pytest.mark.parametrize("kw", [dict(exposure=-0.5, gamma=1.8), dict(channel="r"), dict(channel="b"),
                                dict(channel="luminance", exposure=1.0), dict(channel="a"),
                                dict(false_colour=True, exposure=0.5)])
def test_display_shader_matches_the_reference(gl, kw):
    from nodeibl.ui.display_gl import DisplayRenderer, ViewParams

    rng = np.random.default_rng(3)
    img = (rng.random((16, 24, 3)) ** 3 * 4).astype(np.float32)
    alpha = rng.random((16, 24)).astype(np.float32)
    with DisplayRenderer(gl) as r:
        r.set_image(img, alpha)
        out = render_rgb8(gl, lambda: r.draw((24, 16), ViewParams(**kw)), 24, 16)
        ref = preview.display(img, alpha=alpha, **kw)
        assert np.abs(out - ref).max() <= 2


def test_wipe_shows_b_right_of_the_line(gl):
    from nodeibl.ui.display_gl import DisplayRenderer, ViewParams

    a = np.full((8, 32, 3), 0.2, np.float32)
    b = np.full((4, 16, 3), 0.8, np.float32)  # a different size: drawn over A's rectangle
    with DisplayRenderer(gl) as r:
        r.set_image(a)
        r.set_image_b(b)
        out = render_rgb8(gl, lambda: r.draw((32, 8), ViewParams(wipe=12.0)), 32, 8)
        ref_a, ref_b = preview.display(a)[0, 0], preview.display(b)[0, 0]
        assert (out[:, :11] == ref_a).all() and (out[:, 13:] == ref_b).all()
        assert out[0, 12].tolist() == [255, 204, 51]  # the wipe line
        r.set_image_b(None)  # no B: no wipe
        out = render_rgb8(gl, lambda: r.draw((32, 8), ViewParams(wipe=12.0)), 32, 8)
        assert (out == ref_a).all()


def test_display_referred_images_are_decoded_by_the_shader(gl):
    from nodeibl.ui.display_gl import DisplayRenderer, ViewParams

    rng = np.random.default_rng(5)
    enc = rng.random((8, 16, 3)).astype(np.float32)  # sRGB-encoded values, as a tone mapper writes
    with DisplayRenderer(gl) as r:
        r.set_image(enc, encoded=True)
        out = render_rgb8(gl, lambda: r.draw((16, 8), ViewParams()), 16, 8)
        assert np.abs(out - np.round(enc * 255)).max() <= 1  # shown as stored
        assert np.abs(out - preview.display(enc, encoded=True)).max() <= 1
        out = render_rgb8(gl, lambda: r.draw((16, 8), ViewParams(exposure=-1.0, channel="luminance")), 16, 8)
        assert np.abs(out - preview.display(enc, -1.0, channel="luminance", encoded=True)).max() <= 2


def test_cube_wipe_in_lat_long_and_skybox(gl):
    from nodeibl.ui.display_gl import DisplayRenderer, ViewParams

    a = np.full((6, 8, 8, 3), 0.2, np.float32)
    b = np.full((6, 4, 4, 3), 0.7, np.float32)
    with DisplayRenderer(gl) as r:
        r.set_cube(a, latlong=True)
        r.set_cube_b(b)
        out = render_rgb8(gl, lambda: r.draw((16, 8), ViewParams(wipe=8.0)), 16, 8)
        ref_a = preview.display(a[0, :1, :1])[0, 0]
        ref_b = preview.display(b[0, :1, :1])[0, 0]
        assert (np.abs(out[:, :7] - ref_a) <= 1).all() and (np.abs(out[:, 9:] - ref_b) <= 1).all()
        r.set_cube_mode(latlong=False)  # the skybox splits at the same screen column
        out = render_rgb8(gl, lambda: r.draw((16, 8), ViewParams(wipe=8.0)), 16, 8)
        assert (np.abs(out[:, :7] - ref_a) <= 1).all() and (np.abs(out[:, 9:] - ref_b) <= 1).all()


def test_viewer_glsl_lives_in_the_shader_package():
    # the viewer's program is the package's viewer.frag (with color.glsl's sRGB curves), not inline text
    import pathlib

    from nodeibl.gl import shader_source

    src = shader_source("viewer.frag")
    assert "vec3 srgb_encode(vec3 x)" in src and "srgb_encode(clamp(x, 0.0, 1.0))" in src
    ui = pathlib.Path(__file__).resolve().parents[1] / "ui"
    assert not [p.name for p in ui.glob("*.py") if "void main()" in p.read_text(encoding="utf-8")]


def test_viewer_uploads_the_images_own_buffer_and_skips_unchanged_ones(gl):
    """An RGBA image is uploaded from its own buffer (no packed copy), an RGB one as a 3-channel
    texture (alpha reads 1); an array already uploaded (the wipe's B during a drag) is not uploaded
    again; whatever the path, the pixels shown are the reference's."""
    from nodeibl.datatypes import Image
    from nodeibl.ui.display_gl import DisplayRenderer, ViewParams

    rng = np.random.default_rng(7)
    img = Image((rng.random((16, 24, 4)) ** 2 * 3).astype(np.float32))
    rgb, alpha = preview.image_display(img)[0], preview.image_alpha(img)
    assert np.shares_memory(alpha, img.pixels)  # a view, not a copy
    r = DisplayRenderer(gl)
    uploads = []
    real = r._upload
    r._upload = lambda tex, a, al: uploads.append(a.shape) or real(tex, a, al)
    for kw in (dict(), dict(channel="a"), dict(channel="r", exposure=-1.0)):
        r.set_image(rgb, alpha)
        assert r.tex.components == 4
        out = render_rgb8(gl, lambda kw=kw: r.draw((24, 16), ViewParams(**kw)), 24, 16)
        assert np.abs(out - preview.display(img.pixels[..., :3], alpha=img.pixels[..., 3], **kw)).max() <= 2
    assert len(uploads) == 1  # the same buffer three times: uploaded once
    other_alpha = np.ascontiguousarray(alpha[::-1])  # RGB of one array, alpha of another: packed
    r.set_image(rgb, other_alpha)
    out = render_rgb8(gl, lambda: r.draw((24, 16), ViewParams(channel="a")), 24, 16)
    assert len(uploads) == 2 and np.abs(out - preview.display(rgb, channel="a", alpha=other_alpha)).max() <= 2
    rgb3 = np.ascontiguousarray(img.pixels[..., :3])
    r.set_image(rgb3)
    assert r.tex.components == 3
    for kw in (dict(), dict(channel="a")):
        out = render_rgb8(gl, lambda kw=kw: r.draw((24, 16), ViewParams(**kw)), 24, 16)
        assert np.abs(out - preview.display(rgb3, **kw)).max() <= 2
    b = np.full((4, 6, 3), 0.7, np.float32)
    n = len(uploads)
    r.set_image_b(b)
    r.set_image_b(b)
    assert len(uploads) == n + 1
    r.set_image_b(b.copy())  # new pixels of the same size: uploaded
    assert len(uploads) == n + 2
    r.set_image_b(None)
    r.set_image_b(b)
    assert len(uploads) == n + 3 and r.tex_b is not None
    r.release()


@pytest.mark.parametrize("with_alpha", [False, True])
def test_big_images_are_half_float_textures_that_match_the_reference(gl, monkeypatch, with_alpha):
    """Over HALF_ABOVE_BYTES the viewer's texture is half float, written in bands of rows: the same
    display as the reference (within 2 of 255, like float32), values past HALF_MAX clamped."""
    from nodeibl.ui import display_gl
    from nodeibl.ui.display_gl import DisplayRenderer, ViewParams

    monkeypatch.setattr(display_gl, "HALF_ABOVE_BYTES", 1024)
    monkeypatch.setattr(display_gl, "HALF_BAND_ROWS", 5)  # several bands, the last one short
    rng = np.random.default_rng(4)
    img = (rng.random((16, 24, 3)) ** 3 * 4).astype(np.float32)
    img[0, 0] = 1e6  # beyond half float: clamped to HALF_MAX, still white
    alpha = rng.random((16, 24)).astype(np.float32) if with_alpha else None
    with DisplayRenderer(gl) as r:
        r.set_image(img, alpha)
        assert r.tex.dtype == "f2" and r.tex.components == (4 if with_alpha else 3)
        for kw in (dict(exposure=-0.5, gamma=1.8), dict(channel="a"), dict(false_colour=True)):
            out = render_rgb8(gl, lambda kw=kw: r.draw((24, 16), ViewParams(**kw)), 24, 16)
            assert np.abs(out - preview.display(img, alpha=alpha, **kw)).max() <= 2
        out = render_rgb8(gl, lambda: r.draw((24, 16), ViewParams(exposure=-17.0)), 24, 16)
        assert out[0, 0].tolist() == preview.display(np.full((1, 1, 3), display_gl.HALF_MAX, np.float32),
                                                     exposure=-17.0)[0, 0].tolist()
        monkeypatch.setattr(display_gl, "HALF_ABOVE_BYTES", 1 << 30)
        r.set_image(img.copy(), alpha)  # small again: back to float32 (a new texture)
        assert r.tex.dtype == "f4"


@pytest.mark.parametrize("virtual", [None, (128.0, 64.0)])
def test_a_big_image_is_uploaded_only_where_the_view_shows_it(gl, monkeypatch, virtual):
    """Over REGION_ABOVE_BYTES only the part in view (and a margin) is a texture: the same picture
    as the whole image drawn, pans inside the margin upload nothing, a pan past it re-uploads."""
    from nodeibl.ui import display_gl
    from nodeibl.ui.display_gl import DisplayRenderer, ViewParams

    rng = np.random.default_rng(5)
    img = (rng.random((32, 64, 4)) ** 2 * 3).astype(np.float32)
    rgb, alpha = img[..., :3], img[..., 3]
    view = (24, 16)
    k = 1.0 if virtual is None else 2.0  # a stretched (display-resolution) value: frame px per image px

    def render(params: ViewParams, big: bool) -> tuple[np.ndarray, Any]:
        monkeypatch.setattr(display_gl, "REGION_ABOVE_BYTES", 1024 if big else 1 << 30)
        with DisplayRenderer(gl) as r:
            r.set_image(rgb, alpha)
            out = render_rgb8(gl, lambda: r.draw(view, params, virtual), *view)
            return out, (r.tex.size, r.region)

    for params in (ViewParams(scale=2.0, offset=(-40.0, -20.0)), ViewParams(scale=1.5, offset=(-100.0, -30.0)),
                   ViewParams(scale=1.6, offset=(3.0, -4.0), channel="a")):
        whole, _ = render(params, False)
        part, (size, region) = render(params, True)
        assert np.abs(part - whole).max() <= 1
        assert size[0] * size[1] < 64 * 32 and size == (region[2] - region[0], region[3] - region[1])
        assert region[4] == 1  # 1:1 or closer: every pixel
    monkeypatch.setattr(display_gl, "REGION_ABOVE_BYTES", 1024)
    with DisplayRenderer(gl) as r:
        r.set_image(rgb, alpha)
        p = ViewParams(scale=2.0 / k, offset=(-40.0, -20.0))
        r.draw(view, p, virtual)
        first, tex = r.region, r.tex
        p.offset = (-42.0, -21.0)  # a small pan: inside the margin
        r.draw(view, p, virtual)
        assert r.region == first
        p.offset = (-90.0, -20.0)  # past it: another part
        r.draw(view, p, virtual)
        assert r.region != first and r.region[0] > first[0]
        p.scale, p.offset = 0.3 / k, (0.0, 0.0)  # zoomed out: all of it, every 2nd pixel (3.3 per device px)
        r.draw(view, p, virtual)
        assert r.region == (0, 0, 64, 32, 2) and r.tex.size == (32, 16)
        got = np.frombuffer(r.tex.read(), np.float32).reshape(16, 32, 4)
        assert np.array_equal(got, img[1::2, 1::2])  # the middle pixel of each 2x2 block
        _ = tex


def test_a_big_image_is_let_go_of_when_another_is_shown(gl, monkeypatch):
    """`forget_big` (the GL canvas calls it as a new value arrives, before the next paint): the big A
    kept for region uploads is released at once, unless it is the image shown again (no re-upload)."""
    import weakref

    from nodeibl.ui import display_gl
    from nodeibl.ui.display_gl import DisplayRenderer, ViewParams

    monkeypatch.setattr(display_gl, "REGION_ABOVE_BYTES", 1024)
    img = np.ones((32, 64, 3), np.float32)
    old = weakref.ref(img)
    with DisplayRenderer(gl) as r:
        r.set_image(img)
        r.draw((24, 16), ViewParams(scale=2.0), None)
        r.forget_big(img)  # the same image again: kept
        assert r._big is not None and r._big[0] is img
        r.forget_big(None)
        del img
        assert old() is None and r._big is None and r.region is None

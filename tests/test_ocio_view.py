"""The viewer's OCIO display/view menu: what reaches the screen equals OCIO's display values."""

from __future__ import annotations

import os

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from nodeibl.algo import ocio  # noqa: E402
from nodeibl.datatypes import Cube, Image  # noqa: E402
from nodeibl.ui import ocio_view, preview  # noqa: E402
from nodeibl.ui.viewport import Viewport  # noqa: E402

VIEW = "sRGB - Display / ACES 2.0 - SDR 100 nits (Rec.709)"


@pytest.fixture(autouse=True)
def _builtin_config(monkeypatch):
    monkeypatch.delenv("OCIO", raising=False)


def hdr(h: int = 16, w: int = 32) -> np.ndarray:
    rng = np.random.default_rng(3)
    return (rng.random((h, w, 3)) ** 3 * 20).astype(np.float32)


@pytest.mark.parametrize("exposure", [0.0, -1.5, 2.0])
def test_canvas_shows_ocio_display_values(exposure):
    sel = ocio.resolve(view="ACES 2.0 - SDR 100 nits (Rec.709)")
    rgb = hdr()
    kind, shown, faces, step = ocio_view.display_arrays(sel, Image(rgb), exposure)
    assert (kind, faces, step) == ("image", None, 1)
    screen = preview.to_srgb8(shown, exposure)  # the canvas' own exposure + sRGB stage
    want = np.round(np.clip(ocio.apply(sel, rgb * 2.0**exposure, exact=True), 0, 1) * 255)
    assert np.abs(screen.astype(int) - want).max() <= 1


def test_cubes_large_images_and_display_referred_images():
    sel = ocio.resolve()
    faces = np.stack([hdr(8, 8)] * 6)
    kind, _, shown, step = ocio_view.display_arrays(sel, Cube(faces), 0.0)
    assert kind == "cube" and shown.shape == faces.shape and step == 1
    want = np.round(np.clip(ocio.apply(sel, faces, exact=True), 0, 1) * 255)
    assert np.abs(preview.to_srgb8(shown).astype(int) - want).max() <= 1
    big = Image(np.ones((1100, 2200, 3), np.float32))  # 2.4 Mpixel > MAX_PIXELS: shrunk 2x
    _, shown, _, step = ocio_view.display_arrays(sel, big, 0.0)
    assert step == 2 and shown.shape == (550, 1100, 3)
    _, _, faces_shown, step = ocio_view.display_arrays(sel, Cube(np.ones((6, 300, 300, 3), np.float32)), 0.0)
    assert step == 2 and faces_shown.shape == (6, 150, 150, 3)
    assert ocio_view.display_arrays(sel, Image(hdr(), {"encoding": "display"}), 0.0) is None


def test_viewport_menu_switches_the_view(qtbot):
    vp = Viewport(use_gl=False)
    qtbot.addWidget(vp)
    items = [vp.ocio_view.itemText(i) for i in range(vp.ocio_view.count())]
    assert items[0] == ocio_view.BUILTIN and VIEW in items
    rgb = hdr()
    vp.show_value("n", Image(rgb))
    np.testing.assert_array_equal(vp.canvas.rgb, rgb)  # built-in: linear values, sRGB in the canvas
    vp.ocio_view.setCurrentText(VIEW)
    sel = vp.ocio_view.selection()
    assert sel.view == "ACES 2.0 - SDR 100 nits (Rec.709)"
    want = np.round(np.clip(ocio.apply(sel, rgb, exact=True), 0, 1) * 255)
    assert np.abs(preview.to_srgb8(vp.canvas.rgb).astype(int) - want).max() <= 1
    vp.exposure.setValue(1.0)
    want = np.round(np.clip(ocio.apply(sel, rgb * 2, exact=True), 0, 1) * 255)
    assert np.abs(preview.to_srgb8(vp.canvas.rgb, 1.0).astype(int) - want).max() <= 1
    vp.ocio_view.setCurrentText(ocio_view.BUILTIN)
    np.testing.assert_array_equal(vp.canvas.rgb, rgb)


def test_gl_display_renderer_shows_the_ocio_view():
    """The GL canvas' own shader (exposure + sRGB) on our values draws OCIO's display values."""
    from nodeibl.gl import gl_context
    from nodeibl.ui.display_gl import DisplayRenderer, ViewParams

    gl = gl_context()
    sel = ocio.resolve(view="ACES 2.0 - SDR 100 nits (Rec.709)")
    rgb = hdr(24, 40)
    _, shown, _, _ = ocio_view.display_arrays(sel, Image(rgb), 0.5)
    r = DisplayRenderer(gl)
    r.set_image(shown)
    fbo = gl.simple_framebuffer((40, 24), components=4)
    fbo.use()
    r.draw((40, 24), ViewParams(exposure=0.5))
    out = np.frombuffer(fbo.read(components=3), np.uint8).reshape(24, 40, 3)[::-1].astype(int)
    fbo.release()
    r.release()
    want = np.round(np.clip(ocio.apply(sel, rgb * 2**0.5, exact=True), 0, 1) * 255)
    assert np.abs(out - want).max() <= 1

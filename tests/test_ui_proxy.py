"""Drag-time proxy: the viewed node recomputed on box-filtered inputs while a slider is dragged,
stretched over the full frame, then replaced by the full-resolution result when the drag ends."""

from __future__ import annotations

import os

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from nodeibl.context import CancelToken  # noqa: E402
from nodeibl.datatypes import Image  # noqa: E402
from nodeibl.graph import Graph  # noqa: E402
from nodeibl.scheduler import Engine  # noqa: E402
from nodeibl.ui import proxy  # noqa: E402
from tests._ui import main_window  # noqa: E402
from tests.test_ui_editor import add, port, settle  # noqa: E402


def test_box_down_is_the_block_mean():
    px = np.arange(6 * 8 * 3, dtype=np.float32).reshape(6, 8, 3)
    small = proxy.box_down(Image(px, {"encoding": "display"}), 2)
    assert small.pixels.shape == (3, 4, 3) and small.meta == {"encoding": "display"}
    assert np.allclose(small.pixels[1, 2], px[2:4, 4:6].mean(axis=(0, 1)))
    big = np.random.default_rng(2).random((40, 45, 4)).astype(np.float32)  # factor 7: the block-row path
    small = proxy.box_down(Image(big), 7)
    assert small.pixels.shape == (5, 6, 4)
    assert np.allclose(small.pixels, big[:35, :42].reshape(5, 7, 6, 7, 4).mean(axis=(1, 3)), atol=1e-6)
    lim = proxy.PROXY_PX
    assert proxy.shrink_factor(Image(np.zeros((lim, lim, 3), np.float32))) == 1
    assert proxy.shrink_factor(Image(np.zeros((lim + 1, 10, 3), np.float32))) == 2
    assert proxy.shrink_factor(Image(np.zeros((10, 3 * lim - 5, 3), np.float32))) == 3


def test_proxy_of_a_tone_mapper_matches_it_on_the_shrunk_input(tmp_path):
    g = Graph(tmp_path)
    g.add_node("Constant", "c", {"width": 3 * proxy.PROXY_PX, "height": 600, "color": [0.2, 0.5, 1.5]})
    g.add_node("SCurve", "t", {"sigma": 0.7, "backend": "numpy"})
    g.connect("c", "image", "t", "image")
    e = Engine()
    full = e.evaluate(g, ["t"]).output("t")
    got = proxy.evaluate_proxy(e, g, "t", CancelToken())
    assert got is not None
    small, factor, full_size = got
    assert full_size == (3 * proxy.PROXY_PX, 600)
    assert factor == 3 and small.pixels.shape[:2] == (200, proxy.PROXY_PX)
    assert np.allclose(small.pixels[0, 0], full.pixels[0, 0], atol=1e-6)  # a flat image: the same values
    g.set_param("c", "width", proxy.PROXY_PX)
    g.set_param("c", "height", 200)
    assert proxy.evaluate_proxy(e, g, "t", CancelToken()) is None  # small enough: no proxy


@pytest.fixture
def win(qtbot, tmp_path, monkeypatch):
    yield from main_window(qtbot, tmp_path, monkeypatch)


def test_slider_drag_shows_a_proxy_then_the_full_result(win, qtbot):
    add(win, "Constant", "c", {"width": 1100, "height": 600})  # 1100 / PROXY_PX (384): 1/3
    add(win, "SCurve", "t", {"backend": "numpy"}, (250, 0))
    win.scene.try_connect(port(win, "c", "image", True), port(win, "t", "image", False))
    win.set_view("t")
    settle(qtbot, win)
    size = win.viewport.canvas.size_px
    assert size == (1100, 600)
    win.scene.select_nodes(["t"])
    ed = win.params.editors["sigma"]
    seen = []
    win.evaluator.resultReady.connect(lambda r: seen.append((r.phase, r.proxy)))
    ed.slider.setSliderDown(True)
    ed.slider.setValue(ed.slider.value() + 40)
    qtbot.waitUntil(lambda: ("view", (1100, 600)) in seen, timeout=10000)
    qtbot.waitUntil(lambda: win.viewport.proxy == 3, timeout=5000)
    assert win.viewport.canvas.size_px == size  # stretched over the full frame: no re-fit
    assert "proxy 1/3" in win.viewport.title.text()
    ed.slider.setSliderDown(False)  # release: full resolution
    settle(qtbot, win)
    assert win.viewport.proxy == 1 and win.viewport.value.width == 1100
    assert win.doc.undo.undoText() == "Set sigma"

"""The viewer's display resolution (ui/resolution.py): the factor chosen from the viewer's size and
zoom, the viewed node computed on box-filtered inputs at that factor (numbers), the label, full
resolution on a zoom to 1:1 (and in the readout there), writes at full resolution, superseded
results leaving the caches, and only changed nodes running."""

from __future__ import annotations

import os

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from PySide6.QtCore import QPointF  # noqa: E402

from nodeibl.algo import tonemap as ref  # noqa: E402
from nodeibl.datatypes import Image  # noqa: E402
from nodeibl.io.images import read_image, write_image  # noqa: E402
from nodeibl.ui import commands, proxy, resolution  # noqa: E402
from nodeibl.ui.resolution import Zoom, factor_for, fit_scale  # noqa: E402
from tests._ui import main_window  # noqa: E402
from tests.test_ui_editor import add, port, settle  # noqa: E402

W, H = 1536, 768  # "big" in these tests: DISPLAY_MIN_PX is lowered below it


def test_factor_from_the_viewers_size_and_zoom():
    full, view = (8192, 4096), (1150, 520)
    assert fit_scale(full, view) == pytest.approx(0.96 * 520 / 4096)
    # a newly viewed 8K frame is fitted: 0.122 device px per pixel, 8.2 pixels per device px -> 1/8
    assert factor_for(full, Zoom(1.0, view, (0, 0))) == 8
    assert factor_for(full, Zoom(1.0, (2400, 1200), (1, 1))) == 2  # a bigger viewer: 3.6 px -> 1/2
    assert factor_for(full, Zoom(0.25, view, full)) == 4  # the zoom of the frame shown is kept
    assert factor_for(full, Zoom(0.3, view, full)) == 2
    assert factor_for(full, Zoom(0.5, view, full)) == 2
    assert factor_for(full, Zoom(0.51, view, full)) == 1  # under 2 px per device px: full resolution
    assert factor_for(full, Zoom(1.0, view, full)) == 1 and factor_for(full, Zoom(4.0, view, full)) == 1
    assert factor_for((2048, 2048), Zoom(0.05, view, (2048, 2048))) == 1  # 4 Mpx and less: always full
    assert factor_for((2050, 2048), Zoom(0.05, view, (2050, 2048))) == 16
    assert factor_for(full, None) == 1


@pytest.fixture
def big(monkeypatch):
    monkeypatch.setattr(resolution, "DISPLAY_MIN_PX", 100_000)


@pytest.fixture
def win(qtbot, tmp_path, monkeypatch, big):
    yield from main_window(qtbot, tmp_path, monkeypatch, size=(900, 640))  # a viewer of about 930 x 300: 1/2


def _ramp(path, scale: float = 1.0):
    y, x = np.mgrid[0:H, 0:W].astype(np.float32)
    px = np.stack([x / W * 4, y / H * 2, 0.05 + (x * y) % 7 / 7], -1).astype(np.float32) * np.float32(scale)
    write_image(path, px, precision="float")
    return read_image(path, 2**30)[0][..., :3]


def _graph(win, tmp_path):
    src = _ramp(tmp_path / "ramp.exr")
    add(win, "HDRLoad", "load", {"path": str(tmp_path / "ramp.exr")})
    add(win, "SCurve", "t", {"sigma": 0.6, "backend": "numpy"}, (250, 0))
    add(win, "Save", "s", {"path": "out/t.exr"}, (500, 0))
    win.scene.try_connect(port(win, "load", "image", True), port(win, "t", "image", False))
    win.scene.try_connect(port(win, "t", "image", True), port(win, "s", "image", False))
    win.set_view("t")
    return src


def _shown_at(win, factor: int, qtbot) -> None:
    qtbot.waitUntil(lambda: win.viewport.value is not None and (win.viewport.proxy if win.viewport.display else 1)
                    == factor and win.evaluator.idle(), timeout=20000)
    settle(qtbot, win)


def test_display_resolution_numbers_label_zoom_readout_and_full_writes(win, qtbot, tmp_path):
    src = _graph(win, tmp_path)
    settle(qtbot, win)
    vp = win.viewport
    f = factor_for((W, H), vp.zoom())
    assert f >= 2 and vp.display and vp.proxy == f and vp.canvas.size_px == (W, H)
    # the node's own compute on the box-filtered input: the reference S-curve of the block means
    small = proxy.box_down(Image(src), f).pixels
    assert vp.value.pixels.shape == (H // f, W // f, 3)
    np.testing.assert_allclose(vp.value.pixels, ref.scurve(small, 0.9, 0.6), atol=2e-6)
    assert f"shown at 1/{f} ({W // f}x{H // f})" in vp.title.text() and f"t: image {W}x{H}x3" in vp.title.text()
    assert vp.resolution.text() == f"shown at 1/{f} ({W // f}x{H // f}) · zoom in to 1:1 for full resolution"
    assert win.last_reports["t"].stats["viewer_resolution"].startswith(f"1/{f} ")
    key = win.evaluator.engine.plan(win.doc.graph, ["t"]).keys["t"]
    assert key not in win.evaluator.engine.memory  # display results are not the engine's
    # zoom in to 1:1: full resolution, and the readout reads full-resolution pixels
    c = vp.canvas
    c.zoom_at(QPointF(c.width() / 2, c.height() / 2), 1.0 / c.params.scale)
    _shown_at(win, 1, qtbot)
    assert vp.value.pixels.shape == (H, W, 3) and "1/" not in vp.title.text() and vp.resolution.text() == ""
    assert key in win.evaluator.engine.memory
    full = ref.scurve(src, 0.9, 0.6)
    c.last_pos = QPointF(*((np.array([701.5, 333.5]) * c.params.scale + c.params.offset) / c.devicePixelRatioF()))
    vp.update_readout()
    assert vp.info.text().startswith("(701, 333)")
    assert all(f"{v:.4g}" in vp.info.text() for v in full[333, 701])
    # back out: display resolution again; the full result (not superseded) stays cached
    c.fit()
    _shown_at(win, f, qtbot)
    assert key in win.evaluator.engine.memory
    # an explicit Write gets full resolution
    results = []
    win.writer.finished.connect(results.append)
    assert win.writer.write(["s"])
    qtbot.waitUntil(lambda: bool(results), timeout=20000)
    written = read_image(tmp_path / "out" / "t.exr", 2**30)[0]
    assert written.shape[:2] == (H, W)
    np.testing.assert_allclose(written[..., :3], full, atol=1e-3)


def test_superseded_results_leave_the_caches_and_only_changed_nodes_run(win, qtbot, tmp_path):
    src = _graph(win, tmp_path)
    settle(qtbot, win)
    vp, c, engine = win.viewport, win.viewport.canvas, win.evaluator.engine
    f = vp.proxy
    assert vp.display
    assert proxy.shrunk_bytes() == (H // f) * (W // f) * 3 * 4  # the probe at 1/f, nothing else
    c.zoom_at(QPointF(c.width() / 2, c.height() / 2), 1.0 / c.params.scale)
    _shown_at(win, 1, qtbot)
    k1 = engine.plan(win.doc.graph, ["t"]).keys["t"]
    assert k1 in engine.memory
    seen = []
    win.evaluator.resultReady.connect(lambda r: seen.append((r.phase, r.display)))
    win.doc.undo.push(commands.SetParams(win.doc, "t", {"sigma": 0.8}))  # a change at 1:1
    _shown_at(win, 1, qtbot)
    k2 = engine.plan(win.doc.graph, ["t"]).keys["t"]
    assert k2 in engine.memory and k1 not in engine.memory  # the superseded full result left
    assert seen[:2] == [("view", True), ("view", False)]  # first at display resolution, then full
    np.testing.assert_allclose(vp.value.pixels, ref.scurve(src, 0.9, 0.8), atol=2e-6)
    assert win.last_reports["load"].status == "cached"  # only the changed node ran
    c.fit()
    _shown_at(win, f, qtbot)
    win.doc.undo.push(commands.SetParams(win.doc, "t", {"sigma": 1.1}))  # a change zoomed out
    _shown_at(win, f, qtbot)
    assert k2 not in engine.memory  # superseded by the display-resolution result shown now
    assert win.last_reports["load"].status == "cached"
    np.testing.assert_allclose(vp.value.pixels, ref.scurve(proxy.box_down(Image(src), f).pixels, 0.9, 1.1),
                               atol=2e-6)
    # a new upstream result: the shrunk inputs of the old one leave
    _ramp(tmp_path / "ramp2.exr", 2.0)
    win.doc.undo.push(commands.SetParams(win.doc, "load", {"path": str(tmp_path / "ramp2.exr")}))
    _shown_at(win, f, qtbot)
    assert proxy.shrunk_bytes() == (H // f) * (W // f) * 3 * 4


def test_small_images_and_nodes_without_image_inputs_stay_full(win, qtbot, tmp_path, monkeypatch):
    _graph(win, tmp_path)
    win.set_view("load")  # a loader: nothing to box-filter, shown as it is
    settle(qtbot, win)
    assert not win.viewport.display and win.viewport.value.width == W
    monkeypatch.setattr(resolution, "DISPLAY_MIN_PX", W * H)
    win.set_view("t")
    settle(qtbot, win)
    assert not win.viewport.display and win.viewport.value.width == W and "1/" not in win.viewport.title.text()


@pytest.mark.parametrize("drag", [False, True])
def test_old_full_result_is_gone_when_the_new_full_job_starts(win, qtbot, tmp_path, drag):
    """Issue 10: at 1:1 a change shows at display resolution first so that, when the full-size job
    starts, nothing holds the superseded full-size array any more (not the viewer, the canvas, the
    window's last result, the engine's cache): probe + one result, never two (a weakref on the old
    array, checked on the worker thread as the full evaluation starts; a slider drag too)."""
    import weakref

    _graph(win, tmp_path)
    settle(qtbot, win)
    vp, c, ev = win.viewport, win.viewport.canvas, win.evaluator
    c.zoom_at(QPointF(c.width() / 2, c.height() / 2), 1.0 / c.params.scale)
    _shown_at(win, 1, qtbot)
    old = weakref.ref(vp.value.pixels)
    alive: list[bool] = []
    evaluate = ev._evaluate

    def spy(job, targets, token):
        if "t" in targets and job.view == "t" and not alive:
            alive.append(old() is not None)  # the full-resolution job of the viewed node starts
        return evaluate(job, targets, token)

    ev._evaluate = spy
    win.dragging = drag  # a slider move at 1:1 (evaluated in full, no proxy) or a plain edit
    win.use_proxy = False
    win.doc.undo.push(commands.SetParams(win.doc, "t", {"sigma": 0.8}))
    win.dragging = False
    _shown_at(win, 1, qtbot)
    assert alive == [False]
    assert vp.value.pixels.shape == (H, W, 3)

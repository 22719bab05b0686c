"""Viewer gaps of the drag-time proxy work: the wipe's B stays during a proxy drag, the skybox
readout reads B on B's side of the wipe, and the overall progress bar covers the whole job."""

from __future__ import annotations

import os

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from PySide6.QtCore import QPointF  # noqa: E402

from nodeibl.datatypes import Cube, Image  # noqa: E402
from nodeibl.graph import Graph  # noqa: E402
from nodeibl.scheduler import Engine  # noqa: E402
from nodeibl.ui import preview  # noqa: E402
from nodeibl.ui.evaluator import Evaluator, Job  # noqa: E402
from nodeibl.ui.viewport import Viewport  # noqa: E402
from tests._ui import main_window  # noqa: E402
from tests.test_ui_editor import add, port, settle  # noqa: E402


@pytest.fixture
def win(qtbot, tmp_path, monkeypatch):
    yield from main_window(qtbot, tmp_path, monkeypatch)


def _start_sigma_drag(win, qtbot):
    """Select the S-curve 't', press its sigma slider and move it: (the editor, the first proxy result)."""
    win.scene.select_nodes(["t"])
    ed = win.params.editors["sigma"]
    seen = []
    win.evaluator.resultReady.connect(lambda r: seen.append(r))
    ed.slider.setSliderDown(True)
    ed.slider.setValue(ed.slider.value() + 40)
    qtbot.waitUntil(lambda: any(r.proxy for r in seen), timeout=10000)
    qtbot.waitUntil(lambda: win.viewport.proxy == 3, timeout=5000)
    return ed, next(r for r in seen if r.proxy)


def test_proxy_drag_keeps_the_wipe_b(win, qtbot):
    add(win, "Constant", "c", {"width": 1100, "height": 600, "color": [0.2, 0.2, 0.2]})  # proxy 1/3
    add(win, "SCurve", "t", {"backend": "numpy"}, (250, 0))
    add(win, "Constant", "b", {"width": 1100, "height": 600, "color": [1.0, 0.0, 0.0]}, (0, 200))
    win.scene.try_connect(port(win, "c", "image", True), port(win, "t", "image", False))
    win.set_view("b")
    settle(qtbot, win)
    win.set_view("t")  # B: the node viewed before
    win.viewport.wipe.setChecked(True)
    settle(qtbot, win)
    assert win.viewport.node_b == "b" and win.viewport.value_b is not None
    ed, r = _start_sigma_drag(win, qtbot)
    assert r.compare == "b" and isinstance(r.compare_value, Image) and r.compare_value.width == 1100
    vp = win.viewport
    assert vp.value_b is r.compare_value and vp.canvas.rgb_b is not None
    assert "B: b" in vp.title.text() and "proxy 1/3" in vp.title.text()
    shown = vp.canvas.display_array()  # proxy resolution (367 x 200), the line at full-frame x 550
    assert shown.shape[:2] == (200, 366)
    want_a = preview.display(vp.canvas.rgb[:1, :1], encoded=vp.canvas.encoded)[0, 0]
    want_b = preview.display(np.array([[[1.0, 0.0, 0.0]]], np.float32))[0, 0]
    assert (shown[:, :182] == want_a).all() and (shown[:, 185:] == want_b).all()
    assert shown[0, 183].tolist() == [255, 204, 51]  # the wipe line at 550 / 3
    vp.canvas.last_pos = QPointF(0, 0)
    vp.canvas.params.scale, vp.canvas.params.offset = 1.0, (0.0, 0.0)
    vp.canvas.last_pos = QPointF(900 / vp.canvas.devicePixelRatioF(), 10)
    assert vp.readout().startswith("B (900, 10)  1  0  0")  # B's own pixel, in full-frame pixels
    ed.slider.setSliderDown(False)
    settle(qtbot, win)
    assert win.viewport.proxy == 1 and win.viewport.value_b is not None


def _cube(value: float, n: int = 8) -> Cube:
    return Cube(np.full((6, n, n, 3), value, np.float32))


def test_skybox_readout_reads_b_right_of_the_wipe(qtbot, monkeypatch):
    vp = Viewport(use_gl=False)
    qtbot.addWidget(vp)
    vp.resize(400, 300)
    vp.show()
    monkeypatch.setattr(vp.canvas, "_skybox", lambda: True)  # the GL canvas's skybox mode
    vp.show_value("a", _cube(0.25), node_b="b", value_b=_cube(2.0))
    c = vp.canvas
    c.params.scale, c.params.offset, c.params.wipe = 1.0, (0.0, 0.0), 100.0
    dpr = c.devicePixelRatioF()
    c.last_pos = QPointF(50 / dpr, 60 / dpr)
    left = vp.readout()
    c.last_pos = QPointF(150 / dpr, 60 / dpr)
    right = vp.readout()
    assert left.startswith("dir (") and left.endswith("0.25  0.25  0.25")
    assert right.startswith("B dir (") and right.endswith("2  2  2")
    c.params.wipe = None  # no wipe: A everywhere
    assert vp.readout().endswith("0.25  0.25  0.25")
    vp.show_value("a", _cube(0.25), node_b="b", value_b=Image(np.ones((4, 8, 3), np.float32)))
    c.params.wipe = 100.0
    assert vp.readout().endswith("0.25  0.25  0.25")  # B is not a cube: nothing to read on its side


def test_overall_progress_covers_the_whole_job(qtbot, tmp_path):
    """Two engine calls (the viewed node, then the rest): one bar from 0 to 1, not two."""
    g = Graph(tmp_path)
    g.add_node("Constant", "c", {"width": 8, "height": 8})
    g.add_node("SCurve", "t", {"backend": "numpy"})
    g.connect("c", "image", "t", "image")
    g.add_node("Constant", "d", {"width": 8, "height": 4})  # not c's twin: a node of its own in the cache
    g.add_node("Exposure", "e", {"backend": "numpy"})
    g.connect("d", "image", "e", "image")
    ev = Evaluator(Engine())
    try:
        seen: list[tuple[str, float]] = []
        ev.jobProgress.connect(lambda f: seen.append(("progress", f)))
        ev.resultReady.connect(lambda r: seen.append((r.phase, 0.0)))
        ev.request(Job(g, "t", generation=1))
        qtbot.waitUntil(lambda: any(p == "all" for p, _ in seen), timeout=10000)
        fr = [f for p, f in seen if p == "progress"]
        assert fr == sorted(fr) and fr[0] == 0.0 and fr[-1] == 1.0
        at_view = max(f for p, f in seen[:[p for p, _ in seen].index("view")] if p == "progress")
        assert at_view == pytest.approx(0.5)  # two of the job's four nodes
        assert ev.engine.pending(g, ["t", "e"]) == []  # everything is cached now
        g.set_param("c", "intensity", 2.0)
        assert ev.engine.pending(g, ["t", "e"]) == ["c", "t"]
    finally:
        ev.shutdown(5.0)


def test_progress_bar_follows_the_job_and_appears_only_for_slow_jobs(win, qtbot):
    add(win, "Constant", "c", {"width": 8, "height": 8})
    add(win, "SCurve", "t", {"backend": "numpy"}, (250, 0))
    win.scene.try_connect(port(win, "c", "image", True), port(win, "t", "image", False))
    shown = []
    win.evaluator.busyChanged.connect(lambda b: shown.append(win.progress_bar.isVisible()))
    win.set_view("t")
    settle(qtbot, win)
    assert win.progress_bar.value() == 1000  # the whole job done
    assert not win.progress_bar.isVisible() and not any(shown)  # a quick job never shows the bar


def test_a_drag_keeps_only_its_latest_result_cached(qtbot, tmp_path):
    """Each drag move's result supersedes the previous move's in the memory cache; the result from
    before the drag (undo goes back to it) and the last move's stay."""
    g = Graph(tmp_path)
    g.add_node("Constant", "c", {"width": 16, "height": 8})
    g.add_node("SCurve", "t", {"backend": "numpy"})
    g.connect("c", "image", "t", "image")
    ev = Evaluator(Engine())
    try:
        keys = []
        done = []
        ev.resultReady.connect(lambda r: done.append(r) if r.phase == "view" else None)
        for i, (sigma, drag) in enumerate(((0.5, False), (0.6, True), (0.7, True), (0.8, True))):
            g.set_param("t", "sigma", sigma)
            ev.request(Job(g.copy(), "t", generation=i, drag=drag))
            qtbot.waitUntil(lambda i=i: any(r.generation == i for r in done), timeout=10000)
            keys.append(next(r for r in done if r.generation == i).reports["t"].key)
        qtbot.waitUntil(ev.idle, timeout=5000)
        cached = [k in ev.engine.memory for k in keys]
        assert cached == [True, False, False, True]
        assert len(ev.engine.memory) == 3  # c, t from before the drag, t of the last move
    finally:
        ev.shutdown(5.0)


def test_a_b_downstream_of_the_drag_is_kept_not_recomputed(win, qtbot):
    """B = a node after the dragged one: evaluating it would compute the dragged node at full
    resolution on every move, so the window keeps the B it shows until the full result comes."""
    add(win, "Constant", "c", {"width": 1100, "height": 600})
    add(win, "SCurve", "t", {"backend": "numpy"}, (250, 0))
    add(win, "Exposure", "e", {"backend": "numpy", "exposure": 1.0}, (500, 0))
    win.scene.try_connect(port(win, "c", "image", True), port(win, "t", "image", False))
    win.scene.try_connect(port(win, "t", "image", True), port(win, "e", "image", False))
    win.set_view("e")
    settle(qtbot, win)
    win.set_view("t")
    win.viewport.wipe.setChecked(True)
    settle(qtbot, win)
    before = win.viewport.value_b
    assert win.viewport.node_b == "e" and before is not None
    ed, r = _start_sigma_drag(win, qtbot)
    assert r.compare == "e" and r.compare_value is None
    assert win.viewport.value_b is before  # kept
    assert win.evaluator.engine.pending(win.doc.graph, ["t"]) == ["t"]  # no full-resolution t was made
    ed.slider.setSliderDown(False)
    settle(qtbot, win)
    assert win.viewport.proxy == 1 and win.viewport.value_b is not before  # the new full B

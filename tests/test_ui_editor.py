"""The editor's model/view on the offscreen Qt platform: every edit through undo commands, the param
panel, files, errors in the log, evaluation in the worker thread, coalescing and cancellation."""

from __future__ import annotations

import os

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import json  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from PySide6.QtCore import QPointF, Qt  # noqa: E402

from nodeibl.datatypes import Cube, Image  # noqa: E402
from nodeibl.graph import Graph  # noqa: E402
from nodeibl.params import Float  # noqa: E402
from nodeibl.registry import BUILTINS, Input, NodeType, Output  # noqa: E402
from nodeibl.ui import commands  # noqa: E402
from nodeibl.ui.items import NodeItem  # noqa: E402
from nodeibl.ui.mainwindow import MainWindow  # noqa: E402
from tests._ui import main_window  # noqa: E402

THREADS: list[str] = []


class UiTestCubeSink(NodeType):
    type_name = "UiTestCubeSink"
    doc = "test node: takes a cube, returns its mean as a 1x1 image"
    inputs = (Input("cube", "cube"),)
    outputs = (Output("image", "image"),)

    def compute(self, ctx, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        return {"image": Image(inputs["cube"].faces.mean(axis=(0, 1, 2))[None, None, :3])}


class UiTestCubeSource(NodeType):
    type_name = "UiTestCubeSource"
    doc = "test node: a constant cube"
    outputs = (Output("cube", "cube"),)
    params = (Float("value", 0.5, "texel value", min=0.0, soft_max=2.0),)

    def compute(self, ctx, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        return {"cube": Cube(np.full((6, 4, 4, 3), params["value"], np.float32))}


class UiTestCamera(NodeType):
    type_name = "UiTestCamera"
    doc = "test node: an image whose pixels are (yaw, pitch, distance)"
    inputs = (Input("image", "image", optional=True),)
    outputs = (Output("image", "image"),)
    params = (Float("yaw", 0.0, "deg", min=-180.0, max=180.0), Float("pitch", 10.0, "deg", min=-89.0, max=89.0),
              Float("distance", 3.0, "units", min=0.1, max=100.0))

    def compute(self, ctx, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        THREADS.append(threading.current_thread().name)
        px = np.array([params["yaw"], params["pitch"], params["distance"]], np.float32)
        return {"image": Image(np.broadcast_to(px, (8, 16, 3)).copy())}


class UiTestSlow(NodeType):
    type_name = "UiTestSlow"
    doc = "test node: takes `seconds`, checking for cancellation"
    inputs = (Input("image", "image"),)
    outputs = (Output("image", "image"),)
    params = (Float("seconds", 0.5, "run time", min=0.0), Float("gain", 1.0, "multiplier"))

    def compute(self, ctx, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        SLOW_RUNS.append(("started", params["gain"]))
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < params["seconds"]:
            ctx.progress((time.perf_counter() - t0) / max(params["seconds"], 1e-6), "sleeping")
            time.sleep(0.01)
        SLOW_RUNS.append(("finished", params["gain"]))
        return {"image": Image(inputs["image"].pixels * np.float32(params["gain"]))}


SLOW_RUNS: list[tuple[str, float]] = []

#: the built-ins plus the UiTest node types: the editor windows of these tests use it
REGISTRY = BUILTINS.extended(UiTestCubeSink, UiTestCubeSource, UiTestCamera, UiTestSlow)


@pytest.fixture
def win(qtbot, tmp_path, monkeypatch):
    yield from main_window(qtbot, tmp_path, monkeypatch, registry=REGISTRY)


def settle(qtbot, w: MainWindow, timeout: int = 15000) -> None:
    """Wait until the latest requested evaluation has delivered both phases."""
    def done() -> bool:
        r = w.last_result
        return (r is not None and r.phase == "all" and r.generation == w.generation and w.evaluator.idle()
                and not w._eval_timer.isActive())

    qtbot.waitUntil(done, timeout=timeout)


def add(w: MainWindow, type_name: str, node_id: str | None = None, params: dict | None = None,
        pos: tuple[float, float] = (0, 0)) -> str:
    cmd = commands.AddNode(w.doc, type_name, node_id, params, pos)
    w.doc.undo.push(cmd)
    return cmd.node_id


def port(w: MainWindow, nid: str, name: str, output: bool):
    return w.scene.nodes[nid].port(name, output)


def test_add_connect_delete_undo_redo(win):
    a = add(win, "Constant", "a", {"intensity": 3.0})
    b = add(win, "Save", "b", {"path": "out.png"}, (250, 0))
    assert set(win.scene.nodes) == {"a", "b"}
    assert win.scene.try_connect(port(win, "a", "image", True), port(win, "b", "image", False))
    assert [str(e) for e in win.doc.graph.edges] == ["a.image -> b.image"]
    assert len(win.scene.edges) == 1
    before = win.doc.graph.to_json()
    win.scene.select_nodes([a])
    win.delete_selected()
    assert "a" not in win.doc.graph.nodes and win.doc.graph.edges == [] and not win.scene.edges
    win.doc.undo.undo()
    assert win.doc.graph.to_json() == before and len(win.scene.edges) == 1
    win.doc.undo.redo()
    assert set(win.doc.graph.nodes) == {b}
    for _ in range(win.doc.undo.index()):
        win.doc.undo.undo()
    assert win.doc.graph.nodes == {} and not win.scene.nodes
    assert not win.doc.dirty  # back at the clean state


def test_incompatible_types_are_refused_with_a_visible_reason(win):
    add(win, "Constant", "img")
    add(win, "UiTestCubeSink", "sink", pos=(250, 0))
    ok = win.scene.try_connect(port(win, "img", "image", True), port(win, "sink", "cube", False))
    assert not ok and win.doc.graph.edges == [] and win.doc.undo.count() == 2
    assert "cannot connect image output 'img.image' to cube input 'sink.cube'" in win.scene.last_refusal
    assert win.scene._refusal.isVisible() and win.scene._refusal.text() == win.scene.last_refusal
    assert win.statusBar().currentMessage() == win.scene.last_refusal
    # output-to-output is refused too; a cycle as well
    add(win, "Save", "s", pos=(250, 200))
    assert not win.scene.try_connect(port(win, "img", "image", True), port(win, "s", "image", True))
    assert "two outputs" in win.scene.last_refusal
    win.scene.try_connect(port(win, "img", "image", True), port(win, "s", "image", False))
    add(win, "Save", "t", pos=(500, 200))
    win.scene.try_connect(port(win, "s", "image", True), port(win, "t", "image", False))
    assert not win.scene.try_connect(port(win, "t", "image", True), port(win, "s", "image", False)) \
        or "cycle" in (win.scene.last_refusal or "")


def test_connecting_a_taken_single_input_replaces_and_undo_restores(win):
    add(win, "Constant", "a")
    add(win, "Constant", "b", pos=(0, 200))
    add(win, "Save", "s", pos=(250, 0))
    win.scene.try_connect(port(win, "a", "image", True), port(win, "s", "image", False))
    win.scene.try_connect(port(win, "b", "image", True), port(win, "s", "image", False))
    assert [str(e) for e in win.doc.graph.edges] == ["b.image -> s.image"]
    win.doc.undo.undo()
    assert [str(e) for e in win.doc.graph.edges] == ["a.image -> s.image"]
    assert [str(e) for e in win.scene.edges] == ["a.image -> s.image"]


def test_copy_paste_and_duplicate(win):
    add(win, "Constant", "c", {"intensity": 4.0})
    add(win, "Save", "s", {"path": "x.png"}, (250, 0))
    win.scene.try_connect(port(win, "c", "image", True), port(win, "s", "image", False))
    win.scene.select_nodes(["c", "s"])
    win.copy()
    new = win.paste()
    assert new == ["c1", "s1"]
    assert win.doc.graph.nodes["c1"].params == {"intensity": 4.0}
    assert [str(e) for e in win.doc.graph.edges] == ["c.image -> s.image", "c1.image -> s1.image"]
    assert sorted(win.scene.selected_node_ids()) == ["c1", "s1"]
    win.doc.undo.undo()
    assert set(win.doc.graph.nodes) == {"c", "s"} and len(win.scene.edges) == 1
    win.scene.select_nodes(["c"])
    win.paste_anchor = lambda: None  # the mouse is not over the node editor
    assert win.duplicate() == ["c1"]
    # beside the original, not on top of it
    assert win.doc.graph.nodes["c1"].ui["pos"] == [win.doc.graph.nodes["c"].ui["pos"][0] + 250.0, 0.0]
    assert win.paste("not a graph") == []
    # with the mouse over the editor, paste and duplicate land at the cursor
    win.paste_anchor = lambda: QPointF(600.0, 320.0)
    win.scene.select_nodes(["c", "s"])
    win.copy()
    new = win.paste()
    assert win.doc.graph.nodes[new[0]].ui["pos"] == [600.0, 320.0]
    assert win.doc.graph.nodes[new[1]].ui["pos"] == [850.0, 320.0]  # the group keeps its shape
    assert win.doc.undo.undoText() == "Paste 2 nodes"
    win.scene.select_nodes(["s"])
    win.duplicate(at=QPointF(-100.0, 40.0))
    assert win.doc.graph.nodes["s2"].ui["pos"] == [-100.0, 40.0]


def test_mute_move_output_and_auto_layout_are_undoable(win):
    add(win, "Constant", "c")
    add(win, "Save", "s", pos=(10, 10))
    win.scene.try_connect(port(win, "c", "image", True), port(win, "s", "image", False))
    win.scene.select_nodes(["s"])
    win.toggle_mute()
    assert win.doc.graph.nodes["s"].mute
    win.set_output_selected()
    assert win.doc.graph.output == "s"
    win.scene.clearSelection()
    win.auto_layout()
    assert win.doc.graph.nodes["s"].ui["pos"] == [250.0, 0.0]
    assert win.scene.nodes["s"].pos() == QPointF(250.0, 0.0)
    win.doc.undo.undo()
    assert win.doc.graph.nodes["s"].ui["pos"] == [10.0, 10.0] and win.scene.nodes["s"].pos() == QPointF(10, 10)
    win.doc.undo.undo()
    assert win.doc.graph.output is None
    win.doc.undo.undo()
    assert not win.doc.graph.nodes["s"].mute


def test_param_panel_edits_go_through_undo_and_a_slider_drag_is_one_step(win):
    add(win, "Constant", "c")
    win.scene.select_nodes(["c"])
    assert win.params.node_id == "c"
    spin = win.params.editors["intensity"].spin
    spin.setValue(2.5)
    assert win.doc.graph.nodes["c"].params["intensity"] == 2.5
    count = win.doc.undo.count()
    ed = win.params.editors["intensity"]
    ed.slider.sliderPressed.emit()
    for v in (100, 200, 300, 400):
        ed.slider.setValue(v)
    ed.slider.sliderReleased.emit()
    assert win.doc.undo.count() == count + 1  # merged
    assert win.doc.graph.nodes["c"].params["intensity"] == pytest.approx(400 / 1000 * 16.0)
    assert spin.value() == pytest.approx(6.4)
    win.doc.undo.undo()
    assert win.doc.graph.nodes["c"].params["intensity"] == 2.5 and spin.value() == 2.5  # the panel follows undo
    win.doc.undo.undo()
    assert "intensity" not in win.doc.graph.nodes["c"].params
    win.params.editors["width"].spin.setValue(128)
    win.params.editors["color"].spins[1].setValue(0.25)
    assert win.doc.graph.nodes["c"].params["width"] == 128
    assert win.doc.graph.nodes["c"].params["color"] == [1.0, 0.25, 1.0]


def test_save_and_reload_is_json_equal(win, tmp_path):
    add(win, "HDRLoad", "load", {"path": str(tmp_path / "p.hdr")}, (5, 6))
    add(win, "Save", "save", {"path": "o.exr", "exposure": -1.0}, (300, 0))
    win.scene.try_connect(port(win, "load", "image", True), port(win, "save", "image", False))
    win.scene.select_nodes(["save"])
    win.set_output_selected()
    win.toggle_mute()
    assert win.doc.dirty
    target = tmp_path / "sub" / "g.json"
    target.parent.mkdir()
    assert win.save_to(target)
    assert not win.doc.dirty and "g.json" in win.windowTitle()
    on_disk = json.loads(target.read_text())
    assert on_disk == win.doc.graph.to_json()
    assert Graph.load(target, registry=REGISTRY).to_json() == on_disk
    # reopen in the editor: same document
    win.new_graph()
    assert win.doc.graph.nodes == {}
    assert win.open_path(target)
    assert win.doc.graph.to_json() == on_disk
    assert win.recent.load()[0] == str(target.resolve())


def test_missing_file_shows_error_status_and_a_log_entry_naming_the_node(win, qtbot, tmp_path):
    add(win, "HDRLoad", "probe", {"path": "nope/missing.hdr"})
    add(win, "Save", "out", {"path": "o.png"}, (250, 0))
    win.scene.try_connect(port(win, "probe", "image", True), port(win, "out", "image", False))
    win.set_view("out")
    settle(qtbot, win)
    item: NodeItem = win.scene.nodes["probe"]
    assert item.status == "error"
    assert "missing.hdr" in item.toolTip() and "probe" in item.toolTip()
    assert win.scene.nodes["out"].status == "blocked"
    entries = win.log.entries()
    assert any(nid == "probe" and "error in 'probe'" in text and "missing.hdr" in text for nid, text in entries)
    row = next(i for i, (nid, _t) in enumerate(entries) if nid == "probe")
    win.scene.clearSelection()
    win.log.itemClicked.emit(win.log.item(row))
    assert win.scene.selected_node_ids() == ["probe"]


def test_evaluation_runs_in_the_worker_thread_and_updates_view_and_status(win, qtbot):
    THREADS.clear()
    add(win, "UiTestCamera", "cam")
    win.set_view("cam")
    settle(qtbot, win)
    assert THREADS and all(t == "nodeibl-eval" for t in THREADS)
    assert win.scene.nodes["cam"].status in ("computed", "cached") and win.scene.nodes["cam"].ms is not None
    assert win.scene.nodes["cam"].thumb is not None
    assert win.viewport.value.pixels[0, 0].tolist() == [0.0, 10.0, 3.0]
    assert win.viewport.camera_node == "cam"
    # orbit: two moves of one drag are one undo step and write the camera params
    n = win.doc.undo.count()
    start = win.viewport.camera_values()
    win.viewport.orbit(start, 50, 0, ("orbit", 1))
    win.viewport.orbit(start, 100, 25, ("orbit", 1))
    assert win.doc.undo.count() == n + 1
    p = win.doc.graph.nodes["cam"].params
    assert p["yaw"] == pytest.approx(-40.0) and p["pitch"] == pytest.approx(20.0)
    win.viewport.dolly(1.0)
    assert win.doc.graph.nodes["cam"].params["distance"] == pytest.approx(2.7)
    settle(qtbot, win)
    assert win.viewport.value.pixels[0, 0].tolist() == pytest.approx([-40.0, 20.0, 2.7])
    assert win.scene.nodes["cam"].status == "computed"
    win.set_view("cam")  # nothing changed: served from the cache
    settle(qtbot, win)
    assert win.scene.nodes["cam"].status == "cached"


def test_cube_values_are_viewable(win, qtbot):
    add(win, "UiTestCubeSource", "cube")
    win.set_view("cube")
    settle(qtbot, win)
    assert isinstance(win.viewport.value, Cube)
    assert win.viewport.canvas.rgb.shape[1] == 2 * win.viewport.canvas.rgb.shape[0]  # lat-long fallback
    assert win.viewport.title.text().startswith("cube: cube 6x4x4x3")


def test_rapid_edits_coalesce_and_stale_evaluations_are_cancelled(win, qtbot):
    add(win, "Constant", "c")
    add(win, "UiTestSlow", "slow", {"seconds": 0.6}, (250, 0))
    win.scene.try_connect(port(win, "c", "image", True), port(win, "slow", "image", False))
    win.set_view("slow")
    settle(qtbot, win)
    seen: list[tuple[int, str]] = []
    win.evaluated.connect(lambda r: seen.append((r.generation, r.phase)))
    qtbot.wait(0)
    SLOW_RUNS.clear()
    for g in (2.0, 3.0, 4.0, 5.0):  # a "drag": four edits while the slow node runs
        win.doc.undo.push(commands.SetParams(win.doc, "slow", {"gain": g}, ("drag", 99)))
        qtbot.wait(60)
    t0 = time.perf_counter()
    settle(qtbot, win)
    assert time.perf_counter() - t0 < 2.5
    finished = [g for what, g in SLOW_RUNS if what == "finished"]
    assert finished == [5.0], SLOW_RUNS  # every stale run was cancelled mid-way; only the latest completed
    gens = {g for g, _p in seen}
    assert max(gens) == win.generation and len(gens) < 4
    assert win.viewport.value.pixels[0, 0, 0] == pytest.approx(5.0)
    assert win.doc.undo.count() == 4  # c, slow, connect, one merged drag


def test_tab_search_adds_a_node_at_the_cursor(win):
    win.view.search.open_at(win.view.rect().center(), QPointF(100, 50))
    win.view.search.edit.setText("consta")
    assert win.view.search.list.currentItem().data(Qt.ItemDataRole.UserRole) == "Constant"
    win.view.search.edit.returnPressed.emit()
    assert list(win.doc.graph.nodes) == ["constant"]
    assert win.doc.graph.nodes["constant"].ui["pos"] == [100.0, 50.0]
    assert not win.view.search.isVisible()


def test_dropping_probe_files_creates_loaders(win, tmp_path, probes_dir):
    added = win.drop_files([str(probes_dir / "uffizi.hdr"), str(probes_dir / "grace.hdr"),
                            str(tmp_path / "readme.txt")], QPointF(0, 0))
    assert added == ["hdrload", "hdrload1"]
    assert win.doc.graph.nodes["hdrload"].params["path"] == str((probes_dir / "uffizi.hdr").resolve())
    win.doc.undo.undo()  # one macro
    assert win.doc.graph.nodes == {}


def test_autosave_and_recovery(win, tmp_path, qtbot):
    add(win, "Constant", "c", {"intensity": 7.0})
    path = tmp_path / "scene.json"
    win.save_to(path)
    assert win.autosave() is None  # nothing unsaved
    win.doc.undo.push(commands.SetParams(win.doc, "c", {"intensity": 9.0}))
    auto = win.autosave()
    assert auto.is_file() and auto.is_relative_to(tmp_path / "appdata")  # the per-user folder
    assert list(tmp_path.glob("*autosave*")) == [] and list(tmp_path.glob(".*")) == []
    # "crash": a new window finds the autosave; the non-interactive window declines, a real user is asked
    other = MainWindow(interactive=False, use_gl=False, registry=REGISTRY)
    qtbot.addWidget(other)
    other._ask_recover = lambda rec: True
    os.utime(path, (time.time() - 30, time.time() - 30))
    assert other.open_path(path)
    assert other.doc.graph.nodes["c"].params["intensity"] == 9.0 and other.doc.dirty
    assert other.doc.graph.path == path.resolve()
    other.save()
    assert not auto.exists() and json.loads(path.read_text())["nodes"][0]["params"]["intensity"] == 9.0
    other.evaluator.shutdown(5.0)


def test_undo_stack_covers_every_edit_kind_via_keyboard(win, qtbot):
    add(win, "Constant", "c")
    win.view.setFocus()
    win.scene.select_nodes(["c"])
    qtbot.keyClick(win.view, Qt.Key.Key_M)
    assert win.doc.graph.nodes["c"].mute
    qtbot.keyClick(win.view, Qt.Key.Key_Delete)
    assert "c" not in win.doc.graph.nodes
    qtbot.keyClick(win.view, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    assert win.doc.graph.nodes["c"].mute

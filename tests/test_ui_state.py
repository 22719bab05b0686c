"""Editor state (offscreen): named undo steps and the history view, the View and Help menus,
thumbnails that survive undo and reopening, the neutral unconnected look, progress and Cancel,
and autosave removed on Discard."""

from __future__ import annotations

import os

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import pytest  # noqa: E402
from PySide6.QtWidgets import QMessageBox  # noqa: E402

from nodeibl.ui import commands, model  # noqa: E402
from nodeibl.ui.files import app_data_dir  # noqa: E402
from nodeibl.ui.mainwindow import MainWindow  # noqa: E402
from tests._ui import main_window  # noqa: E402
from tests.test_ui_editor import REGISTRY, add, port, settle  # noqa: E402


@pytest.fixture
def win(qtbot, tmp_path, monkeypatch):
    yield from main_window(qtbot, tmp_path, monkeypatch, registry=REGISTRY)


def test_undo_actions_are_named_and_the_history_lists_each_step(win):
    add(win, "SCurve", "tone")
    win.scene.select_nodes(["tone"])
    name = next(s.name for s in win.doc.graph.nodes["tone"].cls.params if s.kind == "float")
    win.params.editors[name].spin.setValue(win.params.editors[name].spin.value() + 0.5)
    assert win.undo_action.text() == f"Undo Set {name}"
    assert win.doc.undo.count() == 2
    assert win.history.model().rowCount() == 3  # "<opened>" + Add SCurve + Set ...
    win.doc.undo.undo()
    assert win.redo_action.text() == f"Redo Set {name}"
    assert win.undo_action.text() == "Undo Add SCurve"


def test_view_menu_brings_back_every_dock_and_f1_lists_shortcuts(win):
    titles = {a.text() for a in win.menuBar().actions()}
    assert {"&View", "&Help"} <= titles
    view_menu = next(a.menu() for a in win.menuBar().actions() if a.text() == "&View")
    toggles = {a.text() for a in view_menu.actions()}
    assert {"Parameters", "Log", "History"} <= toggles
    win.docks["log"].close()
    assert not win.docks["log"].isVisible()
    next(a for a in view_menu.actions() if a.text() == "Log").trigger()
    assert win.docks["log"].isVisible()
    win.docks["params"].setFloating(True)
    win.reset_docks()
    assert not win.docks["params"].isFloating()
    dialog = win.show_shortcuts()
    text = dialog.text.toPlainText()
    for key in ("Ctrl+Z", "F1", "Tab", "auto-layout".capitalize()):
        assert key.lower() in text.lower(), key


def test_thumbnails_come_back_after_undo_and_on_reopening_cached_results(win, qtbot, tmp_path):
    add(win, "Constant", "c", {"intensity": 2.0})
    add(win, "SCurve", "tone", pos=(250, 0))
    win.scene.try_connect(port(win, "c", "image", True), port(win, "tone", "image", False))
    win.request_evaluation()
    settle(qtbot, win)
    assert win.scene.nodes["tone"].thumb is not None
    win.scene.select_nodes(["tone"])
    win.delete_selected()
    win.doc.undo.undo()  # a new item for the restored node
    assert win.scene.nodes["tone"].thumb is None
    settle(qtbot, win)
    assert win.scene.nodes["tone"].thumb is not None and win.scene.nodes["c"].thumb is not None
    path = tmp_path / "g.json"
    win.save_to(path)
    win.open_path(path)  # same engine: every result is cached
    settle(qtbot, win)
    assert all(r.status == "cached" for r in win.last_reports.values())
    assert all(item.thumb is not None for item in win.scene.nodes.values())


def test_a_fresh_node_is_neutral_not_an_error_and_errors_show_no_stale_time(win, qtbot):
    add(win, "SCurve", "tone")
    win.request_evaluation()
    settle(qtbot, win)
    item = win.scene.nodes["tone"]
    assert item.status == "unconnected" and "connect image" in item.error
    assert item.ms is None
    assert [t for _n, t in win.log.entries() if "tone" in t][0].endswith("'tone' needs input: connect image")
    assert "error" not in win.statusBar().currentMessage()
    win.scene.select_nodes(["tone"])
    assert win.params.stats.text() == "status: needs input — connect image"
    add(win, "HDRLoad", "load", {"path": "missing.hdr"}, (0, 200))
    win.scene.nodes["load"].ms = 12.0  # as if it had computed before
    win.request_evaluation()
    settle(qtbot, win)
    assert win.scene.nodes["load"].status == "error" and win.scene.nodes["load"].ms is None


def test_progress_on_the_node_and_cancel(win, qtbot):
    add(win, "Constant", "c")
    add(win, "UiTestSlow", "slow", {"seconds": 5.0}, (250, 0))
    win.scene.try_connect(port(win, "c", "image", True), port(win, "slow", "image", False))
    seen: list[tuple[str, float]] = []
    win.evaluator.nodeProgress.connect(lambda nid, f: seen.append((nid, f)))
    cancelled: list[int] = []
    win.evaluator.cancelled.connect(cancelled.append)
    win.set_view("slow")
    qtbot.waitUntil(lambda: any(n == "slow" and f > 0.02 for n, f in seen), timeout=10000)
    qtbot.waitUntil(lambda: win.progress_bar.isVisible() and win.cancel_button.isVisible(), timeout=5000)
    assert win.scene.nodes["slow"].progress is not None
    assert all(0.0 <= f <= 1.0 for _n, f in seen)
    fr = [f for n, f in seen if n == "slow"]
    assert max(fr) < 0.9  # 5 s of work: still running
    win.cancel_button.click()
    qtbot.waitUntil(lambda: bool(cancelled), timeout=5000)
    qtbot.waitUntil(win.evaluator.idle, timeout=5000)
    assert not win.cancel_button.isVisible()
    assert win.scene.nodes["slow"].progress is None
    assert "cancelled" in win.statusBar().currentMessage()


def test_discard_removes_the_autosave(win, tmp_path, monkeypatch, qtbot):
    add(win, "Constant", "c")
    path = tmp_path / "scene.json"
    win.save_to(path)
    win.doc.undo.push(commands.SetParams(win.doc, "c", {"intensity": 3.0}))
    auto = win.autosave()
    assert auto is not None and auto.is_file()
    assert auto == model.autosave_path(path, app_data_dir())
    win.interactive = True
    monkeypatch.setattr(QMessageBox, "question", lambda *a, **k: QMessageBox.StandardButton.Discard)
    win.close()
    assert not auto.exists()
    other = MainWindow(interactive=False, use_gl=False, registry=REGISTRY)
    qtbot.addWidget(other)
    assert model.recovery_for(path, app_data_dir()) is None
    other.evaluator.shutdown(5.0)


def test_node_progress_is_the_nodes_own_fraction(qtbot):
    from nodeibl.scheduler import Engine
    from nodeibl.ui.evaluator import Evaluator

    ev = Evaluator(Engine())
    try:
        got: list[tuple[str, float]] = []
        ev.nodeProgress.connect(lambda n, f: got.append((n, f)))
        ev.engine.run_count = 4  # as evaluate() sets it: four nodes run in this call
        ev._node_index = {}
        for nid, overall in (("a", 0.0), ("a", 0.125), ("b", 0.25), ("b", 0.375), ("b", 0.49)):
            ev._progress(nid, overall, "")
        assert [n for n, _f in got] == ["a", "a", "b", "b", "b"]
        assert [round(f, 3) for _n, f in got] == [0.0, 0.5, 0.0, 0.5, 0.96]
    finally:
        ev.shutdown(5.0)

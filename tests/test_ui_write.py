"""The editor's explicit Write (ui/write_action.py): opening/evaluating never writes; Write writes the
chosen Save nodes, asks before a target outside the graph's folder, and writes there only on Yes."""

from __future__ import annotations

import json
import os

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from nodeibl.io.images import read_image  # noqa: E402
from nodeibl.ui import commands, write_action  # noqa: E402
from tests._ui import main_window  # noqa: E402


@pytest.fixture
def win(qtbot, tmp_path, monkeypatch):
    yield from main_window(qtbot, tmp_path, monkeypatch)


def _graph(folder, save_path: str, intensity: float = 2.0) -> str:
    folder.mkdir(parents=True, exist_ok=True)
    doc = {"format": "nodeibl-graph", "version": 1, "nodes": [
        {"id": "c", "type": "Constant", "params": {"width": 8, "height": 4, "intensity": intensity}},
        {"id": "s", "type": "Save", "params": {"path": save_path}}],
        "edges": [{"from": "c.image", "to": "s.image"}]}
    p = folder / "g.json"
    p.write_text(json.dumps(doc))
    return str(p)


def _open_and_settle(qtbot, w, path):
    w.open_path(path)
    qtbot.waitUntil(lambda: w.last_result is not None and w.last_result.phase == "all" and w.evaluator.idle(),
                    timeout=15000)


def _write(qtbot, w, ids):
    results = []
    w.writer.finished.connect(results.append)
    sent = w.writer.write(ids)
    if sent:
        qtbot.waitUntil(lambda: bool(results), timeout=15000)
    return sent, results[0] if results else None


def _never_ask(*a, **k):
    raise AssertionError("asked although every target is inside the graph's folder")


def test_open_and_evaluate_never_write_and_write_writes_inside_without_asking(qtbot, win, tmp_path, monkeypatch):
    path = _graph(tmp_path / "proj", "out/render.exr")
    _open_and_settle(qtbot, win, path)
    win.doc.undo.push(commands.SetParams(win.doc, "c", {"intensity": 3.0}))
    win.set_view("s")  # viewing the Save node evaluates it, still no write
    qtbot.waitUntil(lambda: win.last_result.phase == "all" and win.evaluator.idle(), timeout=15000)
    assert not (tmp_path / "proj" / "out").exists()
    assert win.last_reports["s"].stats["not_written"].endswith("render.exr")
    monkeypatch.setattr(write_action.QMessageBox, "question", _never_ask)
    win.scene.select_nodes(["s"])
    sent, res = _write(qtbot, win, win.scene.selected_node_ids())
    target = tmp_path / "proj" / "out" / "render.exr"
    assert sent and res.written == {"s": str(target)} and not res.errors
    np.testing.assert_allclose(read_image(target, 2**30)[0], 3.0, rtol=1e-3)
    assert win.evaluator.engine.write_outputs is False  # the editor's no-write setting is back
    assert "wrote render.exr" in win.statusBar().currentMessage()


def test_outside_target_asks_and_no_writes_nothing(qtbot, win, tmp_path, monkeypatch):
    path = _graph(tmp_path / "proj", "../victim/holiday.png")
    _open_and_settle(qtbot, win, path)
    asked = []
    monkeypatch.setattr(write_action.QMessageBox, "question",
                        lambda *a, **k: asked.append(a[2]) or write_action.QMessageBox.StandardButton.No)
    sent, res = _write(qtbot, win, ["s"])
    assert not sent and res is None
    assert len(asked) == 1 and "holiday.png" in asked[0] and str(tmp_path / "victim") in asked[0]
    assert not (tmp_path / "victim").exists()
    assert "nothing written" in win.statusBar().currentMessage()


def test_outside_target_is_written_after_yes(qtbot, win, tmp_path, monkeypatch):
    path = _graph(tmp_path / "proj", "../victim/holiday.png", intensity=0.5)
    _open_and_settle(qtbot, win, path)
    monkeypatch.setattr(write_action.QMessageBox, "question",
                        lambda *a, **k: write_action.QMessageBox.StandardButton.Yes)
    sent, res = _write(qtbot, win, ["s"])
    target = tmp_path / "victim" / "holiday.png"
    assert sent and res.written == {"s": str(target)}
    px = read_image(target, 2**30)[0]
    assert px.shape[:2] == (4, 8) and np.allclose(px, 0.5, atol=0.01)  # 8-bit sRGB decoded to linear


def test_panel_write_button_and_non_save_selection(qtbot, win, tmp_path, monkeypatch):
    path = _graph(tmp_path / "proj", "a.png")
    _open_and_settle(qtbot, win, path)
    monkeypatch.setattr(write_action.QMessageBox, "question", _never_ask)
    sent, res = _write(qtbot, win, ["c"])  # a Constant writes nothing: nothing sent
    assert not sent and "select a Save node" in win.statusBar().currentMessage()
    win.scene.select_nodes(["c"])
    win.params.set_node("c")
    assert win.params.write_button is None
    win.params.set_node("s")
    results = []
    win.writer.finished.connect(results.append)
    win.params.write_button.click()
    qtbot.waitUntil(lambda: bool(results), timeout=15000)
    assert results[0].written == {"s": str(tmp_path / "proj" / "a.png")} and (tmp_path / "proj" / "a.png").exists()


def test_menu_action_writes_and_a_policy_refusal_is_reported(qtbot, win, tmp_path, monkeypatch):
    path = _graph(tmp_path / "proj", "")
    _open_and_settle(qtbot, win, path)
    win.scene.select_nodes(["s"])
    results = []
    win.writer.finished.connect(results.append)
    win.writer.action.trigger()
    qtbot.waitUntil(lambda: bool(results), timeout=15000)
    assert not results[0].written and "empty" in results[0].errors["s"]
    assert "s:" in win.statusBar().currentMessage()

"""Backdrops/notes (offscreen): added around the selection, moved by the title with the nodes on
them, resized by the corner, deleted, all undoable; saved in the graph's "ui" object, which never
changes evaluation."""

from __future__ import annotations

import json
import os

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import pytest  # noqa: E402
from PySide6.QtCore import QPointF, Qt  # noqa: E402
from PySide6.QtTest import QTest  # noqa: E402

from nodeibl.graph import Graph  # noqa: E402
from nodeibl.scheduler import Engine  # noqa: E402
from nodeibl.ui import backdrop  # noqa: E402
from tests._ui import main_window  # noqa: E402
from tests.test_ui_editor import add  # noqa: E402


@pytest.fixture
def win(qtbot, tmp_path, monkeypatch):
    yield from main_window(qtbot, tmp_path, monkeypatch, (1400, 900))


def drag(win, a: QPointF, b: QPointF) -> None:
    vp = win.view.viewport()
    pa, pb = win.view.mapFromScene(a), win.view.mapFromScene(b)
    QTest.mousePress(vp, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, pa)
    for i in range(1, 5):
        QTest.mouseMove(vp, pa + (pb - pa) * i / 4)
    QTest.mouseRelease(vp, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, pb)


def test_backdrop_around_selection_moves_with_its_nodes_and_undoes(win, tmp_path):
    add(win, "Constant", "c", pos=(0, 0))
    add(win, "SCurve", "t", pos=(250, 0))
    add(win, "SCurve", "far", pos=(900, 400))
    win.scene.select_nodes(["c", "t"])
    bid = win.add_backdrop("probe prep", "convert and tone")
    item = win.scene.backdrops[bid]
    assert set(item.contained_nodes()) == {"c", "t"}
    assert win.doc.undo.undoText() == "Add backdrop"
    win.view.resetTransform()
    win.view.centerOn(QPointF(300, 100))
    x, y, w, h = backdrop.backdrops(win.doc.graph)[0]["rect"]
    n = win.doc.undo.count()
    drag(win, QPointF(x + 40, y + 10), QPointF(x + 140, y + 60))  # by the title
    assert win.doc.undo.count() == n + 1 and win.doc.undo.undoText() == "Move backdrop"
    assert backdrop.backdrops(win.doc.graph)[0]["rect"][:2] == pytest.approx([x + 100, y + 50], abs=1.5)
    assert win.doc.graph.nodes["c"].ui["pos"] == pytest.approx([100, 50], abs=1.5)
    assert win.doc.graph.nodes["t"].ui["pos"] == pytest.approx([350, 50], abs=1.5)
    assert win.doc.graph.nodes["far"].ui["pos"] == [900.0, 400.0]
    win.doc.undo.undo()
    assert backdrop.backdrops(win.doc.graph)[0]["rect"] == [x, y, w, h]
    assert win.doc.graph.nodes["c"].ui["pos"] == [0.0, 0.0] and win.scene.nodes["c"].pos() == QPointF(0, 0)
    # resize by the corner grip
    drag(win, QPointF(x + w - 5, y + h - 5), QPointF(x + w + 95, y + h + 45))
    assert win.doc.undo.undoText() == "Resize backdrop"
    assert backdrop.backdrops(win.doc.graph)[0]["rect"][2:] == pytest.approx([w + 100, h + 50], abs=1.5)
    # saved in the graph's "ui", loaded back, and results (cache keys) do not depend on it
    path = tmp_path / "g.json"
    win.save_to(path)
    doc = json.loads(path.read_text())
    assert doc["ui"]["backdrops"][0]["title"] == "probe prep"
    g = Graph.load(path)
    assert backdrop.backdrops(g)[0]["note"] == "convert and tone"
    bare = Graph.load(path)
    bare.extra.pop("ui")
    e = Engine()
    assert e.node_key(g, g.nodes["t"], {"c": e.node_key(g, g.nodes["c"], {}, [])}, g.edges_into("t")) == \
        e.node_key(bare, bare.nodes["t"], {"c": e.node_key(bare, bare.nodes["c"], {}, [])}, bare.edges_into("t"))
    # delete: select it and press Delete
    win.scene.clearSelection()
    win.scene.backdrops[bid].setSelected(True)
    win.delete_selected()
    assert backdrop.backdrops(win.doc.graph) == [] and win.scene.backdrops == {}
    assert "ui" not in win.doc.graph.extra
    win.doc.undo.undo()
    assert list(win.scene.backdrops) == [bid]


def test_a_backdrop_without_selection_lands_in_view_and_bad_entries_are_ignored(win):
    bid = win.add_backdrop()
    assert backdrop.backdrops(win.doc.graph)[0]["id"] == bid
    win.doc.graph.extra["ui"] = {"backdrops": [{"id": "x"}, "junk", {"id": "ok", "rect": [0, 0, 200, 100]}]}
    assert [b["id"] for b in backdrop.backdrops(win.doc.graph)] == ["ok"]

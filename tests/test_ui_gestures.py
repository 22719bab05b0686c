"""Node editor gestures with real mouse events (offscreen): pull a wire off an input to reconnect or
drop it, drop a node onto a wire to insert it; each one undo step."""

from __future__ import annotations

import os

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import pytest  # noqa: E402
from PySide6.QtCore import QPoint, QPointF, Qt  # noqa: E402
from PySide6.QtTest import QTest  # noqa: E402
from PySide6.QtWidgets import QApplication  # noqa: E402

from nodeibl.ui import commands  # noqa: E402
from nodeibl.ui.mainwindow import MainWindow  # noqa: E402
from tests._ui import main_window  # noqa: E402
from tests.test_ui_editor import add, port  # noqa: E402


@pytest.fixture
def win(qtbot, tmp_path, monkeypatch):
    yield from main_window(qtbot, tmp_path, monkeypatch, (1400, 900))


def screen(win: MainWindow, p: QPointF) -> QPoint:
    return win.view.mapFromScene(p)


def drag(win: MainWindow, a: QPointF, b: QPointF, steps: int = 6) -> None:
    vp = win.view.viewport()
    pa, pb = screen(win, a), screen(win, b)
    QTest.mousePress(vp, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, pa)
    for i in range(1, steps + 1):
        QTest.mouseMove(vp, pa + (pb - pa) * i / steps)
        QApplication.processEvents()  # as between real mouse moves (timers, re-routing)
    QTest.mouseRelease(vp, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, pb)


def setup(win: MainWindow) -> None:
    add(win, "Constant", "c", pos=(0, 0))
    add(win, "SCurve", "t1", pos=(300, 0))
    add(win, "SCurve", "t2", pos=(300, 200))
    win.scene.try_connect(port(win, "c", "image", True), port(win, "t1", "image", False))
    win.view.resetTransform()
    win.view.centerOn(QPointF(250, 120))


def test_pull_a_wire_off_an_input_and_drop_it_on_another(win):
    setup(win)
    n = win.doc.undo.count()
    drag(win, port(win, "t1", "image", False).scenePos(), port(win, "t2", "image", False).scenePos())
    assert [str(e) for e in win.doc.graph.edges] == ["c.image -> t2.image"]
    assert win.doc.undo.count() == n + 1 and win.doc.undo.undoText().startswith("Reconnect")
    win.doc.undo.undo()
    assert [str(e) for e in win.doc.graph.edges] == ["c.image -> t1.image"]
    assert win.scene.edges[win.doc.graph.edges[0]].isVisible()


def test_pull_a_wire_off_and_drop_it_on_nothing_disconnects(win):
    setup(win)
    drag(win, port(win, "t1", "image", False).scenePos(), QPointF(200, 400))
    assert win.doc.graph.edges == []
    assert win.doc.undo.undoText() == "Disconnect t1.image"
    win.doc.undo.undo()
    assert len(win.doc.graph.edges) == 1
    # dropped back on its own input: nothing changes, the wire is shown again
    n = win.doc.undo.count()
    p = port(win, "t1", "image", False).scenePos()
    drag(win, p, p + QPointF(1, 0))
    assert win.doc.undo.count() == n and len(win.doc.graph.edges) == 1
    assert all(item.isVisible() for item in win.scene.edges.values())


def test_drop_a_node_onto_a_wire_inserts_it(win):
    setup(win)
    win.doc.undo.push(commands.MoveNodes(win.doc, {"t1": ((300, 0), (700, 0))}))  # a long wire c -> t1
    wire_mid = (port(win, "c", "image", True).scenePos() + port(win, "t1", "image", False).scenePos()) / 2
    grab = win.scene.nodes["t2"].scenePos() + QPointF(60, 8)  # t2's header
    target = wire_mid + QPointF(-25, 8 - 31)  # t2's header offset so the wire crosses its body
    n = win.doc.undo.count()
    drag(win, grab, target)
    edges = sorted(str(e) for e in win.doc.graph.edges)
    assert edges == ["c.image -> t2.image", "t2.image -> t1.image"], edges
    assert win.doc.undo.count() == n + 1 and win.doc.undo.undoText() == "Insert t2"
    win.doc.undo.undo()
    assert [str(e) for e in win.doc.graph.edges] == ["c.image -> t1.image"]
    assert win.doc.graph.nodes["t2"].ui["pos"] == [300.0, 200.0]


def test_tab_search_has_category_headings_and_a_no_match_hint(win, qtbot):
    s = win.view.search
    s.open_at(win.view.rect().center(), QPointF(0, 0))
    s.edit.setText("")
    headings = [s.list.item(i).text() for i in range(s.list.count())
                if not s.list.item(i).data(Qt.ItemDataRole.UserRole)]
    assert "INPUT" in headings and "TONE" in headings
    assert s.list.currentItem().data(Qt.ItemDataRole.UserRole)  # a type is selected, not a heading
    first = s.list.currentRow()
    qtbot.keyClick(s.edit, Qt.Key.Key_Up)  # nothing selectable above: stays
    assert s.list.currentRow() == first
    s.edit.setText("zzzq")
    assert s.choices() == []
    assert s.list.count() == 1 and "no node type matches" in s.list.item(0).text()
    s.accept()  # Enter on no match adds nothing
    assert win.doc.graph.nodes == {}

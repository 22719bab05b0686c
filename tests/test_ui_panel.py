"""The parameter panel (offscreen): every node type fits a 320 px dock without horizontal scrolling,
the wheel scrolls the panel unless a field has focus, refused values say why inline, reset to
default, and one named undo step per edit."""

from __future__ import annotations

import os

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import pytest  # noqa: E402
from PySide6.QtCore import QPoint, QPointF, Qt  # noqa: E402
from PySide6.QtGui import QWheelEvent  # noqa: E402
from PySide6.QtWidgets import QApplication, QDockWidget, QMainWindow  # noqa: E402

from nodeibl import registry  # noqa: E402
from nodeibl.graph import Graph  # noqa: E402
from nodeibl.ui import commands  # noqa: E402
from nodeibl.ui.document import Document  # noqa: E402
from nodeibl.ui.params import NumberEditor, ParamPanel, TextEditor  # noqa: E402

DOCK_W = 320


@pytest.fixture
def panel(qtbot, tmp_path):
    doc = Document(Graph(tmp_path))
    win = QMainWindow()
    p = ParamPanel(doc)
    dock = QDockWidget("Parameters", win)
    dock.setWidget(p)
    win.addDockWidget(Qt.DockWidgetArea.RightDockWidgetArea, dock)
    win.setCentralWidget(QDockWidget())
    qtbot.addWidget(win)
    win.resize(900, 700)
    win.resizeDocks([dock], [DOCK_W], Qt.Orientation.Horizontal)
    win.show()
    qtbot.waitExposed(win)
    p.doc_ = doc
    yield p
    win.close()
    del win


def show(panel: ParamPanel, type_name: str, params: dict | None = None) -> str:
    doc = panel.doc_
    nid = doc.graph.unique_id(type_name.lower())
    doc.undo.push(commands.AddNode(doc, type_name, nid, params))
    panel.set_node(nid)
    QApplication.processEvents()
    return nid


@pytest.mark.parametrize("type_name", sorted(t for t in registry.catalogue() if not t.startswith(("UiTest", "Test"))))
def test_every_node_types_panel_fits_a_320_px_dock(panel, type_name):
    show(panel, type_name)
    assert panel.width() <= DOCK_W
    body = panel.widget()
    need = body.minimumSizeHint().width()
    avail = panel.viewport().width()
    assert need <= avail, f"{type_name} panel needs {need} px, the dock gives {avail}"
    assert panel.horizontalScrollBar().maximum() == 0
    for name, ed in panel.editors.items():
        assert ed.geometry().right() <= body.width(), name
        if isinstance(ed, NumberEditor) and ed.slider is not None:
            assert ed.slider.width() >= 150, f"{type_name}.{name} slider is {ed.slider.width()} px"


def wheel(widget, dy: int = -120) -> None:
    pos = QPointF(widget.width() / 2, widget.height() / 2)
    ev = QWheelEvent(pos, widget.mapToGlobal(pos), QPoint(0, 0), QPoint(0, dy), Qt.MouseButton.NoButton,
                     Qt.KeyboardModifier.NoModifier, Qt.ScrollPhase.NoScrollPhase, False)
    QApplication.sendEvent(widget, ev)


def test_wheel_scrolls_the_panel_unless_the_field_has_focus(panel):
    nid = show(panel, "RenderToFBO")
    panel.resize(DOCK_W, 300)  # short: the panel must scroll
    QApplication.processEvents()
    assert panel.verticalScrollBar().maximum() > 0
    height = panel.editors["height"]
    before = panel.doc_.graph.node(nid).effective_params()["height"]
    for _ in range(6):
        wheel(height.spin)
    assert panel.doc_.graph.node(nid).effective_params()["height"] == before
    assert panel.doc_.undo.count() == 1  # only the AddNode
    assert panel.verticalScrollBar().value() > 0  # it scrolled instead
    height.spin.setFocus()
    QApplication.processEvents()
    if height.spin.hasFocus():  # focus needs an active window; offscreen usually gives one
        wheel(height.spin, 120)
        assert panel.doc_.graph.node(nid).effective_params()["height"] != before


def test_out_of_range_entry_is_refused_with_an_inline_message(panel):
    nid = show(panel, "RenderToFBO")
    ed = panel.editors["width"]
    spec = ed.spec
    ed.spin.setValue(int(spec.max) + 100)  # typing past the maximum is not clamped silently
    row = panel.rows["width"]
    assert not row.message.isHidden()
    assert str(int(spec.max)) in row.message.text()
    assert panel.doc_.graph.node(nid).effective_params()["width"] == spec.default
    assert ed.spin.value() == spec.default  # the field shows the model value again
    ed.spin.setValue(spec.default + 8)
    assert row.message.isHidden()
    assert panel.doc_.graph.node(nid).params["width"] == spec.default + 8


def test_reset_to_default_is_one_named_undo_step(panel):
    nid = show(panel, "SCurve")
    name = next(s.name for s in registry.get("SCurve").params if s.kind == "float")
    ed = panel.editors[name]
    row = panel.rows[name]
    assert not row.reset.isEnabled()
    ed.spin.setValue(ed.spin.value() + 0.25)
    undo = panel.doc_.undo
    assert undo.undoText() == f"Set {name}"
    assert row.reset.isEnabled() and row.label.font().bold()
    row.reset.click()
    assert name not in panel.doc_.graph.node(nid).params
    assert undo.undoText() == f"Reset {name}"
    assert not row.reset.isEnabled()
    undo.undo()
    assert name in panel.doc_.graph.node(nid).params


def test_one_path_edit_is_one_undo_step(panel):
    show(panel, "HDRLoad")
    ed = panel.editors["path"]
    assert isinstance(ed, TextEditor)
    undo = panel.doc_.undo
    n = undo.count()
    ed.edit.setText("probes/grace.hdr")
    ed.edit.editingFinished.emit()  # Return
    ed.edit.editingFinished.emit()  # and focus leaving the field
    assert undo.count() == n + 1
    assert undo.undoText() == "Set path"


def test_display_transform_fields_are_menus_of_the_config(panel):
    """display/view/look/colorspace list the OCIO config's choices; the view list follows the display;
    a pick or a typed value is one undo step; config stays a text field."""
    from nodeibl.algo import ocio
    from nodeibl.ui.params import ChoiceEditor

    ch = ocio.choices("")
    nid = show(panel, "DisplayTransform")
    eds = panel.editors
    assert all(isinstance(eds[n], ChoiceEditor) for n in ("display", "view", "look", "colorspace"))
    assert isinstance(eds["config"], TextEditor)
    assert eds["display"].items() == ["", *ch.displays]
    assert eds["view"].items() == ["", *ch.views[ch.default_display]]
    assert eds["look"].items() == ["", *ch.looks] and eds["colorspace"].items() == list(ch.colorspaces)
    assert eds["colorspace"].combo.currentText() == "scene_linear"
    assert panel.width() <= DOCK_W
    other = next(d for d in ch.displays if ch.views[d] != ch.views[ch.default_display])
    undo = panel.doc_.undo
    n = undo.count()
    combo = eds["display"].combo
    combo.setCurrentIndex(combo.findText(other))
    combo.textActivated.emit(other)
    assert panel.doc_.graph.node(nid).params["display"] == other
    assert undo.count() == n + 1 and undo.undoText() == "Set display"
    assert eds["view"].items() == ["", *ch.views[other]]  # re-listed for the new display
    eds["look"].combo.setEditText("typed, not listed")
    eds["look"].combo.lineEdit().editingFinished.emit()
    assert panel.doc_.graph.node(nid).params["look"] == "typed, not listed"  # free text: check() judges it
    undo.undo()
    undo.undo()
    assert eds["view"].items() == ["", *ch.views[ch.default_display]]
    assert eds["display"].combo.currentText() == ""


def test_choices_provider_falls_back_to_text():
    from nodeibl.ui import choices

    cls = registry.get("DisplayTransform")
    get = choices.provider(cls, "view")
    assert get({"config": "/no/such/config.ocio", "display": ""}) is None  # a bad config: no menu, no crash
    assert choices.provider(cls, "config") is None
    assert choices.provider(registry.get("HDRLoad"), "path") is None

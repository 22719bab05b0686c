"""The parameter panel, generated from the node type's param specs: sliders over the declared range
with exact entry, enum combos, file pickers, colour pickers and vec3 fields. Every change is an undo
command named after the param ("Set sigma"); one slider drag is one undo step (commands with the same
merge key merge). Each param is a row: name and reset button, then the editor at the panel's full
width (so it fits a narrow dock and sliders are wide), then an inline message when a value is refused.
The mouse wheel scrolls the panel; it changes a value only in the field that has keyboard focus."""

from __future__ import annotations

import itertools
import json
from pathlib import Path
from typing import Any

from PySide6.QtCore import QCoreApplication, QEvent, QObject, QSize, Qt, Signal
from PySide6.QtGui import QColor
from PySide6.QtWidgets import (
    QAbstractSlider,
    QAbstractSpinBox,
    QCheckBox,
    QColorDialog,
    QComboBox,
    QDoubleSpinBox,
    QFileDialog,
    QHBoxLayout,
    QLabel,
    QLineEdit,
    QPushButton,
    QScrollArea,
    QSlider,
    QSpinBox,
    QToolButton,
    QVBoxLayout,
    QWidget,
)

from nodeibl.params import Param

from . import choices as choice_menus
from . import commands
from .document import Document
from .model import relative_path

SLIDER_STEPS = 1000
BIG = 1e9
SPIN_W = 78  # a spin box's width, whatever its range (a ±1e9 range would otherwise ask for 150 px)
ERROR_STYLE = "color: #ff8a80;"
_drag_ids = itertools.count(1)


class ParamEditor(QWidget):
    """Base: `edited(value, merge_key)` when the user changes the value; `set_value` from the model."""

    edited = Signal(object, object)

    def __init__(self, spec: Param, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.spec = spec
        self._updating = False
        self.setToolTip(spec.doc)

    def set_value(self, value: Any) -> None:
        self._updating = True
        try:
            self._show(value)
        finally:
            self._updating = False

    def _show(self, value: Any) -> None:
        raise NotImplementedError  # every editor subclass draws its own value

    def _emit(self, value: Any, key: Any = None) -> None:
        if not self._updating:
            self.edited.emit(value, key)

    def _row(self, *widgets: QWidget) -> QHBoxLayout:
        """This editor's margin-less horizontal layout, holding `widgets` (more can be added)."""
        lay = QHBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        for w in widgets:
            lay.addWidget(w)
        return lay


def _spin_range(spec: Param) -> tuple[float, float]:
    """What a spin box accepts: anything finite. Out-of-range entries reach the spec's validation,
    which refuses them with a message, instead of being silently clamped by the widget."""
    return (-BIG, BIG)


class _Compact:
    """Mix-in: a spin box whose size hint does not grow with its range or decimals."""

    def sizeHint(self) -> QSize:  # noqa: N802 - Qt API
        h = super().sizeHint()
        return QSize(SPIN_W, h.height())

    def minimumSizeHint(self) -> QSize:  # noqa: N802 - Qt API
        h = super().minimumSizeHint()
        return QSize(min(h.width(), 56), h.height())


class CompactSpin(_Compact, QSpinBox):
    pass


class CompactDoubleSpin(_Compact, QDoubleSpinBox):
    def textFromValue(self, value: float) -> str:  # noqa: N802 - Qt API
        return f"{value:.6g}"  # 0.5, not 0.5000; 12345.6, not 1.23456e+04 until that matters

    def valueFromText(self, text: str) -> float:  # noqa: N802 - Qt API
        try:
            return float(text.replace(",", "."))
        except ValueError:
            return self.value()

    def validate(self, text: str, pos: int) -> object:
        from PySide6.QtGui import QValidator

        t = text.strip().replace(",", ".")
        if t in ("", "-", "+", ".", "-.", "+.") or t.lower().endswith(("e", "e-", "e+")):
            return QValidator.State.Intermediate, text, pos
        try:
            float(t)
        except ValueError:
            return QValidator.State.Invalid, text, pos
        return QValidator.State.Acceptable, text, pos


class NumberEditor(ParamEditor):
    """Slider over `slider_range` (when declared) plus a spin box for exact entry of any legal value."""

    def __init__(self, spec: Param, parent: QWidget | None = None) -> None:
        super().__init__(spec, parent)
        lay = self._row()
        self.is_int = spec.kind == "int"
        self.spin = CompactSpin() if self.is_int else CompactDoubleSpin()
        lo, hi = _spin_range(spec)
        if self.is_int:
            self.spin.setRange(-2**31 + 1, 2**31 - 1)
        else:
            self.spin.setDecimals(6)
            self.spin.setRange(lo, hi)
            self.spin.setSingleStep(_step(spec))
        self.spin.setKeyboardTracking(False)
        self.range = spec.slider_range
        self.slider: QSlider | None = None
        self._drag_key: Any = None
        if self.range is not None and self.range[1] > self.range[0]:
            self.slider = QSlider(Qt.Orientation.Horizontal)
            self.slider.setMinimumWidth(60)
            steps = int(self.range[1] - self.range[0]) if self.is_int else SLIDER_STEPS
            self.slider.setRange(0, max(1, steps))
            self.slider.sliderPressed.connect(self._drag_start)
            self.slider.sliderReleased.connect(self._drag_end)
            self.slider.valueChanged.connect(self._slid)
            lay.addWidget(self.slider, 1)
        lay.addWidget(self.spin)
        self.spin.valueChanged.connect(self._spun)

    def _to_slider(self, v: float) -> int:
        lo, hi = self.range
        return round((min(max(v, lo), hi) - lo) / (hi - lo) * self.slider.maximum())

    def _from_slider(self, i: int) -> float:
        lo, hi = self.range
        v = lo + (hi - lo) * i / self.slider.maximum()
        return int(round(v)) if self.is_int else float(f"{v:.6g}")

    def _show(self, value: Any) -> None:
        self.spin.setValue(value)
        if self.slider is not None:
            self.slider.setValue(self._to_slider(float(value)))

    def _drag_start(self) -> None:
        self._drag_key = ("drag", next(_drag_ids))

    def _drag_end(self) -> None:
        self._drag_key = None

    def _slid(self, i: int) -> None:
        if self._updating:
            return
        v = self._from_slider(i)
        self._updating = True
        self.spin.setValue(v)
        self._updating = False
        self._emit(v, self._drag_key or ("drag", next(_drag_ids)))

    def _spun(self, v: float) -> None:
        if self._updating:
            return
        if self.slider is not None:
            self._updating = True
            self.slider.setValue(self._to_slider(float(v)))
            self._updating = False
        self._emit(int(v) if self.is_int else float(v))


def _step(spec: Param) -> float:
    r = spec.slider_range
    if r is None:
        return 0.1
    span = r[1] - r[0]
    return float(f"{span / 100:.1g}") or 0.01


class BoolEditor(ParamEditor):
    def __init__(self, spec: Param, parent: QWidget | None = None) -> None:
        super().__init__(spec, parent)
        self.box = QCheckBox(self)
        self._row(self.box)
        self.box.toggled.connect(lambda b: self._emit(bool(b)))

    def _show(self, value: Any) -> None:
        self.box.setChecked(bool(value))


class EnumEditor(ParamEditor):
    def __init__(self, spec: Param, parent: QWidget | None = None) -> None:
        super().__init__(spec, parent)
        self.combo = QComboBox(self)
        self.combo.addItems(list(spec.choices))
        self._row(self.combo)
        self.combo.currentTextChanged.connect(lambda t: self._emit(str(t)))

    def _show(self, value: Any) -> None:
        self.combo.setCurrentText(str(value))


class TextEditor(ParamEditor):
    """String, or path with a file picker (paths are stored relative to the graph's folder)."""

    def __init__(self, spec: Param, base_dir: Path, save_dialog: bool, parent: QWidget | None = None) -> None:
        super().__init__(spec, parent)
        self.base_dir, self.save_dialog = base_dir, save_dialog
        self.edit = QLineEdit(self)
        self.edit.setMinimumWidth(60)
        self._shown = ""
        lay = self._row()
        lay.addWidget(self.edit, 1)
        self.edit.editingFinished.connect(self._commit)
        if spec.kind == "path":
            self.browse = QToolButton(self)
            self.browse.setText("…")
            self.browse.setToolTip("choose a file")
            self.browse.clicked.connect(self.pick)
            lay.addWidget(self.browse)

    def _commit(self) -> None:
        # editingFinished fires on Return and again when focus leaves: only a change is an edit
        if self.edit.text() != self._shown:
            self._shown = self.edit.text()
            self._emit(self.edit.text())

    def _show(self, value: Any) -> None:
        self._shown = str(value)
        self.edit.setText(str(value))

    def pick(self) -> None:
        pattern = " ".join(f"*{e}" for e in self.spec.filters) or "*"
        filt = f"{self.spec.name} ({pattern});;all files (*)"
        start = str((self.base_dir / self.edit.text()).parent) if self.edit.text() else str(self.base_dir)
        if self.save_dialog:
            path, _ = QFileDialog.getSaveFileName(self, f"{self.spec.name}", start, filt)
        else:
            path, _ = QFileDialog.getOpenFileName(self, f"{self.spec.name}", start, filt)
        if path:
            rel = relative_path(path, self.base_dir)
            self.edit.setText(rel)
            self._shown = rel
            self._emit(rel)


class ChoiceEditor(ParamEditor):
    """A string param with a menu of the node type's choices (ui/choices.py); still editable, because a
    value may be typed (several looks, a role): the node's check() judges it. `refresh(params)`
    re-lists after another param changed (a view list follows its display)."""

    def __init__(self, spec: Param, choices: choice_menus.Provider, params: dict[str, Any],
                 parent: QWidget | None = None) -> None:
        super().__init__(spec, parent)
        self.choices = choices
        self.combo = QComboBox(self)
        self.combo.setEditable(True)
        self.combo.setInsertPolicy(QComboBox.InsertPolicy.NoInsert)
        self.combo.setSizeAdjustPolicy(QComboBox.SizeAdjustPolicy.AdjustToMinimumContentsLengthWithIcon)
        self.combo.setMinimumContentsLength(8)
        self.combo.lineEdit().setPlaceholderText("(config default)")
        self._shown = ""
        lay = QHBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.addWidget(self.combo, 1)
        self.refresh(params)
        self.combo.textActivated.connect(lambda _t: self._commit())
        self.combo.lineEdit().editingFinished.connect(self._commit)

    def items(self) -> list[str]:
        return [self.combo.itemText(i) for i in range(self.combo.count())]

    def refresh(self, params: dict[str, Any]) -> None:
        listed = self.choices(params) or []
        if listed == self.items():
            return
        self._updating = True
        try:
            self.combo.clear()
            self.combo.addItems(listed)
            self.combo.setEditText(self._shown)
        finally:
            self._updating = False

    def _commit(self) -> None:
        text = self.combo.currentText()
        if text != self._shown:
            self._shown = text
            self._emit(text)

    def _show(self, value: Any) -> None:
        self._shown = str(value)
        self.combo.setEditText(str(value))


class Vec3Editor(ParamEditor):
    """Three spin boxes; a colour also gets a swatch that opens a colour picker (HDR values keep
    their magnitude: the picker edits the hue/saturation, the brightest channel sets the scale)."""

    def __init__(self, spec: Param, parent: QWidget | None = None) -> None:
        super().__init__(spec, parent)
        lay = self._row()
        lo, hi = _spin_range(spec)
        self.spins = []
        for _ in range(3):
            s = CompactDoubleSpin(self)
            s.setDecimals(6)
            s.setRange(lo, hi)
            s.setSingleStep(0.05)
            s.setKeyboardTracking(False)
            s.valueChanged.connect(self._spun)
            lay.addWidget(s, 1)
            self.spins.append(s)
        self.swatch: QPushButton | None = None
        if spec.kind == "color":
            self.swatch = QPushButton(self)
            self.swatch.setFixedWidth(24)
            self.swatch.setToolTip("pick a colour")
            self.swatch.clicked.connect(self.pick)
            lay.addWidget(self.swatch)

    def value(self) -> list[float]:
        return [float(s.value()) for s in self.spins]

    def _spun(self, _v: float) -> None:
        if self._updating:
            return
        self._paint_swatch()
        self._emit(self.value())

    def _show(self, value: Any) -> None:
        for s, v in zip(self.spins, value, strict=True):
            s.setValue(float(v))
        self._paint_swatch()

    def _paint_swatch(self) -> None:
        if self.swatch is not None:
            c = self._qcolor(self.value())
            self.swatch.setStyleSheet(f"background-color: {c.name()};")

    @staticmethod
    def _qcolor(rgb: list[float]) -> QColor:
        m = max(max(rgb), 1.0)
        return QColor.fromRgbF(*[min(max(v / m, 0.0), 1.0) ** (1 / 2.2) for v in rgb])

    def pick(self) -> None:
        rgb = self.value()
        scale = max(max(rgb), 1.0)
        c = QColorDialog.getColor(self._qcolor(rgb), self, self.spec.name)
        if c.isValid():
            new = [round(c.redF() ** 2.2 * scale, 4), round(c.greenF() ** 2.2 * scale, 4),
                   round(c.blueF() ** 2.2 * scale, 4)]
            self.set_value(new)
            self._emit(new)


def make_editor(spec: Param, base_dir: Path, save_dialog: bool, cls: type | None = None,
                params: dict[str, Any] | None = None) -> ParamEditor:
    """The editor for a param; a string param of a node type `cls` that lists choices gets a menu."""
    if spec.kind == "string" and cls is not None:
        menu = choice_menus.provider(cls, spec.name)
        if menu is not None:
            return ChoiceEditor(spec, menu, params or {})
    if spec.kind in ("float", "int"):
        return NumberEditor(spec)
    if spec.kind == "bool":
        return BoolEditor(spec)
    if spec.kind == "enum":
        return EnumEditor(spec)
    if spec.kind in ("string", "path"):
        return TextEditor(spec, base_dir, save_dialog)
    return Vec3Editor(spec)


class WheelGuard(QObject):
    """Wheel over a value widget without keyboard focus scrolls the panel instead (Qt's default
    turns the value, so scrolling a long panel edited whatever passed under the cursor)."""

    def __init__(self, panel: QScrollArea) -> None:
        super().__init__(panel)
        self.panel = panel

    def eventFilter(self, obj: QObject, event: QEvent) -> bool:  # noqa: N802 - Qt API
        if event.type() == QEvent.Type.Wheel and isinstance(obj, (QAbstractSpinBox, QComboBox, QAbstractSlider)):
            if not obj.hasFocus():
                QCoreApplication.sendEvent(self.panel.verticalScrollBar(), event)
                return True
        return False


def guard_wheel(widget: QWidget, guard: WheelGuard) -> None:
    for child in [widget, *widget.findChildren(QWidget)]:
        if isinstance(child, (QAbstractSpinBox, QComboBox, QAbstractSlider)):
            child.setFocusPolicy(Qt.FocusPolicy.StrongFocus)  # the wheel never takes focus
            child.installEventFilter(guard)


class ParamRow(QWidget):
    """One param: its name and a reset button, the editor at full width, an inline message."""

    def __init__(self, spec: Param, editor: ParamEditor, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.spec, self.editor = spec, editor
        lay = QVBoxLayout(self)
        lay.setContentsMargins(0, 2, 0, 2)
        lay.setSpacing(2)
        head = QHBoxLayout()
        head.setContentsMargins(0, 0, 0, 0)
        self.label = QLabel(spec.name)
        self.label.setToolTip(spec.doc)
        head.addWidget(self.label, 1)
        self.reset = QToolButton()
        self.reset.setText("↺")
        self.reset.setAutoRaise(True)
        self.reset.setToolTip(f"reset {spec.name} to its default {json.dumps(spec.default)}")
        head.addWidget(self.reset)
        lay.addLayout(head)
        lay.addWidget(editor)
        self.message = QLabel("")
        self.message.setWordWrap(True)
        self.message.setStyleSheet(ERROR_STYLE)
        self.message.hide()
        lay.addWidget(self.message)

    def set_default_state(self, is_default: bool) -> None:
        self.reset.setEnabled(not is_default)
        f = self.label.font()
        f.setBold(not is_default)  # changed params stand out, as in Nuke
        self.label.setFont(f)

    def show_message(self, text: str | None) -> None:
        self.message.setText(text or "")
        self.message.setVisible(bool(text))


class ParamPanel(QScrollArea):
    """Shows the current node's params; follows undo/redo through the document's signals."""

    viewRequested = Signal(str)
    dragging = Signal(bool)  # a slider drag started / ended (the viewer shows a proxy meanwhile)
    writeRequested = Signal(str)  # the Write button of a Save node (ui.write_action)

    def __init__(self, doc: Document, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.doc = doc
        self.node_id: str | None = None
        self.editors: dict[str, ParamEditor] = {}
        self.rows: dict[str, ParamRow] = {}
        self.wheel_guard = WheelGuard(self)
        self.setWidgetResizable(True)
        self.setMinimumWidth(240)
        doc.paramChanged.connect(self._on_param_changed)
        doc.nodeRemoved.connect(lambda nid: self.set_node(None) if nid == self.node_id else None)
        doc.reset.connect(lambda: self.set_node(None))
        self.set_node(None)

    def sizeHint(self) -> QSize:  # noqa: N802 - Qt API
        return QSize(320, 480)

    def set_node(self, node_id: str | None) -> None:
        self.node_id = node_id if node_id in self.doc.graph.nodes else None
        self.editors, self.rows = {}, {}
        self.write_button: QPushButton | None = None
        body = QWidget()
        outer = QVBoxLayout(body)
        if self.node_id is None:
            hint = QLabel("Select a node to edit its parameters.\n\nTab: add node · V: view\n"
                          "F: frame · M: mute · L: auto-layout · F1: all shortcuts")
            hint.setWordWrap(True)
            outer.addWidget(hint)
            outer.addStretch(1)
            self.setWidget(body)
            return
        node = self.doc.graph.node(self.node_id)
        cls = node.cls
        title = QLabel(f"<b>{self.node_id}</b> &nbsp; <i>{cls.type_name}</i> [{cls.category}]")
        title.setWordWrap(True)
        outer.addWidget(title)
        doc_label = QLabel(cls.doc)
        doc_label.setWordWrap(True)
        outer.addWidget(doc_label)
        save_dialog = cls.category == "Output"
        values = node.effective_params()
        for spec in cls.params:
            editor = make_editor(spec, self.doc.graph.base_dir, save_dialog, cls, values)
            editor.set_value(values[spec.name])
            editor.edited.connect(lambda v, key, name=spec.name: self._edited(name, v, key))
            if isinstance(editor, NumberEditor) and editor.slider is not None:
                editor.slider.sliderPressed.connect(lambda: self.dragging.emit(True))
                editor.slider.sliderReleased.connect(lambda: self.dragging.emit(False))
            row = ParamRow(spec, editor)
            row.reset.clicked.connect(lambda _c=False, name=spec.name: self._reset(name))
            row.set_default_state(spec.name not in node.params)
            guard_wheel(row, self.wheel_guard)
            outer.addWidget(row)
            self.editors[spec.name] = editor
            self.rows[spec.name] = row
        if any(s.kind == "path" and s.output for s in cls.params):  # Save: written on this button only
            self.write_button = QPushButton("Write")
            self.write_button.setToolTip("evaluate this node and write its file (opening or evaluating never writes)")
            self.write_button.clicked.connect(lambda _c=False, nid=self.node_id: self.writeRequested.emit(nid))
            outer.addWidget(self.write_button)
        self.stats = QLabel("")
        self.stats.setWordWrap(True)
        self.stats.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        outer.addWidget(self.stats)
        outer.addStretch(1)
        self.setWidget(body)

    def show_report(self, report: Any, waiting: list[str] | None = None) -> None:
        """Status, time and the node's stats under the params (`waiting`: unconnected inputs, shown
        as a neutral "needs input" rather than an error)."""
        if self.node_id is None or not hasattr(self, "stats"):
            return
        if waiting:
            self.stats.setText(f"status: needs input — connect {', '.join(waiting)}")
            return
        lines = [f"status: {report.status}" + (f" · {report.seconds * 1000:.1f} ms"
                                               if report.seconds and report.status == "computed" else "")]
        if report.error:
            lines.append(report.error)
        for k, v in list(report.stats.items())[:16]:
            lines.append(f"{k}: {v:.5g}" if isinstance(v, float) else f"{k}: {v}")
        lines.extend(f"note: {m}" for m in report.messages)
        self.stats.setText("\n".join(lines))

    def _edited(self, name: str, value: Any, key: Any) -> None:
        if self.node_id is None:
            return
        row = self.rows.get(name)
        node = self.doc.graph.node(self.node_id)
        try:
            cmd = commands.SetParams(self.doc, self.node_id, {name: value}, key)
        except Exception as exc:  # noqa: BLE001 - an invalid entry: say why inline, keep the model value
            if row is not None:
                row.show_message(_short(str(exc), name))
            value_now = node.effective_params()[name]
            self.editors[name].set_value(value_now)
            return
        if row is not None:
            row.show_message(None)
        if key is None and node.effective_params()[name] == value:
            return  # nothing changes: no undo step
        self.doc.undo.push(cmd)

    def _reset(self, name: str) -> None:
        if self.node_id is not None and name in self.doc.graph.node(self.node_id).params:
            self.doc.undo.push(commands.SetParams(self.doc, self.node_id, {name: None}, text=f"Reset {name}"))
        row = self.rows.get(name)
        if row is not None:
            row.show_message(None)

    def _on_param_changed(self, node_id: str, name: str) -> None:
        if node_id != self.node_id or name not in self.editors:
            return
        node = self.doc.graph.node(node_id)
        values = node.effective_params()
        self.editors[name].set_value(values[name])
        self.rows[name].set_default_state(name not in node.params)
        for editor in self.editors.values():
            if isinstance(editor, ChoiceEditor):
                editor.refresh(values)


def _short(message: str, name: str) -> str:
    """'node 'x' (T) param 'sigma': must be >= 0' -> 'must be >= 0' (the row already names it)."""
    tail = message.split(f"param '{name}':", 1)
    return tail[1].strip() if len(tail) == 2 else message

"""The parameter panel, generated from the node type's param specs: sliders over the declared range
with exact entry, enum combos, file pickers, colour pickers and vec3 fields. Every change is an undo
command; one slider drag is one undo step (commands with the same merge key merge)."""

from __future__ import annotations

import itertools
import json
from pathlib import Path
from typing import Any

from PySide6.QtCore import Qt, Signal
from PySide6.QtGui import QColor
from PySide6.QtWidgets import (
    QCheckBox,
    QColorDialog,
    QComboBox,
    QDoubleSpinBox,
    QFileDialog,
    QFormLayout,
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

from . import commands
from .document import Document
from .model import relative_path

SLIDER_STEPS = 1000
BIG = 1e9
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


def _spin_range(spec: Param) -> tuple[float, float]:
    return (spec.min if spec.min is not None else -BIG, spec.max if spec.max is not None else BIG)


class NumberEditor(ParamEditor):
    """Slider over `slider_range` (when declared) plus a spin box for exact entry of any legal value."""

    def __init__(self, spec: Param, parent: QWidget | None = None) -> None:
        super().__init__(spec, parent)
        lay = QHBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        self.is_int = spec.kind == "int"
        self.spin = QSpinBox() if self.is_int else QDoubleSpinBox()
        lo, hi = _spin_range(spec)
        if self.is_int:
            self.spin.setRange(int(max(lo, -2**31 + 1)), int(min(hi, 2**31 - 1)))
        else:
            self.spin.setDecimals(4)
            self.spin.setRange(lo, hi)
            self.spin.setSingleStep(_step(spec))
        self.spin.setKeyboardTracking(False)
        self.spin.setMinimumWidth(80)
        self.range = spec.slider_range
        self.slider: QSlider | None = None
        self._drag_key: Any = None
        if self.range is not None and self.range[1] > self.range[0]:
            self.slider = QSlider(Qt.Orientation.Horizontal)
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
        lay = QHBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.addWidget(self.box)
        self.box.toggled.connect(lambda b: self._emit(bool(b)))

    def _show(self, value: Any) -> None:
        self.box.setChecked(bool(value))


class EnumEditor(ParamEditor):
    def __init__(self, spec: Param, parent: QWidget | None = None) -> None:
        super().__init__(spec, parent)
        self.combo = QComboBox(self)
        self.combo.addItems(list(spec.choices))
        lay = QHBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.addWidget(self.combo)
        self.combo.currentTextChanged.connect(lambda t: self._emit(str(t)))

    def _show(self, value: Any) -> None:
        self.combo.setCurrentText(str(value))


class TextEditor(ParamEditor):
    """String, or path with a file picker (paths are stored relative to the graph's folder)."""

    def __init__(self, spec: Param, base_dir: Path, save_dialog: bool, parent: QWidget | None = None) -> None:
        super().__init__(spec, parent)
        self.base_dir, self.save_dialog = base_dir, save_dialog
        self.edit = QLineEdit(self)
        lay = QHBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.addWidget(self.edit, 1)
        self.edit.editingFinished.connect(self._commit)
        if spec.kind == "path":
            self.browse = QToolButton(self)
            self.browse.setText("…")
            self.browse.setToolTip("choose a file")
            self.browse.clicked.connect(self.pick)
            lay.addWidget(self.browse)

    def _commit(self) -> None:
        self._emit(self.edit.text())

    def _show(self, value: Any) -> None:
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
            self._emit(rel)


class Vec3Editor(ParamEditor):
    """Three spin boxes; a colour also gets a swatch that opens a colour picker (HDR values keep
    their magnitude: the picker edits the hue/saturation, the brightest channel sets the scale)."""

    def __init__(self, spec: Param, parent: QWidget | None = None) -> None:
        super().__init__(spec, parent)
        lay = QHBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lo, hi = _spin_range(spec)
        self.spins = []
        for _ in range(3):
            s = QDoubleSpinBox(self)
            s.setDecimals(4)
            s.setRange(lo, hi)
            s.setSingleStep(0.05)
            s.setKeyboardTracking(False)
            s.valueChanged.connect(self._spun)
            lay.addWidget(s)
            self.spins.append(s)
        self.swatch: QPushButton | None = None
        if spec.kind == "color":
            self.swatch = QPushButton(self)
            self.swatch.setFixedWidth(28)
            self.swatch.setToolTip("pick a colour")
            self.swatch.clicked.connect(self.pick)
            lay.addWidget(self.swatch)

    def value(self) -> list[float]:
        return [float(s.value()) for s in self.spins]

    def _spun(self, _v: float) -> None:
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


def make_editor(spec: Param, base_dir: Path, save_dialog: bool) -> ParamEditor:
    if spec.kind in ("float", "int"):
        return NumberEditor(spec)
    if spec.kind == "bool":
        return BoolEditor(spec)
    if spec.kind == "enum":
        return EnumEditor(spec)
    if spec.kind in ("string", "path"):
        return TextEditor(spec, base_dir, save_dialog)
    return Vec3Editor(spec)


class ParamPanel(QScrollArea):
    """Shows the current node's params; follows undo/redo through the document's signals."""

    viewRequested = Signal(str)

    def __init__(self, doc: Document, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.doc = doc
        self.node_id: str | None = None
        self.editors: dict[str, ParamEditor] = {}
        self.setWidgetResizable(True)
        self.setMinimumWidth(320)
        doc.paramChanged.connect(self._on_param_changed)
        doc.nodeRemoved.connect(lambda nid: self.set_node(None) if nid == self.node_id else None)
        doc.reset.connect(lambda: self.set_node(None))
        self.set_node(None)

    def set_node(self, node_id: str | None) -> None:
        self.node_id = node_id if node_id in self.doc.graph.nodes else None
        self.editors = {}
        body = QWidget()
        outer = QVBoxLayout(body)
        if self.node_id is None:
            outer.addWidget(QLabel("Select a node to edit its parameters.\n\nTab: add node · V: view\n"
                                   "F: frame · M: mute · L: auto-layout"))
            outer.addStretch(1)
            self.setWidget(body)
            return
        node = self.doc.graph.node(self.node_id)
        cls = node.cls
        title = QLabel(f"<b>{self.node_id}</b> &nbsp; <i>{cls.type_name}</i> [{cls.category}]")
        outer.addWidget(title)
        doc_label = QLabel(cls.doc)
        doc_label.setWordWrap(True)
        outer.addWidget(doc_label)
        form = QFormLayout()
        save_dialog = cls.category == "Output"
        values = node.effective_params()
        for spec in cls.params:
            editor = make_editor(spec, self.doc.graph.base_dir, save_dialog)
            editor.set_value(values[spec.name])
            editor.edited.connect(lambda v, key, name=spec.name: self._edited(name, v, key))
            label = QLabel(spec.name)
            label.setToolTip(spec.doc)
            row = QWidget()
            rl = QHBoxLayout(row)
            rl.setContentsMargins(0, 0, 0, 0)
            rl.addWidget(editor, 1)
            reset = QToolButton()
            reset.setText("↺")
            reset.setToolTip(f"reset to default {json.dumps(spec.default)}")
            reset.clicked.connect(lambda _c=False, name=spec.name: self._reset(name))
            rl.addWidget(reset)
            form.addRow(label, row)
            self.editors[spec.name] = editor
        outer.addLayout(form)
        self.stats = QLabel("")
        self.stats.setWordWrap(True)
        self.stats.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        outer.addWidget(self.stats)
        outer.addStretch(1)
        self.setWidget(body)

    def show_report(self, report: Any) -> None:
        """Status, time and the node's stats under the params."""
        if self.node_id is None or not hasattr(self, "stats"):
            return
        lines = [f"status: {report.status}" + (f" · {report.seconds * 1000:.1f} ms" if report.seconds else "")]
        if report.error:
            lines.append(report.error)
        for k, v in list(report.stats.items())[:16]:
            lines.append(f"{k}: {v:.5g}" if isinstance(v, float) else f"{k}: {v}")
        lines.extend(f"note: {m}" for m in report.messages)
        self.stats.setText("\n".join(lines))

    def _edited(self, name: str, value: Any, key: Any) -> None:
        if self.node_id is None:
            return
        try:
            cmd = commands.SetParams(self.doc, self.node_id, {name: value}, key)
        except Exception as exc:  # noqa: BLE001 - an invalid entry: show why and restore the model value
            self.setToolTip(str(exc))
            self._on_param_changed(self.node_id, name)
            return
        self.doc.undo.push(cmd)

    def _reset(self, name: str) -> None:
        if self.node_id is not None and name in self.doc.graph.node(self.node_id).params:
            self.doc.undo.push(commands.SetParams(self.doc, self.node_id, {name: None}))

    def _on_param_changed(self, node_id: str, name: str) -> None:
        if node_id != self.node_id or name not in self.editors:
            return
        value = self.doc.graph.node(node_id).effective_params()[name]
        self.editors[name].set_value(value)

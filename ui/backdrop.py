"""Backdrops: coloured, titled boxes with an optional note that group nodes (Nuke's backdrops,
Blender's frames). They live in the graph file's top-level "ui" object, `{"backdrops": [...]}`, which
the engine never reads (kept like any unknown key), so they cannot change results.

Dragging a backdrop's title moves it and the nodes inside it; its corner handle resizes it;
double-click edits the title and note. Every change is one undo step.
"""

from __future__ import annotations

import copy
from typing import Any

from PySide6.QtCore import QPointF, QRectF, Qt
from PySide6.QtGui import QColor, QFont, QPainter, QPen
from PySide6.QtWidgets import QGraphicsItem, QGraphicsSceneMouseEvent, QStyleOptionGraphicsItem, QWidget

TITLE_H = 24.0
HANDLE = 14.0
MARGIN = 30.0
MIN_W, MIN_H = 120.0, 60.0
COLORS = ("#5a6b4a", "#4a5f6b", "#6b4a5e", "#6b624a")


def backdrops(graph: Any) -> list[dict]:
    """A copy of the graph's backdrops (dicts with id, title, note, rect [x, y, w, h], color);
    malformed entries are skipped."""
    ui = graph.extra.get("ui")
    items = ui.get("backdrops") if isinstance(ui, dict) else None
    return [copy.deepcopy(b) for b in items if _valid(b)] if isinstance(items, list) else []


def _valid(b: Any) -> bool:
    try:
        return isinstance(b, dict) and isinstance(b.get("id"), str) and len([float(v) for v in b["rect"]]) == 4
    except (KeyError, TypeError, ValueError):
        return False


def set_backdrops(graph: Any, items: list[dict]) -> None:
    ui = graph.extra.get("ui") if isinstance(graph.extra.get("ui"), dict) else {}
    ui = dict(ui)
    if items:
        ui["backdrops"] = copy.deepcopy(items)
    else:
        ui.pop("backdrops", None)
    if ui:
        graph.extra["ui"] = ui
    else:
        graph.extra.pop("ui", None)


def around(rects: list[tuple[float, float, float, float]]) -> list[float]:
    """A backdrop rect [x, y, w, h] enclosing node rects (x0, y0, x1, y1) with room for the title."""
    x0 = min(r[0] for r in rects) - MARGIN
    y0 = min(r[1] for r in rects) - MARGIN - TITLE_H
    x1 = max(r[2] for r in rects) + MARGIN
    y1 = max(r[3] for r in rects) + MARGIN
    return [round(x0, 1), round(y0, 1), round(x1 - x0, 1), round(y1 - y0, 1)]


def fresh_id(items: list[dict]) -> str:
    taken = {b["id"] for b in items}
    i = 1
    while f"backdrop{i}" in taken:
        i += 1
    return f"backdrop{i}"


class BackdropItem(QGraphicsItem):
    """One backdrop, drawn behind nodes and wires."""

    def __init__(self, scene: Any, data: dict) -> None:
        super().__init__()
        self.node_scene = scene
        self.data_ = copy.deepcopy(data)
        self.setZValue(-10)
        self.setFlag(QGraphicsItem.GraphicsItemFlag.ItemIsSelectable)
        self.setAcceptHoverEvents(True)
        self._drag: tuple[str, QPointF, list[float], dict[str, tuple[float, float]]] | None = None
        self._apply_rect()

    @property
    def backdrop_id(self) -> str:
        return self.data_["id"]

    def rect(self) -> QRectF:
        x, y, w, h = (float(v) for v in self.data_["rect"])
        return QRectF(0, 0, w, h)

    def _apply_rect(self) -> None:
        self.prepareGeometryChange()
        x, y, _w, _h = (float(v) for v in self.data_["rect"])
        self.setPos(x, y)
        self.update()

    def boundingRect(self) -> QRectF:
        return self.rect().adjusted(-2, -2, 2, 2)

    def paint(self, p: QPainter, option: QStyleOptionGraphicsItem, widget: QWidget | None = None) -> None:
        r = self.rect()
        color = QColor(self.data_.get("color") or COLORS[0])
        fill = QColor(color)
        fill.setAlpha(70)
        p.setRenderHint(QPainter.RenderHint.Antialiasing)
        p.setPen(QPen(QColor("#f0c040") if self.isSelected() else color.lighter(130), 1.5))
        p.setBrush(fill)
        p.drawRoundedRect(r, 6, 6)
        head = QColor(color)
        head.setAlpha(200)
        p.setPen(Qt.PenStyle.NoPen)
        p.setBrush(head)
        p.drawRoundedRect(QRectF(0, 0, r.width(), TITLE_H), 6, 6)
        f = QFont()
        f.setPointSizeF(10.0)
        f.setBold(True)
        p.setFont(f)
        p.setPen(QColor("#f4f4f4"))
        p.drawText(QRectF(8, 0, r.width() - 16, TITLE_H), Qt.AlignmentFlag.AlignVCenter | Qt.TextFlag.TextSingleLine,
                   p.fontMetrics().elidedText(self.data_.get("title", ""), Qt.TextElideMode.ElideRight,
                                              int(r.width() - 16)))
        note = self.data_.get("note", "")
        if note:
            f.setBold(False)
            f.setPointSizeF(9.0)
            p.setFont(f)
            p.setPen(QColor("#dcdcdc"))
            p.drawText(QRectF(8, TITLE_H + 4, r.width() - 16, r.height() - TITLE_H - 8),
                       Qt.TextFlag.TextWordWrap | Qt.AlignmentFlag.AlignLeft | Qt.AlignmentFlag.AlignTop, note)
        p.setPen(QPen(QColor("#c0c0c0"), 1.0))
        for k in (4, 8, 12):  # the resize grip
            p.drawLine(QPointF(r.width() - k, r.height() - 2), QPointF(r.width() - 2, r.height() - k))

    def contained_nodes(self) -> list[str]:
        box = self.sceneBoundingRect()
        return [nid for nid, item in self.node_scene.nodes.items() if box.contains(item.sceneBoundingRect())]

    # ------------------------------------------------------------------------------ mouse
    def mousePressEvent(self, event: QGraphicsSceneMouseEvent) -> None:  # noqa: N802 - Qt API
        r = self.rect()
        pos = event.pos()
        if event.button() != Qt.MouseButton.LeftButton:
            event.ignore()
            return
        if pos.x() > r.width() - HANDLE and pos.y() > r.height() - HANDLE:
            mode = "resize"
        elif pos.y() <= TITLE_H:
            mode = "move"
        else:
            event.ignore()  # the body lets the rubber band select the nodes on it
            return
        nodes = {nid: (self.node_scene.nodes[nid].pos().x(), self.node_scene.nodes[nid].pos().y())
                 for nid in (self.contained_nodes() if mode == "move" else [])}
        self._drag = (mode, event.scenePos(), list(self.data_["rect"]), nodes)
        self.node_scene.clearSelection()
        self.setSelected(True)
        event.accept()

    def mouseMoveEvent(self, event: QGraphicsSceneMouseEvent) -> None:  # noqa: N802 - Qt API
        if self._drag is None:
            return
        mode, start, rect, nodes = self._drag
        d = event.scenePos() - start
        if mode == "move":
            self.data_["rect"] = [rect[0] + d.x(), rect[1] + d.y(), rect[2], rect[3]]
            for nid, (x, y) in nodes.items():
                self.node_scene.nodes[nid].setPos(x + d.x(), y + d.y())
        else:
            self.data_["rect"] = [rect[0], rect[1], max(MIN_W, rect[2] + d.x()), max(MIN_H, rect[3] + d.y())]
        self._apply_rect()

    def mouseReleaseEvent(self, event: QGraphicsSceneMouseEvent) -> None:  # noqa: N802 - Qt API
        if self._drag is None:
            return
        mode, _start, rect, nodes = self._drag
        self._drag = None
        new = [round(float(v), 1) for v in self.data_["rect"]]
        if new == [round(float(v), 1) for v in rect]:
            return
        moves = {nid: (old, (self.node_scene.nodes[nid].pos().x(), self.node_scene.nodes[nid].pos().y()))
                 for nid, old in nodes.items()}
        self.node_scene.backdropEdited.emit(self.backdrop_id, {"rect": new}, moves,
                                            "Move backdrop" if mode == "move" else "Resize backdrop")

    def mouseDoubleClickEvent(self, event: QGraphicsSceneMouseEvent) -> None:  # noqa: N802 - Qt API
        self.node_scene.backdropEditRequested.emit(self.backdrop_id)
        event.accept()

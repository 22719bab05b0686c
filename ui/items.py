"""The node graph's items: nodes with typed coloured ports, status, timing and a thumbnail; edges
as routed curves. Drawn and hit-tested here; the scene (ui/scene.py) keeps them in step with the
Document and the gestures (ui/gestures.py) turn mouse input on them into undo commands.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from PySide6.QtCore import QPointF, QRectF, Qt
from PySide6.QtGui import QBrush, QColor, QFont, QFontMetricsF, QImage, QPainter, QPainterPath, QPen, QPixmap
from PySide6.QtWidgets import (
    QGraphicsItem,
    QGraphicsPathItem,
    QGraphicsSceneMouseEvent,
    QStyleOptionGraphicsItem,
    QWidget,
)

from nodeibl.datatypes import type_color
from nodeibl.graph import Edge
from nodeibl.registry import Port

from .layout import FOOTER_H, HEADER_H, NODE_W, PORT_R, ROW_H, THUMB_H, THUMB_PAD, Segment, route
from .model import node_pos, unconnected_inputs

# The items' `scene` is the ui.scene.NodeScene that owns them (not imported: it imports this module).
NodeScene = Any

STATUS_COLORS = {"computed": "#4caf50", "cached": "#2e86c1", "error": "#e74c3c", "blocked": "#e67e22",
                 "pending": "#777777", "unconnected": "#8a8a8a", "running": "#8fd3ff"}


def array_to_pixmap(rgb8: np.ndarray) -> QPixmap:
    """(H, W, 3) uint8 -> QPixmap (copies, so the array may be freed)."""
    a = np.ascontiguousarray(rgb8)
    h, w = a.shape[:2]
    img = QImage(a.data, w, h, 3 * w, QImage.Format.Format_RGB888)
    return QPixmap.fromImage(img.copy())


HEADER_SPACE = 10.0  # between the id and the type name


def header_fonts() -> tuple[QFont, QFont]:
    title = QFont()
    title.setPointSizeF(8.5)
    title.setBold(True)
    kind = QFont()
    kind.setPointSizeF(7.5)
    return title, kind


def elided_header(title: str, type_name: str, width: float = NODE_W - 22) -> tuple[str, str]:
    """The id and type name shortened with an ellipsis so they never overlap: the type name gets at
    most 45 % of the header when space is short, the id the rest."""
    tf, kf = header_fonts()
    tm, km = QFontMetricsF(tf), QFontMetricsF(kf)
    title_w = tm.horizontalAdvance(title)
    kind_w = min(km.horizontalAdvance(type_name), max(width * 0.45, width - title_w - HEADER_SPACE))
    kind = km.elidedText(type_name, Qt.TextElideMode.ElideRight, kind_w + 0.5)
    room = width - km.horizontalAdvance(kind) - HEADER_SPACE
    return tm.elidedText(title, Qt.TextElideMode.ElideRight, max(room, 10.0)), kind


class PortItem(QGraphicsItem):
    """One input or output socket; its colour is the port type's."""

    def __init__(self, node: NodeItem, port: Port, is_output: bool, index: int) -> None:
        super().__init__(node)
        self.node, self.port, self.is_output = node, port, is_output
        x = NODE_W if is_output else 0.0
        self.setPos(x, HEADER_H + ROW_H * (index + 0.5))
        self.color = QColor(type_color(port.type))
        self.setAcceptHoverEvents(True)
        self.hover = False
        flags = [port.type] + (["optional"] if port.optional else []) + (["multi"] if port.multi else [])
        self.setToolTip(f"{port.name}: {', '.join(flags)}" + (f"\n{port.doc}" if port.doc else ""))

    @property
    def ref(self) -> tuple[str, str]:
        return self.node.node_id, self.port.name

    def boundingRect(self) -> QRectF:
        r = PORT_R + 3
        return QRectF(-r, -r, 2 * r, 2 * r)

    def paint(self, p: QPainter, option: QStyleOptionGraphicsItem, widget: QWidget | None = None) -> None:
        p.setRenderHint(QPainter.RenderHint.Antialiasing)
        r = PORT_R + (1.5 if self.hover else 0)
        waiting = self.node.status == "unconnected" and self.port.name in self.node.unconnected_inputs()
        if not self.is_output and waiting:
            p.setPen(QPen(self.color, 2.0))  # waiting for a wire: a hollow socket, no red alarm
            p.setBrush(QColor("#2a2a2a"))
            p.drawEllipse(QPointF(0, 0), r - 1, r - 1)
            return
        p.setPen(QPen(QColor("#ffffff") if self.hover else QColor("#202020"), 1.5))
        p.setBrush(QBrush(self.color if not self.port.optional or self.hover else self.color.darker(130)))
        p.drawEllipse(QPointF(0, 0), r, r)

    def hoverEnterEvent(self, event: Any) -> None:
        self.hover = True
        self.update()

    def hoverLeaveEvent(self, event: Any) -> None:
        self.hover = False
        self.update()


class NodeItem(QGraphicsItem):
    """A node box: header (id, type), port rows, optional thumbnail, status footer."""

    def __init__(self, scene: NodeScene, node_id: str) -> None:
        super().__init__()
        self.node_scene = scene
        self.node_id = node_id
        node = scene.doc.graph.node(node_id)
        self.cls = node.cls
        self.setFlags(QGraphicsItem.GraphicsItemFlag.ItemIsMovable | QGraphicsItem.GraphicsItemFlag.ItemIsSelectable
                      | QGraphicsItem.GraphicsItemFlag.ItemSendsGeometryChanges)
        self.setAcceptHoverEvents(True)
        self.inputs = [PortItem(self, p, False, i) for i, p in enumerate(self.cls.inputs)]
        self.outputs = [PortItem(self, p, True, i) for i, p in enumerate(self.cls.outputs)]
        self.rows = max(len(self.inputs), len(self.outputs), 1)
        self.status = "pending"
        self.ms: float | None = None
        self.error: str | None = None
        self.messages: list[str] = []
        self.thumb: QPixmap | None = None
        self.thumb_src: Any = None  # the array the thumbnail came from (skip re-making the same one)
        self.progress: float | None = None  # this node's own progress while it runs
        self.viewed = False
        self._syncing = False
        self.setPos(*node_pos(scene.doc.graph, node_id))
        self._update_tooltip()

    # ------------------------------------------------------------------------------ geometry
    def height(self) -> float:
        return HEADER_H + ROW_H * self.rows + (THUMB_H + THUMB_PAD if self.thumb is not None else 0) + FOOTER_H

    def boundingRect(self) -> QRectF:
        return QRectF(-PORT_R - 2, -2, NODE_W + 2 * PORT_R + 4, self.height() + 4)

    def port(self, name: str, output: bool) -> PortItem | None:
        return next((p for p in (self.outputs if output else self.inputs) if p.port.name == name), None)

    # ------------------------------------------------------------------------------ state
    @property
    def muted(self) -> bool:
        node = self.node_scene.doc.graph.nodes.get(self.node_id)
        return bool(node and node.mute)

    def unconnected_inputs(self) -> list[str]:
        """Required inputs without a wire: the node waits for them (a neutral state, not an error)."""
        return unconnected_inputs(self.node_scene.doc.graph, self.node_id)

    def set_report(self, status: str, seconds: float | None, error: str | None, messages: list[str]) -> None:
        self.progress = None
        missing = self.unconnected_inputs()
        if status == "error" and missing and not self.muted:
            status, error = "unconnected", f"connect {', '.join(missing)} to compute"
        self.status, self.error, self.messages = status, error, list(messages)
        if status == "computed" and seconds is not None:
            self.ms = seconds * 1000.0
        elif status not in ("cached",):
            self.ms = None  # an error or a blocked node shows no stale time
        self._update_tooltip()
        self.update()
        for port in self.inputs:
            port.update()

    def set_progress(self, fraction: float | None) -> None:
        self.progress = fraction
        if fraction is not None:
            self.status = "running"
        self.update()

    def set_thumbnail(self, rgb8: np.ndarray | None) -> None:
        if rgb8 is self.thumb_src and (rgb8 is None) == (self.thumb is None):
            return
        self.prepareGeometryChange()
        self.thumb_src = rgb8
        self.thumb = array_to_pixmap(rgb8) if rgb8 is not None else None
        self.update()

    def _update_tooltip(self) -> None:
        lines = [f"{self.node_id} ({self.cls.type_name})", self.cls.doc]
        if self.muted:
            lines.append("muted (bypassed)")
        lines.append(f"status: {self.status}" + (f", last {self.ms:.1f} ms" if self.ms is not None else ""))
        if self.error:
            lines.append(self.error)
        lines.extend(f"note: {m}" for m in self.messages)
        self.setToolTip("\n".join(line for line in lines if line))

    # ------------------------------------------------------------------------------ painting
    def paint(self, p: QPainter, option: QStyleOptionGraphicsItem, widget: QWidget | None = None) -> None:
        p.setRenderHint(QPainter.RenderHint.Antialiasing)
        h = self.height()
        body = QRectF(0, 0, NODE_W, h)
        selected = self.isSelected()
        border = QColor("#f0c040") if selected else (QColor("#8fd3ff") if self.viewed else QColor("#151515"))
        p.setPen(QPen(border, 2.0 if selected or self.viewed else 1.0))
        p.setBrush(QColor("#3a3a3a") if not self.muted else QColor("#2a2a2a"))
        p.drawRoundedRect(body, 6, 6)
        # header
        header = QPainterPath()
        header.addRoundedRect(QRectF(0, 0, NODE_W, HEADER_H), 6, 6)
        p.fillPath(header, QColor("#505a66") if not self.muted else QColor("#444444"))
        p.setPen(QColor("#f0f0f0") if not self.muted else QColor("#999999"))
        title_font, type_font = header_fonts()
        is_output = self.node_scene.doc.graph.output in (self.node_id,) or str(
            self.node_scene.doc.graph.output or "").startswith(self.node_id + ".")
        title, type_text = elided_header(self.node_id + ("  \u25c9" if is_output else ""), self.cls.type_name)
        p.setFont(title_font)
        p.drawText(QRectF(8, 0, NODE_W - 16, HEADER_H), Qt.AlignmentFlag.AlignVCenter, title)
        p.setFont(type_font)
        p.setPen(QColor("#b8c4d0"))
        p.drawText(QRectF(8, 0, NODE_W - 14, HEADER_H), Qt.AlignmentFlag.AlignVCenter | Qt.AlignmentFlag.AlignRight,
                   type_text)
        # port labels
        p.setPen(QColor("#d0d0d0"))
        for item in self.inputs:
            p.drawText(QRectF(10, item.pos().y() - ROW_H / 2, NODE_W / 2, ROW_H), Qt.AlignmentFlag.AlignVCenter,
                       item.port.name)
        for item in self.outputs:
            p.drawText(QRectF(NODE_W / 2 - 10, item.pos().y() - ROW_H / 2, NODE_W / 2, ROW_H),
                       Qt.AlignmentFlag.AlignVCenter | Qt.AlignmentFlag.AlignRight, item.port.name)
        y = HEADER_H + ROW_H * self.rows
        if self.thumb is not None:
            tw, th = self.thumb.width(), self.thumb.height()
            scale = min((NODE_W - 12) / tw, THUMB_H / th)
            rect = QRectF((NODE_W - tw * scale) / 2, y + 2, tw * scale, th * scale)
            p.drawPixmap(rect, self.thumb, QRectF(0, 0, tw, th))
            y += THUMB_H + THUMB_PAD
        # footer: status light, status and time
        color = QColor(STATUS_COLORS.get(self.status, "#777777"))
        p.setPen(Qt.PenStyle.NoPen)
        p.setBrush(color)
        p.drawEllipse(QPointF(10, y + FOOTER_H / 2), 4, 4)
        if self.progress is not None:  # per-node progress while it runs
            p.setBrush(QColor("#2a4a60"))
            p.drawRoundedRect(QRectF(18, y + 4, NODE_W - 26, FOOTER_H - 8), 3, 3)
            p.setBrush(QColor("#8fd3ff"))
            p.drawRoundedRect(QRectF(18, y + 4, (NODE_W - 26) * self.progress, FOOTER_H - 8), 3, 3)
            return
        neutral = self.status in ("unconnected", "pending")
        p.setPen(QColor("#ff8a80") if self.status == "error" else QColor("#9a9a9a") if neutral else QColor("#e0e0e0"))
        text = ("muted · " if self.muted else "") + ("needs input" if self.status == "unconnected" else self.status)
        if self.ms is not None:
            text += f" · {self.ms:.1f} ms"
        p.drawText(QRectF(18, y, NODE_W - 22, FOOTER_H), Qt.AlignmentFlag.AlignVCenter, text)

    # ------------------------------------------------------------------------------ events
    def itemChange(self, change: QGraphicsItem.GraphicsItemChange, value: Any) -> Any:
        if change == QGraphicsItem.GraphicsItemChange.ItemPositionHasChanged:
            self.node_scene.update_edges_of(self.node_id)
        return super().itemChange(change, value)

    def mouseDoubleClickEvent(self, event: QGraphicsSceneMouseEvent) -> None:
        self.node_scene.viewRequested.emit(self.node_id)
        event.accept()


class EdgeItem(QGraphicsPathItem):
    """A connection drawn as a horizontal S-curve, coloured by its type."""

    def __init__(self, scene: NodeScene, edge: Edge) -> None:
        super().__init__()
        self.edge = edge
        self.node_scene = scene
        self.insert_hint = False
        self.setZValue(-1)
        self.setFlag(QGraphicsItem.GraphicsItemFlag.ItemIsSelectable)
        out = scene.nodes[edge.src].port(edge.src_port, True)
        self.color = QColor(out.color) if out is not None else QColor("#a0a0a0")
        self.setToolTip(str(edge))
        self.update_path()

    def update_path(self) -> None:
        a = self.node_scene.port_pos(self.edge.src, self.edge.src_port, True)
        b = self.node_scene.port_pos(self.edge.dst, self.edge.dst_port, False)
        obstacles = self.node_scene.node_rects(exclude=(self.edge.src, self.edge.dst))
        self.segments = route((a.x(), a.y()), (b.x(), b.y()), obstacles)
        self.setPath(segments_path(self.segments))

    def paint(self, p: QPainter, option: QStyleOptionGraphicsItem, widget: QWidget | None = None) -> None:
        p.setRenderHint(QPainter.RenderHint.Antialiasing)
        hot = self.isSelected() or self.insert_hint  # insert_hint: a node dropped here goes into this wire
        pen = QPen(QColor("#ffffff") if self.insert_hint else QColor("#f0c040") if self.isSelected() else self.color,
                   3.5 if hot else 2.0)
        p.setPen(pen)
        p.setBrush(Qt.BrushStyle.NoBrush)
        p.drawPath(self.path())

    def shape(self) -> QPainterPath:
        from PySide6.QtGui import QPainterPathStroker

        stroker = QPainterPathStroker()
        stroker.setWidth(10)
        return stroker.createStroke(self.path())


def curve(a: QPointF, b: QPointF) -> QPainterPath:
    path = QPainterPath(a)
    dx = max(40.0, abs(b.x() - a.x()) * 0.5)
    path.cubicTo(QPointF(a.x() + dx, a.y()), QPointF(b.x() - dx, b.y()), b)
    return path


def segments_path(segments: list[Segment]) -> QPainterPath:
    """The routed wire (layout.route) as a painter path."""
    path = QPainterPath(QPointF(*segments[0].p0))
    for s in segments:
        path.cubicTo(QPointF(*s.c1), QPointF(*s.c2), QPointF(*s.p1))
    return path

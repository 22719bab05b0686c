"""The node editor's QGraphicsView: wheel zoom under the cursor, middle-mouse pan, box select,
framing (F), Tab search-to-add and file drops."""

from __future__ import annotations

from typing import Any

from PySide6.QtCore import QPoint, QPointF, QRectF, Qt, Signal
from PySide6.QtGui import QColor, QKeyEvent, QMouseEvent, QPainter, QPen, QWheelEvent
from PySide6.QtWidgets import QFrame, QGraphicsView, QLineEdit, QListWidget, QListWidgetItem, QVBoxLayout, QWidget

from .model import search_types
from .scene import NodeScene

ZOOM_MIN, ZOOM_MAX = 0.1, 4.0
READABLE_ZOOM = 0.8  # node text (7.5 pt, 10 px at 1:1) stays >= 8 px on screen
MINIMAP_W, MINIMAP_H = 220, 140


class MiniMap(QGraphicsView):
    """The whole graph in the node editor's corner with the visible area outlined; click or drag to
    move there. Shown whenever the graph does not fit at a readable zoom."""

    def __init__(self, main: NodeView) -> None:
        super().__init__(main.node_scene, main)
        self.main = main
        self.setInteractive(False)
        self.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self.setVerticalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self.setRenderHints(QPainter.RenderHint.Antialiasing)
        self.setFixedSize(MINIMAP_W, MINIMAP_H)
        self.setFrameShape(QFrame.Shape.Box)
        self.setStyleSheet("background: #1c1c1c; border: 1px solid #606060;")
        self.setFocusPolicy(Qt.FocusPolicy.NoFocus)
        self.setToolTip("minimap: click or drag to move the view")
        self.hide()

    def refit(self) -> None:
        rect = self.main.graph_rect()
        if rect.isNull():
            return
        self.resetTransform()
        self.fitInView(rect.adjusted(-20, -20, 20, 20), Qt.AspectRatioMode.KeepAspectRatio)
        self.viewport().update()

    def visible_rect(self) -> QRectF:
        return self.main.mapToScene(self.main.viewport().rect()).boundingRect()

    def drawForeground(self, painter: QPainter, rect: QRectF) -> None:
        painter.setPen(QPen(QColor("#f0c040"), 0))
        painter.setBrush(QColor(240, 192, 64, 40))
        painter.drawRect(self.visible_rect())

    def mousePressEvent(self, event: QMouseEvent) -> None:
        self.main.centerOn(self.mapToScene(event.position().toPoint()))
        event.accept()

    def mouseMoveEvent(self, event: QMouseEvent) -> None:
        if event.buttons() & Qt.MouseButton.LeftButton:
            self.main.centerOn(self.mapToScene(event.position().toPoint()))
        event.accept()

    def wheelEvent(self, event: QWheelEvent) -> None:
        event.ignore()


class TabSearch(QFrame):
    """A popup: type to filter node types, Enter adds the highlighted one where Tab was pressed."""

    chosen = Signal(str, QPointF)

    def __init__(self, parent: QWidget) -> None:
        super().__init__(parent)
        self.setFrameShape(QFrame.Shape.StyledPanel)
        self.setAutoFillBackground(True)
        self.edit = QLineEdit(self)
        self.edit.setPlaceholderText("add node…")
        self.list = QListWidget(self)
        lay = QVBoxLayout(self)
        lay.setContentsMargins(3, 3, 3, 3)
        lay.addWidget(self.edit)
        lay.addWidget(self.list)
        self.resize(240, 260)
        self.scene_pos = QPointF()
        self.edit.textChanged.connect(self.refill)
        self.edit.returnPressed.connect(self.accept)
        self.list.itemActivated.connect(lambda _item: self.accept())
        self.edit.installEventFilter(self)
        self.hide()

    def open_at(self, widget_pos: QPoint, scene_pos: QPointF) -> None:
        self.scene_pos = scene_pos
        self.move(widget_pos)
        self.edit.clear()
        self.refill("")
        self.show()
        self.raise_()
        self.edit.setFocus()

    def refill(self, text: str) -> None:
        """Matches grouped under their category headings (in rank order of each group's best match);
        no match says so instead of an empty list."""
        self.list.clear()
        catalogue = self.parent().scene().doc.graph.registry  # the document's node catalogue
        cat = catalogue.catalogue()
        names = search_types(text, catalogue)
        groups: dict[str, list[str]] = {}
        for name in names:
            groups.setdefault(cat[name].category, []).append(name)
        for category, members in groups.items():
            head = QListWidgetItem(category.upper())
            head.setFlags(Qt.ItemFlag.NoItemFlags)
            f = head.font()
            f.setBold(True)
            head.setFont(f)
            head.setForeground(QColor("#9ab"))
            self.list.addItem(head)
            for name in members:
                item = QListWidgetItem("   " + name)
                item.setData(Qt.ItemDataRole.UserRole, name)
                item.setToolTip(f"[{cat[name].category}] {cat[name].doc}")
                self.list.addItem(item)
        if not names:
            hint = QListWidgetItem(f"no node type matches “{text.strip()}”")
            hint.setFlags(Qt.ItemFlag.NoItemFlags)
            self.list.addItem(hint)
        self._step(0, 1)

    def _step(self, row: int, direction: int) -> None:
        """Select the type at `row`, or the next one in `direction` (headings are skipped)."""
        while 0 <= row < self.list.count():
            if self.list.item(row).data(Qt.ItemDataRole.UserRole):
                self.list.setCurrentRow(row)
                return
            row += direction

    def choices(self) -> list[str]:
        return [self.list.item(i).data(Qt.ItemDataRole.UserRole) for i in range(self.list.count())
                if self.list.item(i).data(Qt.ItemDataRole.UserRole)]

    def accept(self) -> None:
        item = self.list.currentItem()
        name = item.data(Qt.ItemDataRole.UserRole) if item is not None else None
        self.hide()
        if name:
            self.chosen.emit(name, self.scene_pos)
        if self.parentWidget() is not None:
            self.parentWidget().setFocus()

    def eventFilter(self, obj: Any, event: Any) -> bool:
        if obj is self.edit and event.type() == event.Type.KeyPress:
            key = event.key()
            if key == Qt.Key.Key_Escape:
                self.hide()
                self.parentWidget().setFocus()
                return True
            if key in (Qt.Key.Key_Down, Qt.Key.Key_Up):
                step = 1 if key == Qt.Key.Key_Down else -1
                self._step(self.list.currentRow() + step, step)
                return True
        return super().eventFilter(obj, event)


class NodeView(QGraphicsView):
    filesDropped = Signal(list, QPointF)
    addRequested = Signal(str, QPointF)

    def __init__(self, scene: NodeScene, parent: QWidget | None = None) -> None:
        super().__init__(scene, parent)
        self.node_scene = scene
        self.setRenderHints(QPainter.RenderHint.Antialiasing | QPainter.RenderHint.TextAntialiasing)
        self.setDragMode(QGraphicsView.DragMode.RubberBandDrag)
        self.setTransformationAnchor(QGraphicsView.ViewportAnchor.AnchorUnderMouse)
        self.setViewportUpdateMode(QGraphicsView.ViewportUpdateMode.SmartViewportUpdate)
        self.setSceneRect(QRectF(-50000, -50000, 100000, 100000))
        self.setAcceptDrops(True)
        self.setFocusPolicy(Qt.FocusPolicy.StrongFocus)
        self._pan_from: QPoint | None = None
        self.search = TabSearch(self)
        self.search.chosen.connect(self.addRequested)
        self.minimap = MiniMap(self)
        scene.changed.connect(lambda _r: self.update_minimap())
        self.horizontalScrollBar().valueChanged.connect(lambda _v: self.update_minimap())
        self.verticalScrollBar().valueChanged.connect(lambda _v: self.update_minimap())

    def graph_rect(self) -> QRectF:
        rect = QRectF()
        for item in self.node_scene.nodes.values():
            rect = rect.united(item.sceneBoundingRect())
        return rect

    def set_minimap_enabled(self, on: bool) -> None:
        self.minimap_enabled = on
        self.update_minimap()

    def update_minimap(self) -> None:
        """Show the minimap while part of the graph lies outside the view."""
        if not getattr(self, "minimap_enabled", True):
            self.minimap.hide()
            return
        rect = self.graph_rect()
        visible = self.mapToScene(self.viewport().rect()).boundingRect()
        need = not rect.isNull() and not visible.contains(rect)
        if need:
            self.minimap.move(self.viewport().width() - MINIMAP_W - 8, self.viewport().height() - MINIMAP_H - 8)
            self.minimap.refit()
            self.minimap.show()
            self.minimap.raise_()
        elif self.minimap.isVisible():
            self.minimap.hide()

    def resizeEvent(self, event: Any) -> None:
        super().resizeEvent(event)
        self.update_minimap()

    # ------------------------------------------------------------------------------ zoom / pan / frame
    def zoom(self) -> float:
        return self.transform().m11()

    def wheelEvent(self, event: QWheelEvent) -> None:
        factor = 1.0015 ** event.angleDelta().y()
        target = max(ZOOM_MIN, min(ZOOM_MAX, self.zoom() * factor))
        factor = target / self.zoom()
        self.scale(factor, factor)
        self.update_minimap()
        event.accept()

    def mousePressEvent(self, event: QMouseEvent) -> None:
        if event.button() == Qt.MouseButton.MiddleButton:
            self._pan_from = event.position().toPoint()
            self.setCursor(Qt.CursorShape.ClosedHandCursor)
            event.accept()
            return
        super().mousePressEvent(event)

    def mouseMoveEvent(self, event: QMouseEvent) -> None:
        if self._pan_from is not None:
            pos = event.position().toPoint()
            d = pos - self._pan_from
            self._pan_from = pos
            self.horizontalScrollBar().setValue(self.horizontalScrollBar().value() - d.x())
            self.verticalScrollBar().setValue(self.verticalScrollBar().value() - d.y())
            event.accept()
            return
        super().mouseMoveEvent(event)

    def mouseReleaseEvent(self, event: QMouseEvent) -> None:
        if event.button() == Qt.MouseButton.MiddleButton and self._pan_from is not None:
            self._pan_from = None
            self.unsetCursor()
            event.accept()
            return
        super().mouseReleaseEvent(event)

    def frame(self, selected_only: bool = True) -> None:
        """Fit the selected nodes (or all when nothing is selected) in the view, but never below a
        readable zoom: a graph too big for that is centred on its output (or selection) and the
        minimap shows the rest."""
        items = [i for i in self.node_scene.nodes.values() if i.isSelected()] if selected_only else []
        items = items or list(self.node_scene.nodes.values())
        if not items:
            return
        rect = items[0].sceneBoundingRect()
        for i in items[1:]:
            rect = rect.united(i.sceneBoundingRect())
        rect.adjust(-40, -40, 40, 40)
        self.resetTransform()
        self.fitInView(rect, Qt.AspectRatioMode.KeepAspectRatio)
        if self.zoom() > 1.5:
            self.resetTransform()
            self.scale(1.5, 1.5)
            self.centerOn(rect.center())
        elif self.zoom() < READABLE_ZOOM:
            self.resetTransform()
            self.scale(READABLE_ZOOM, READABLE_ZOOM)
            self.centerOn(self._focus_point(items, rect))
        self.update_minimap()

    def _focus_point(self, items: list, rect: QRectF) -> QPointF:
        """Where a too-big framing centres: the viewed node, else the graph output, else the middle."""
        for item in items:
            if getattr(item, "viewed", False):
                return item.sceneBoundingRect().center()
        return rect.center()

    # ------------------------------------------------------------------------------ keys
    def focusNextPrevChild(self, next: bool) -> bool:
        return False  # Tab opens the search popup instead of moving focus

    def keyPressEvent(self, event: QKeyEvent) -> None:
        if event.key() == Qt.Key.Key_Tab and not event.modifiers():
            self.open_search()
            event.accept()
            return
        if event.key() == Qt.Key.Key_F and not event.modifiers():
            self.frame(True)
            event.accept()
            return
        super().keyPressEvent(event)

    def open_search(self) -> None:
        local = self.mapFromGlobal(self.cursor().pos())
        if not self.rect().contains(local):
            local = self.rect().center()
        pos = QPoint(min(local.x(), max(0, self.width() - self.search.width())),
                     min(local.y(), max(0, self.height() - self.search.height())))
        self.search.open_at(pos, self.mapToScene(local))

    # ------------------------------------------------------------------------------ drops
    def dragEnterEvent(self, event: Any) -> None:
        if event.mimeData().hasUrls():
            event.acceptProposedAction()
        else:
            super().dragEnterEvent(event)

    def dragMoveEvent(self, event: Any) -> None:
        if event.mimeData().hasUrls():
            event.acceptProposedAction()
        else:
            super().dragMoveEvent(event)

    def dropEvent(self, event: Any) -> None:
        if event.mimeData().hasUrls():
            paths = [u.toLocalFile() for u in event.mimeData().urls() if u.isLocalFile()]
            self.filesDropped.emit(paths, self.mapToScene(event.position().toPoint()))
            event.acceptProposedAction()
        else:
            super().dropEvent(event)

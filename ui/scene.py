"""The node graph drawn as QGraphicsItems (ui/items.py: nodes with typed coloured ports, status,
timing and a thumbnail; edges as curves); drag-to-connect with the refusal reason shown at the cursor.

The scene is a view of the Document: it never edits the graph itself, it pushes undo commands.
"""

from __future__ import annotations

from typing import Any

from PySide6.QtCore import QPointF, QTimer, Signal
from PySide6.QtGui import QColor
from PySide6.QtWidgets import (
    QGraphicsPathItem,
    QGraphicsScene,
    QGraphicsSimpleTextItem,
)

from nodeibl.graph import Edge

from .backdrop import BackdropItem, backdrops
from .document import Document
from .gestures import SceneGestures
from .items import (
    EdgeItem,
    NodeItem,
    PortItem,
)
from .layout import NODE_W
from .model import node_pos


class NodeScene(SceneGestures, QGraphicsScene):
    """Keeps items in step with the Document and turns mouse gestures into undo commands."""

    viewRequested = Signal(str)
    message = Signal(str)  # status-bar text (e.g. why a connection was refused)
    backdropEdited = Signal(str, dict, dict, str)  # id, changed fields, node moves, undo text
    backdropEditRequested = Signal(str)  # double-click: edit title and note

    def __init__(self, doc: Document, parent: Any = None) -> None:
        super().__init__(parent)
        self.doc = doc
        self.nodes: dict[str, NodeItem] = {}
        self.edges: dict[Edge, EdgeItem] = {}
        self.setBackgroundBrush(QColor("#262626"))
        self.setItemIndexMethod(QGraphicsScene.ItemIndexMethod.NoIndex)
        self._drag_port: PortItem | None = None
        self._detached: Edge | None = None
        self._drag_path: QGraphicsPathItem | None = None
        self._press_positions: dict[str, tuple[float, float]] = {}
        self._reroute_timer = QTimer(self)  # one full re-route per event-loop turn, not per moved node
        self._reroute_timer.setSingleShot(True)
        self._reroute_timer.timeout.connect(self.reroute_all)
        self._refusal = QGraphicsSimpleTextItem()
        self._refusal.setBrush(QColor("#ff6e6e"))
        self._refusal.setZValue(10)
        self._refusal.hide()
        self.addItem(self._refusal)
        self._refusal_timer = QTimer(self)
        self._refusal_timer.setSingleShot(True)
        self._refusal_timer.timeout.connect(self._refusal.hide)
        self.last_refusal: str | None = None
        doc.nodeAdded.connect(self._on_node_added)
        doc.nodeRemoved.connect(self._on_node_removed)
        doc.edgeAdded.connect(self._on_edge_added)
        doc.edgeRemoved.connect(self._on_edge_removed)
        doc.nodeMoved.connect(self._on_node_moved)
        doc.muteChanged.connect(self._on_node_changed)
        doc.outputChanged.connect(self._on_output_changed)
        doc.reset.connect(self.rebuild)
        self.backdrops: dict[str, BackdropItem] = {}
        doc.backdropsChanged.connect(self.rebuild_backdrops)
        self.rebuild()

    # ------------------------------------------------------------------------------ sync with the model
    def rebuild(self) -> None:
        for item in list(self.nodes.values()):
            self.removeItem(item)
        for item in list(self.edges.values()):
            self.removeItem(item)
        self.nodes.clear()
        self.edges.clear()
        for nid in self.doc.graph.nodes:
            self._on_node_added(nid)
        for e in self.doc.graph.edges:
            self._on_edge_added(e)
        self.rebuild_backdrops()

    def rebuild_backdrops(self) -> None:
        """Update backdrop items in place (one may be handling the mouse event that changed it)."""
        want = {b["id"]: b for b in backdrops(self.doc.graph)}
        for bid in [b for b in self.backdrops if b not in want]:
            self.removeItem(self.backdrops.pop(bid))
        for bid, data in want.items():
            item = self.backdrops.get(bid)
            if item is None:
                item = self.backdrops[bid] = BackdropItem(self, data)
                self.addItem(item)
            else:
                item.data_ = dict(data)
                item._apply_rect()

    def _on_node_added(self, nid: str) -> None:
        item = NodeItem(self, nid)
        self.nodes[nid] = item
        self.addItem(item)
        self._reroute_timer.start(0)

    def _on_node_removed(self, nid: str) -> None:
        item = self.nodes.pop(nid, None)
        if item is not None:
            self.removeItem(item)
        self._reroute_timer.start(0)

    def _on_edge_added(self, e: Edge) -> None:
        if e.src in self.nodes and e.dst in self.nodes:
            item = EdgeItem(self, e)
            self.edges[e] = item
            self.addItem(item)

    def _on_edge_removed(self, e: Edge) -> None:
        item = self.edges.pop(e, None)
        if item is not None:
            self.removeItem(item)

    def _on_node_moved(self, nid: str) -> None:
        item = self.nodes.get(nid)
        if item is not None:
            item.setPos(*node_pos(self.doc.graph, nid))

    def _on_node_changed(self, nid: str) -> None:
        item = self.nodes.get(nid)
        if item is not None:
            item._update_tooltip()
            item.update()

    def _on_output_changed(self) -> None:
        for item in self.nodes.values():
            item.update()

    def update_edges_of(self, nid: str) -> None:
        """Re-route after a node moved or resized: its own wires and any wire that may now pass it."""
        node = self.nodes.get(nid)
        zone = node.sceneBoundingRect().adjusted(-20, -20, 20, 20) if node is not None else None
        for e, item in self.edges.items():
            # its own wires; wires it now covers; wires routed around something (it may have moved away)
            if nid in (e.src, e.dst) or len(getattr(item, "segments", ())) > 1 or (
                    zone is not None and item.sceneBoundingRect().intersects(zone)):
                item.update_path()

    def reroute_all(self) -> None:
        for item in self.edges.values():
            item.update_path()

    def node_rects(self, exclude: tuple[str, ...] = ()) -> list[tuple[float, float, float, float]]:
        out = []
        dragged = self._press_positions if self.mouseGrabberItem() is not None else {}
        for nid, item in self.nodes.items():
            if nid not in exclude and nid not in dragged:  # wires do not dodge a node being dragged
                p = item.pos()
                out.append((p.x(), p.y(), p.x() + NODE_W, p.y() + item.height()))
        return out

    def port_pos(self, nid: str, port: str, output: bool) -> QPointF:
        node = self.nodes[nid]
        item = node.port(port, output)
        return item.scenePos() if item is not None else node.scenePos()

    # ------------------------------------------------------------------------------ status
    def apply_reports(self, reports: dict[str, Any]) -> None:
        for nid, rep in reports.items():
            item = self.nodes.get(nid)
            if item is not None:
                item.set_report(rep.status, rep.seconds, rep.error, rep.messages)

    def apply_progress(self, nid: str, fraction: float) -> None:
        item = self.nodes.get(nid)
        if item is not None:
            item.set_progress(fraction)

    def clear_progress(self) -> None:
        for item in self.nodes.values():
            if item.progress is not None or item.status == "running":
                item.progress = None
                item.status = "pending"
                item.update()

    def apply_thumbnails(self, thumbs: dict[str, Any]) -> None:
        for nid, rgb8 in thumbs.items():
            item = self.nodes.get(nid)
            if item is not None:
                item.set_thumbnail(rgb8)
                self.update_edges_of(nid)

    def set_viewed(self, nid: str | None) -> None:
        for k, item in self.nodes.items():
            if item.viewed != (k == nid):
                item.viewed = k == nid
                item.update()

    def selected_node_ids(self) -> list[str]:
        return [i.node_id for i in self.selectedItems() if isinstance(i, NodeItem)]

    def selected_edges(self) -> list[Edge]:
        return [i.edge for i in self.selectedItems() if isinstance(i, EdgeItem)]

    def select_nodes(self, ids: list[str]) -> None:
        self.clearSelection()
        for nid in ids:
            if nid in self.nodes:
                self.nodes[nid].setSelected(True)

"""The open graph and the signals views listen to. Every mutation goes through `nodeibl.graph.Graph`
methods here, and only undo commands call these methods, so undo/redo covers every edit."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

from PySide6.QtCore import QObject, Signal
from PySide6.QtGui import QUndoStack

from nodeibl.graph import Edge, Graph, Node


class Document(QObject):
    """A graph plus its undo stack. `changed` fires after edits that can change evaluation results;
    `layoutChanged` after moves (which never need re-evaluation)."""

    nodeAdded = Signal(str)
    nodeRemoved = Signal(str)
    edgeAdded = Signal(object)
    edgeRemoved = Signal(object)
    paramChanged = Signal(str, str)
    nodeMoved = Signal(str)
    muteChanged = Signal(str)
    outputChanged = Signal()
    backdropsChanged = Signal()
    reset = Signal()
    changed = Signal()

    def __init__(self, graph: Graph | None = None, parent: QObject | None = None) -> None:
        super().__init__(parent)
        self.graph = graph or Graph(Path.cwd())
        self.undo = QUndoStack(self)
        self._order: dict[str, int] = {}  # list position of removed nodes, for undo

    # ------------------------------------------------------------------------------ whole graph
    def replace(self, graph: Graph) -> None:
        """A new or loaded graph: the undo history belongs to the old one and is dropped."""
        self.graph = graph
        self.undo.clear()
        self.undo.setClean()
        self.reset.emit()
        self.changed.emit()

    @property
    def dirty(self) -> bool:
        return not self.undo.isClean()

    # ------------------------------------------------------------------------------ nodes
    def add_node(self, type_name: str, node_id: str | None, params: dict[str, Any] | None,
                 ui: dict[str, Any] | None, mute: bool = False) -> Node:
        node = self.graph.add_node(type_name, node_id, params, ui)
        node.mute = mute
        self.nodeAdded.emit(node.id)
        self.changed.emit()
        return node

    def remove_node(self, node_id: str) -> tuple[Node, list[tuple[int, Edge]], bool]:
        """Remove a node; returns what undo needs: the node, its edges with their list positions,
        and whether it was the graph's output."""
        node = copy.deepcopy(self.graph.node(node_id))
        self._order[node_id] = list(self.graph.nodes).index(node_id)
        indexed = [(i, e) for i, e in enumerate(self.graph.edges) if node_id in (e.src, e.dst)]
        was_output = self.graph.output
        self.graph.remove_node(node_id)
        for _i, e in indexed:
            self.edgeRemoved.emit(e)
        self.nodeRemoved.emit(node_id)
        if was_output != self.graph.output:
            self.outputChanged.emit()
        self.changed.emit()
        return node, indexed, was_output != self.graph.output

    def restore_node(self, node: Node, output: str | None = None) -> None:
        """Undo of a removal: the same id, params, ui state, mute flag and unknown keys."""
        restored = self.graph.add_node(node.type, node.id, node.params, node.ui)
        restored.mute, restored.extra = node.mute, copy.deepcopy(node.extra)
        index = self._order.pop(node.id, None)
        if index is not None and index < len(self.graph.nodes) - 1:  # back to its place: files stay diff-stable
            items = [(k, v) for k, v in self.graph.nodes.items() if k != node.id]
            items.insert(index, (node.id, restored))
            self.graph.nodes = dict(items)
        self.nodeAdded.emit(node.id)
        if output is not None:
            self.graph.output = output
            self.outputChanged.emit()
        self.changed.emit()

    # ------------------------------------------------------------------------------ edges
    def connect(self, src: str, src_port: str, dst: str, dst_port: str) -> tuple[Edge, list[tuple[int, Edge]]]:
        before = list(self.graph.edges)
        edge, replaced = self.graph.connect(src, src_port, dst, dst_port)
        indexed = [(before.index(e), e) for e in replaced]
        for e in replaced:
            self.edgeRemoved.emit(e)
        self.edgeAdded.emit(edge)
        self.changed.emit()
        return edge, indexed

    def disconnect(self, edge: Edge) -> int:
        index = self.graph.edges.index(edge)
        self.graph.disconnect(edge)
        self.edgeRemoved.emit(edge)
        self.changed.emit()
        return index

    def restore_edges(self, indexed: list[tuple[int, Edge]]) -> None:
        """Put edges back at their old list positions (input order matters for multi inputs).

        Only undo calls this, with edges that were valid in exactly the state being restored."""
        for i, e in sorted(indexed, key=lambda t: t[0]):
            self.graph.edges.insert(min(i, len(self.graph.edges)), e)
            self.edgeAdded.emit(e)
        if indexed:
            self.changed.emit()

    # ------------------------------------------------------------------------------ params, ui
    def set_param(self, node_id: str, name: str, value: Any) -> None:
        """Set an explicit value; `value is None` resets the param to its default."""
        if value is None:
            self.graph.reset_param(node_id, name)
        else:
            self.graph.set_param(node_id, name, value)
        self.paramChanged.emit(node_id, name)
        self.changed.emit()

    def move(self, node_id: str, pos: tuple[float, float]) -> None:
        self.graph.node(node_id).ui["pos"] = [round(float(pos[0]), 2), round(float(pos[1]), 2)]
        self.nodeMoved.emit(node_id)

    def set_mute(self, node_id: str, mute: bool) -> None:
        self.graph.node(node_id).mute = mute
        self.muteChanged.emit(node_id)
        self.changed.emit()

    def set_output(self, ref: str | None) -> None:
        self.graph.output = ref
        self.outputChanged.emit()
        self.changed.emit()

    def set_backdrops(self, items: list[dict]) -> None:
        """Backdrops are editor-only (graph "ui"): no re-evaluation."""
        from .backdrop import set_backdrops

        set_backdrops(self.graph, items)
        self.backdropsChanged.emit()

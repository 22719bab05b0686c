"""Mouse gestures of the node editor, mixed into NodeScene: drag from a socket to connect (refusals
say why at the cursor), pull a wire off a connected input to reconnect or drop it, drop a node onto a
wire to insert it, and node moves as one undo step. Every result is an undo command."""

from __future__ import annotations

from PySide6.QtCore import QPointF, QRectF, Qt
from PySide6.QtGui import QColor, QPen
from PySide6.QtWidgets import QGraphicsPathItem, QGraphicsSceneMouseEvent

from nodeibl.graph import Edge

from . import commands
from .items import EdgeItem, PortItem, curve


class SceneGestures:
    """Expects NodeScene's doc, nodes, edges, message signal and refusal label."""

    # ------------------------------------------------------------------------------ connecting
    def connection_reason(self, a: PortItem, b: PortItem) -> tuple[str | None, tuple[str, str, str, str] | None]:
        """(why refused or None, the edge as src, src_port, dst, dst_port) for a drag from a to b."""
        if a.is_output == b.is_output:
            kind = "outputs" if a.is_output else "inputs"
            return f"cannot connect two {kind} ({a.ref[0]}.{a.ref[1]}, {b.ref[0]}.{b.ref[1]})", None
        src, dst = (a, b) if a.is_output else (b, a)
        edge = (*src.ref, *dst.ref)
        return self.doc.graph.can_connect(*edge), edge

    def try_connect(self, a: PortItem, b: PortItem) -> bool:
        why, edge = self.connection_reason(a, b)
        if why or edge is None:
            self.show_refusal(why or "refused", b.scenePos())
            return False
        self.doc.undo.push(commands.Connect(self.doc, *edge))
        self.message.emit(f"connected {edge[0]}.{edge[1]} -> {edge[2]}.{edge[3]}")
        return True

    def show_refusal(self, why: str, at: QPointF) -> None:
        self.last_refusal = why
        self._refusal.setText(why)
        self._refusal.setPos(at + QPointF(12, -24))
        self._refusal.show()
        self._refusal_timer.start(3000)
        self.message.emit(why)

    def _port_at(self, pos: QPointF) -> PortItem | None:
        for item in self.items(pos):
            if isinstance(item, PortItem):
                return item
        # a little slack around the socket
        for item in self.items(QRectF(pos.x() - 6, pos.y() - 6, 12, 12)):
            if isinstance(item, PortItem):
                return item
        return None

    def _start_wire(self, port: PortItem, detached: Edge | None = None) -> None:
        self._drag_port = port
        self._detached = detached
        if detached is not None and detached in self.edges:
            self.edges[detached].hide()  # pulled off its input: it follows the mouse now
        self._drag_path = QGraphicsPathItem()
        self._drag_path.setPen(QPen(port.color, 2.0, Qt.PenStyle.DashLine))
        self._drag_path.setZValue(5)
        self.addItem(self._drag_path)

    def mousePressEvent(self, event: QGraphicsSceneMouseEvent) -> None:  # noqa: N802 - Qt API
        if event.button() == Qt.MouseButton.LeftButton:
            port = self._port_at(event.scenePos())
            if port is not None:
                taken = [] if port.is_output else self.doc.graph.edges_into(port.node.node_id, port.port.name)
                if taken and not event.modifiers() & Qt.KeyboardModifier.ShiftModifier:
                    edge = taken[-1]  # pull the wire off this input (Shift: add another to a multi input)
                    src = self.nodes[edge.src].port(edge.src_port, True)
                    if src is not None:
                        self._start_wire(src, edge)
                        event.accept()
                        return
                self._start_wire(port)
                event.accept()
                return
        super().mousePressEvent(event)
        self._press_positions = {nid: (item.pos().x(), item.pos().y()) for nid, item in self.nodes.items()
                                 if item.isSelected()}

    def mouseMoveEvent(self, event: QGraphicsSceneMouseEvent) -> None:  # noqa: N802 - Qt API
        if self._drag_port is not None and self._drag_path is not None:
            a, b = self._drag_port.scenePos(), event.scenePos()
            self._drag_path.setPath(curve(a, b) if self._drag_port.is_output else curve(b, a))
            target = self._port_at(b)
            if target is not None and target is not self._drag_port:
                why, _edge = self.connection_reason(self._drag_port, target)
                d = self._detached
                if d is not None and _edge == (d.src, d.src_port, d.dst, d.dst_port):
                    why = None  # back where it was
                color = QColor("#ff5050") if why else QColor("#60ff60")
                self._drag_path.setPen(QPen(color, 2.0, Qt.PenStyle.DashLine))
                if why:
                    self.show_refusal(why, b)
                else:
                    self._refusal.hide()
            else:
                self._drag_path.setPen(QPen(self._drag_port.color, 2.0, Qt.PenStyle.DashLine))
            event.accept()
            return
        super().mouseMoveEvent(event)
        self._highlight_insert(self.insert_target())

    def mouseReleaseEvent(self, event: QGraphicsSceneMouseEvent) -> None:  # noqa: N802 - Qt API
        if self._drag_port is not None:
            start, self._drag_port = self._drag_port, None
            detached, self._detached = self._detached, None
            if self._drag_path is not None:
                self.removeItem(self._drag_path)
                self._drag_path = None
            target = self._port_at(event.scenePos())
            if detached is not None:
                self.finish_pull(detached, target)
            elif target is not None and target is not start:
                self.try_connect(start, target)
            event.accept()
            return
        insert = self.insert_target()
        self._highlight_insert(None)
        super().mouseReleaseEvent(event)
        moves = {}
        for nid, old in self._press_positions.items():
            item = self.nodes.get(nid)
            if item is not None and (item.pos().x(), item.pos().y()) != old:
                moves[nid] = (old, (item.pos().x(), item.pos().y()))
        self._press_positions = {}
        for nid in moves:  # dropped: wires route around it again
            self.update_edges_of(nid)
        if insert is not None and moves:
            nid, edge = insert
            self.insert_on_edge(nid, edge, moves)
        elif moves:
            self.doc.undo.push(commands.MoveNodes(self.doc, moves))

    # ------------------------------------------------------------------------------ pull a wire off an input
    def finish_pull(self, edge: Edge, target: PortItem | None) -> bool:
        """A wire pulled off its input: dropped on another input it reconnects there (one undo step),
        dropped on nothing it is removed, dropped back where it was nothing changes."""
        item = self.edges.get(edge)
        if target is not None and not target.is_output and target.ref == (edge.dst, edge.dst_port):
            if item is not None:
                item.show()
            return False
        if target is None or target.is_output:
            text = f"Disconnect {edge.dst}.{edge.dst_port}"
            self.doc.undo.push(commands.DeleteItems(self.doc, [], [edge], text=text))
            self.message.emit(f"disconnected {edge}")
            return True
        src = self.nodes[edge.src].port(edge.src_port, True)
        self.doc.undo.beginMacro(f"Reconnect {edge.src}.{edge.src_port} → {target.ref[0]}.{target.ref[1]}")
        try:
            self.doc.undo.push(commands.DeleteItems(self.doc, [], [edge]))
            ok = src is not None and self.try_connect(src, target)
        finally:
            self.doc.undo.endMacro()
        if not ok:  # refused: put it back as it was
            self.doc.undo.undo()
        return ok

    # ------------------------------------------------------------------------------ drop a node onto a wire
    def insert_target(self) -> tuple[str, Edge] | None:
        """While one unconnected node is dragged over a wire it can sit in: (node id, that wire)."""
        moving = [nid for nid in self._press_positions if nid in self.nodes]
        if len(moving) != 1 or not self.mouseGrabberItem():
            return None
        nid = moving[0]
        if any(nid in (e.src, e.dst) for e in self.doc.graph.edges):
            return None
        node = self.nodes[nid]
        for item in self.items(node.sceneBoundingRect()):
            if isinstance(item, EdgeItem) and item.isVisible() and item.collidesWithItem(node):
                if self.insert_ports(nid, item.edge) is not None:
                    return nid, item.edge
        return None

    def insert_ports(self, nid: str, edge: Edge) -> tuple[str, str] | None:
        """(input, output) of `nid` that can take the wire's place, or None."""
        cls = self.doc.graph.nodes[nid].cls
        src_type = self.doc.graph.nodes[edge.src].cls.output(edge.src_port).type
        dst_type = self.doc.graph.nodes[edge.dst].cls.input(edge.dst_port).type
        ins = [p for p in cls.inputs if p.type in (src_type, "any")]
        outs = [p for p in cls.outputs if p.type in (dst_type, "any") or dst_type == "any"]
        return (ins[0].name, outs[0].name) if ins and outs else None

    def _highlight_insert(self, target: tuple[str, Edge] | None) -> None:
        edge = target[1] if target else None
        for e, item in self.edges.items():
            want = e == edge
            if getattr(item, "insert_hint", False) != want:
                item.insert_hint = want
                item.update()

    def insert_on_edge(self, nid: str, edge: Edge, moves: dict) -> bool:
        """Put node `nid` into wire src -> dst: src -> nid -> dst, with its move, as one undo step."""
        ports = self.insert_ports(nid, edge)
        if ports is None:
            return False
        self.doc.undo.beginMacro(f"Insert {nid}")
        try:
            self.doc.undo.push(commands.MoveNodes(self.doc, moves))
            self.doc.undo.push(commands.DeleteItems(self.doc, [], [edge]))
            self.doc.undo.push(commands.Connect(self.doc, edge.src, edge.src_port, nid, ports[0]))
            self.doc.undo.push(commands.Connect(self.doc, nid, ports[1], edge.dst, edge.dst_port))
        finally:
            self.doc.undo.endMacro()
        self.message.emit(f"inserted {nid} into {edge}")
        return True

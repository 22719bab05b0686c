"""Undo commands: the only code that edits the document. Each one records exactly what its undo needs."""

from __future__ import annotations

import copy
from typing import Any

from PySide6.QtGui import QUndoCommand

from nodeibl.errors import GraphError, Problem
from nodeibl.graph import Edge, Node
from nodeibl.registry import Registry, coerce_params

from .document import Document

_SET_PARAMS_ID = 1001


def _count(verb: str, n: int, noun: str) -> str:
    """'Delete 1 node', 'Move 3 nodes': the undo step's name in the Edit menu and the history."""
    return f"{verb} {n} {noun}{'' if n == 1 else 's'}"


def _validate(catalogue: Registry, type_name: str, node_id: str, params: dict[str, Any]) -> None:
    """Refuse a command whose params the loader would refuse (the engine's one coercion routine)."""
    cls = catalogue.get(type_name)
    if cls is None:
        raise GraphError(Problem(f"node '{node_id}'", f"unknown node type '{type_name}'"))
    _, problems = coerce_params(cls, params, f"node '{node_id}' ({type_name})")
    if problems:
        raise GraphError(problems[0])


class AddNode(QUndoCommand):
    def __init__(self, doc: Document, type_name: str, node_id: str | None = None,
                 params: dict[str, Any] | None = None, pos: tuple[float, float] = (0.0, 0.0)) -> None:
        super().__init__(f"Add {type_name}")
        self.doc, self.type_name, self.params = doc, type_name, dict(params or {})
        self.node_id = node_id or doc.graph.unique_id(type_name.lower())
        self.pos = [float(pos[0]), float(pos[1])]
        _validate(doc.graph.registry, type_name, self.node_id, self.params)  # a bad command never lands on the stack

    def redo(self) -> None:
        self.doc.add_node(self.type_name, self.node_id, self.params, {"pos": list(self.pos)})

    def undo(self) -> None:
        self.doc.remove_node(self.node_id)


class DeleteItems(QUndoCommand):
    """Delete nodes (with their edges) and individually selected edges."""

    def __init__(self, doc: Document, node_ids: list[str], edges: list[Edge] = (), text: str | None = None) -> None:
        super().__init__(text or (_count("Delete", len(node_ids), "node") if node_ids
                                  else _count("Delete", len(edges), "wire")))
        self.doc = doc
        self.node_ids = [n for n in node_ids if n in doc.graph.nodes]
        self.edges = [e for e in edges if e.src not in node_ids and e.dst not in node_ids]
        self._nodes: list[Node] = []
        self._edges: list[tuple[int, Edge]] = []
        self._output: str | None = None

    def redo(self) -> None:
        g = self.doc.graph
        self._output = g.output
        self._edges = [(i, e) for i, e in enumerate(g.edges)
                       if e in self.edges or e.src in self.node_ids or e.dst in self.node_ids]
        for e in self.edges:
            if e in g.edges:
                self.doc.disconnect(e)
        self._nodes = []
        for nid in self.node_ids:
            node, _edges, _was_out = self.doc.remove_node(nid)
            self._nodes.append(node)

    def undo(self) -> None:
        for node in self._nodes:
            self.doc.restore_node(node)
        self.doc.restore_edges(self._edges)
        if self.doc.graph.output != self._output:
            self.doc.set_output(self._output)


class Connect(QUndoCommand):
    def __init__(self, doc: Document, src: str, src_port: str, dst: str, dst_port: str) -> None:
        super().__init__(f"Connect {src}.{src_port} → {dst}.{dst_port}")
        self.doc, self.args = doc, (src, src_port, dst, dst_port)
        self._edge: Edge | None = None
        self._replaced: list[tuple[int, Edge]] = []

    def redo(self) -> None:
        self._edge, self._replaced = self.doc.connect(*self.args)

    def undo(self) -> None:
        if self._edge is not None:
            self.doc.disconnect(self._edge)
        self.doc.restore_edges(self._replaced)


class SetParams(QUndoCommand):
    """Set one or more params of a node. Commands with the same node and `merge_key` merge, so one
    slider drag (or one orbit drag) is one undo step. A value of None resets to the default."""

    def __init__(self, doc: Document, node_id: str, values: dict[str, Any], merge_key: Any = None,
                 text: str | None = None) -> None:
        super().__init__(text or f"Set {', '.join(values)}")
        self.doc, self.node_id, self.merge_key = doc, node_id, merge_key
        node = doc.graph.node(node_id)
        _validate(doc.graph.registry, node.type, node_id, {k: v for k, v in values.items() if v is not None})
        self.new = copy.deepcopy(values)
        self.old = {name: copy.deepcopy(node.params.get(name)) for name in values}

    def id(self) -> int:
        return _SET_PARAMS_ID

    def mergeWith(self, other: QUndoCommand) -> bool:
        if not isinstance(other, SetParams) or self.merge_key is None:
            return False
        if other.node_id != self.node_id or other.merge_key != self.merge_key:
            return False
        for name, value in other.new.items():
            self.old.setdefault(name, other.old[name])
            self.new[name] = value
        return True

    def redo(self) -> None:
        for name, value in self.new.items():
            self.doc.set_param(self.node_id, name, value)

    def undo(self) -> None:
        for name, value in self.old.items():
            self.doc.set_param(self.node_id, name, value)


class MoveNodes(QUndoCommand):
    def __init__(self, doc: Document, moves: dict[str, tuple[tuple[float, float], tuple[float, float]]],
                 text: str | None = None) -> None:
        text = text or _count("Move", len(moves), "node")
        super().__init__(text)
        self.doc, self.moves = doc, moves

    def redo(self) -> None:
        for nid, (_old, new) in self.moves.items():
            self.doc.move(nid, new)

    def undo(self) -> None:
        for nid, (old, _new) in self.moves.items():
            self.doc.move(nid, old)


class SetMute(QUndoCommand):
    def __init__(self, doc: Document, node_ids: list[str], mute: bool) -> None:
        super().__init__(_count("Mute" if mute else "Unmute", len(node_ids), "node"))
        self.doc, self.mute = doc, mute
        self.old = {n: doc.graph.node(n).mute for n in node_ids}

    def redo(self) -> None:
        for nid in self.old:
            self.doc.set_mute(nid, self.mute)

    def undo(self) -> None:
        for nid, old in self.old.items():
            self.doc.set_mute(nid, old)


class SetOutput(QUndoCommand):
    def __init__(self, doc: Document, ref: str | None) -> None:
        super().__init__(f"Set output {ref}" if ref else "Clear output")
        self.doc, self.new, self.old = doc, ref, doc.graph.output

    def redo(self) -> None:
        self.doc.set_output(self.new)

    def undo(self) -> None:
        self.doc.set_output(self.old)


class Paste(QUndoCommand):
    """Add remapped nodes and the edges among them (paste, duplicate, drops of several files)."""

    def __init__(self, doc: Document, nodes: list[dict], edges: list[tuple[str, str, str, str]],
                 text: str = "Paste") -> None:
        super().__init__(_count(text, len(nodes), "node"))
        self.doc, self.nodes = doc, nodes
        ids = {n["id"] for n in nodes}
        self.edges = [e for e in edges if e[0] in ids and e[2] in ids]

    @property
    def node_ids(self) -> list[str]:
        return [n["id"] for n in self.nodes]

    def redo(self) -> None:
        for n in self.nodes:
            self.doc.add_node(n["type"], n["id"], n.get("params"), n.get("ui"), n.get("mute", False))
        for e in self.edges:
            if self.doc.graph.can_connect(*e) is None:
                self.doc.connect(*e)

    def undo(self) -> None:
        for n in reversed(self.nodes):
            self.doc.remove_node(n["id"])


class SetBackdrops(QUndoCommand):
    """Replace the graph's backdrop list (add, edit, move, resize or delete backdrops)."""

    def __init__(self, doc: Document, items: list[dict], text: str) -> None:
        from .backdrop import backdrops

        super().__init__(text)
        self.doc, self.new = doc, copy.deepcopy(items)
        self.old = backdrops(doc.graph)

    def redo(self) -> None:
        self.doc.set_backdrops(self.new)

    def undo(self) -> None:
        self.doc.set_backdrops(self.old)

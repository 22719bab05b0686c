"""The log panel: errors and notes of the last evaluation, each naming its node; clicking an entry
selects that node in the editor."""

from __future__ import annotations

import time
from typing import Any

from PySide6.QtCore import Qt, Signal
from PySide6.QtGui import QColor
from PySide6.QtWidgets import QListWidget, QListWidgetItem, QWidget

from nodeibl.errors import Problem

NODE_ROLE = Qt.ItemDataRole.UserRole + 1


class LogPanel(QListWidget):
    nodeClicked = Signal(str)

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.setWordWrap(True)
        self.itemClicked.connect(self._clicked)
        self.itemActivated.connect(self._clicked)

    def entries(self) -> list[tuple[str | None, str]]:
        """(node id or None, text) of every entry, for tests and the status bar."""
        return [(self.item(i).data(NODE_ROLE), self.item(i).text()) for i in range(self.count())]

    def show_evaluation(self, reports: dict[str, Any], problems: list[Problem], graph_error: str | None,
                        waiting: dict[str, list[str]] | None = None) -> None:
        """Replace the entries with the current state: graph problems, node errors, node notes.
        `waiting`: nodes whose only trouble is an unconnected input, listed as neutral notes."""
        waiting = waiting or {}
        self.clear()
        stamp = time.strftime("%H:%M:%S")
        if graph_error:
            self._add(None, f"{stamp}  error: {graph_error}", "#ff8a80")
        for p in problems:
            nid = _node_of(p.where)
            self._add(nid, f"{stamp}  problem: {p}", "#ffcc80")
        for nid, rep in reports.items():
            if rep.status == "error" and nid in waiting:
                self._add(nid, f"{stamp}  '{nid}' needs input: connect {', '.join(waiting[nid])}", "#bdbdbd")
            elif rep.status == "error":
                self._add(nid, f"{stamp}  error in '{nid}': {rep.error}", "#ff8a80")
        for nid, rep in reports.items():
            if rep.status == "blocked":
                self._add(nid, f"{stamp}  '{nid}' {rep.error}", "#bdbdbd")
            for m in rep.messages:
                self._add(nid, f"{stamp}  note from '{nid}': {m}", "#e0e0e0")
        if self.count() == 0:
            self._add(None, f"{stamp}  ok: {len(reports)} node(s) evaluated, no errors", "#a5d6a7")

    def _add(self, node_id: str | None, text: str, color: str) -> None:
        item = QListWidgetItem(text)
        item.setData(NODE_ROLE, node_id)
        item.setForeground(QColor(color))
        if node_id:
            item.setToolTip(f"click to select node '{node_id}'")
        self.addItem(item)

    def _clicked(self, item: QListWidgetItem) -> None:
        nid = item.data(NODE_ROLE)
        if nid:
            self.nodeClicked.emit(nid)


def _node_of(where: str) -> str | None:
    """The node id in a Problem's `where` ("node 'x' (Type) param 'p'")."""
    if where.startswith("node '"):
        return where[6:].split("'", 1)[0]
    return None

"""The editor's explicit Write: evaluate the chosen Save node(s) with writing on.

Opening or evaluating a graph never writes (the editor's engine runs with `write_outputs=False`), so a
graph received from someone else cannot overwrite files just by being looked at. Writing happens
only here, on Node > Write (or the Write button on a Save node's panel), under the write policy: the
graph's own folder is allowed; a target outside it is listed in a question first, and only the folders
the user agrees to are allowed for that one write.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from PySide6.QtCore import QObject, Signal
from PySide6.QtGui import QKeySequence
from PySide6.QtWidgets import QMessageBox

from nodeibl.io.paths import is_under
from nodeibl.writers import save_paths

from .evaluator import Job
from .write_job import WriteResult, run_write  # noqa: F401  (re-exported for callers and tests)

SHORTCUT = "Ctrl+Shift+W"


def writable_nodes(graph: Any, ids: list[str]) -> list[str]:
    """The unmuted nodes among `ids` that write a file (an output path param, i.e. Save)."""
    out = []
    for nid in ids:
        node = graph.nodes.get(nid)
        if node is not None and not node.mute and any(s.kind == "path" and s.output for s in node.cls.params):
            out.append(nid)
    return out


def outside_targets(graph: Any, ids: list[str]) -> list[tuple[str, Path]]:
    """(node id, resolved target) of the chosen nodes' outputs that lie outside the graph's folder."""
    base = Path(graph.base_dir).resolve()
    return [(nid, t) for nid, _p, t in save_paths(graph) if nid in ids and not is_under(t, base)]


def ask(parent: Any, title: str, text: str) -> bool:
    """Yes/No question (default No); tests replace `QMessageBox.question`."""
    answer = QMessageBox.question(parent, title, text, QMessageBox.StandardButton.Yes | QMessageBox.StandardButton.No,
                                  QMessageBox.StandardButton.No)
    return answer == QMessageBox.StandardButton.Yes


class WriteAction(QObject):
    """Node > Write and the Save panel's Write button for one MainWindow."""

    finished = Signal(object)  # the WriteResult, after the window showed it

    def __init__(self, window: Any) -> None:
        super().__init__(window)
        self.window = window
        self.pending = 0  # writes sent, not yet reported
        menu = next(a.menu() for a in window.menuBar().actions() if a.text() == "&Node")
        menu.addSeparator()
        self.action = window._action(menu, "&Write selected Save node(s)", self.write_selected,
                                     QKeySequence(SHORTCUT))
        self.action.setToolTip("evaluate the selected Save nodes and write their files (the editor never "
                               "writes on open or evaluate)")
        window.params.writeRequested.connect(lambda nid: self.write([nid]))
        window.evaluator.written.connect(self._on_written)

    def write_selected(self) -> bool:
        return self.write(self.window.scene.selected_node_ids())

    def write(self, ids: list[str]) -> bool:
        """Ask about targets outside the graph's folder, then queue the write; False when nothing
        was sent (no Save node chosen, or the user said no)."""
        w = self.window
        graph = w.doc.graph
        nodes = writable_nodes(graph, ids)
        if not nodes:
            w.statusBar().showMessage("Write: select a Save node first", 5000)
            return False
        outside = outside_targets(graph, nodes)
        allowed: list[str] = []
        if outside:
            listing = "\n".join(f"  {nid}: {t}" for nid, t in outside)
            if not ask(w, "Write outside the graph's folder?",
                       f"These files are outside the graph's folder ({Path(graph.base_dir).resolve()}):\n"
                       f"{listing}\n\nWrite them?"):
                w.statusBar().showMessage("Write cancelled: nothing written", 5000)
                return False
            allowed = sorted({str(t.parent) for _nid, t in outside})
        self.pending += 1
        w.evaluator.request_write(Job(graph.copy(), None, write=tuple(nodes), allow_write=tuple(allowed)))
        w.statusBar().showMessage(f"writing {', '.join(nodes)}…")
        return True

    def _on_written(self, result: WriteResult) -> None:
        w = self.window
        self.pending = max(self.pending - 1, 0)
        live = {k: v for k, v in result.reports.items() if k in w.doc.graph.nodes}
        w.last_reports.update(live)
        w.scene.apply_reports(live)
        if w.params.node_id in live:
            w.params.show_report(live[w.params.node_id])
        if result.error:
            text = f"Write failed: {result.error}"
        else:
            parts = [f"wrote {', '.join(Path(p).name for p in result.written.values())}"] if result.written else []
            parts += [f"{nid}: {err}" for nid, err in result.errors.items()]
            text = " · ".join(parts) or "nothing written"
        w.statusBar().showMessage(text, 10000)
        self.finished.emit(result)

"""The editor's file handling, mixed into MainWindow: open, save, recent files, the unsaved-changes
prompt, autosave in the per-user app data folder and crash recovery."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from PySide6.QtCore import QStandardPaths
from PySide6.QtGui import QCloseEvent
from PySide6.QtWidgets import QFileDialog, QMessageBox

from nodeibl.errors import GraphError, NodeiblError
from nodeibl.graph import Graph

from . import model
from .logpanel import _node_of

GRAPH_FILTER = "nodeibl graph (*.json);;all files (*)"


def app_data_dir() -> Path:
    """Per-user folder for recent files and untitled autosaves (NODEIBL_APP_DIR overrides it)."""
    env = os.environ.get("NODEIBL_APP_DIR")
    if env:
        return Path(env)
    loc = QStandardPaths.writableLocation(QStandardPaths.StandardLocation.AppDataLocation)
    return Path(loc or Path.home() / ".nodeibl")


class FileActions:
    """File menu behaviour; expects MainWindow's doc, log, view, recent, recent_menu and status bar."""

    # ------------------------------------------------------------------------------ graph files
    def load_graph(self, graph: Graph, path: Path | None = None) -> None:
        if model.needs_layout(graph):
            for nid, pos in model.auto_layout(graph).items():
                graph.nodes[nid].ui["pos"] = [pos[0], pos[1]]
        graph.path = path or graph.path
        self.view_id = None
        self.doc.replace(graph)
        self._autosaved_index = -1
        self._on_output_changed()
        self.view.frame(False)
        self._update_title()

    def open_path(self, path: str | Path, offer_recovery: bool = True) -> bool:
        path = Path(path)
        recovery = model.recovery_for(path, app_data_dir()) if offer_recovery else None
        try:
            if recovery is not None and self._ask_recover(recovery):
                graph = model.load_autosave(recovery, self.doc.graph.registry)
                self.load_graph(graph, path.resolve())
                self.doc.undo.resetClean()  # recovered edits are not in the file: unsaved
            else:
                graph = Graph.load(path, registry=self.doc.graph.registry)
                self.load_graph(graph, path.resolve())
        except GraphError as exc:
            self._error("cannot open graph", str(exc))
            self.log.clear()
            for p in exc.problems:
                self.log._add(_node_of(p.where), f"open {path.name}: {p}", "#ff8a80")
            return False
        self._refresh_recent_menu(self.recent.add(path))
        self.statusBar().showMessage(f"opened {path}", 5000)
        return True

    def _ask_recover(self, recovery: Path) -> bool:
        if not self.interactive:
            return False
        answer = QMessageBox.question(
            self, "Recover unsaved changes?",
            f"An autosave from a session that did not close cleanly was found:\n{recovery}\n\nRecover it?",
            QMessageBox.StandardButton.Yes | QMessageBox.StandardButton.No)
        if answer == QMessageBox.StandardButton.No:
            recovery.unlink(missing_ok=True)
        return answer == QMessageBox.StandardButton.Yes

    def offer_untitled_recovery(self) -> None:
        rec = model.recovery_for(None, app_data_dir())
        if rec is not None and self._ask_recover(rec):
            try:
                self.load_graph(model.load_autosave(rec, self.doc.graph.registry))
                self.doc.undo.resetClean()
            except (GraphError, ValueError, OSError) as exc:
                self._error("cannot recover", str(exc))

    def new_graph(self) -> None:
        if not self.maybe_save():
            return
        self._drop_autosave()
        self.load_graph(Graph(Path.cwd(), self.doc.graph.registry))

    def open_dialog(self) -> None:
        if not self.maybe_save():
            return
        start = str(self.doc.graph.path.parent) if self.doc.graph.path else str(Path.cwd())
        path, _ = QFileDialog.getOpenFileName(self, "Open graph", start, GRAPH_FILTER)
        if path:
            self._drop_autosave()
            self.open_path(path)

    def save(self) -> bool:
        if self.doc.graph.path is None:
            return self.save_as()
        return self.save_to(self.doc.graph.path)

    def save_as(self) -> bool:
        start = str(self.doc.graph.path or Path.cwd() / "untitled.json")
        path, _ = QFileDialog.getSaveFileName(self, "Save graph as", start, GRAPH_FILTER)
        if not path:
            return False
        if not path.endswith(".json"):
            path += ".json"
        return self.save_to(Path(path))

    def save_to(self, path: Path) -> bool:
        old_auto = model.autosave_path(self.doc.graph.path, app_data_dir())
        try:
            self.doc.graph.save(path)
        except (OSError, NodeiblError) as exc:
            self._error("cannot save", str(exc))
            return False
        old_auto.unlink(missing_ok=True)
        self._drop_autosave()
        self.doc.undo.setClean()
        self._refresh_recent_menu(self.recent.add(path))
        self.params.set_node(self.params.node_id)  # path params may have been rebased
        self._update_title()
        self.statusBar().showMessage(f"saved {path}", 5000)
        return True

    def maybe_save(self) -> bool:
        """Unsaved-changes prompt; False means the user cancelled."""
        if not self.doc.dirty or not self.interactive:
            return True
        answer = QMessageBox.question(
            self, "Unsaved changes", "Save changes to the graph first?",
            QMessageBox.StandardButton.Save | QMessageBox.StandardButton.Discard | QMessageBox.StandardButton.Cancel)
        if answer == QMessageBox.StandardButton.Save:
            return self.save()
        return answer == QMessageBox.StandardButton.Discard

    def autosave(self) -> Path | None:
        """Write the recovery copy when there are unsaved edits since the last autosave."""
        if not self.doc.dirty or self._autosaved_index == self.doc.undo.index():
            return None
        target = model.autosave_path(self.doc.graph.path, app_data_dir())
        try:
            model.write_autosave(self.doc.graph, target)
        except OSError as exc:
            self.statusBar().showMessage(f"autosave failed: {exc}", 5000)
            return None
        self._autosaved_index = self.doc.undo.index()
        return target

    def _drop_autosave(self) -> None:
        model.autosave_path(self.doc.graph.path, app_data_dir()).unlink(missing_ok=True)
        self._autosaved_index = -1

    def _refresh_recent_menu(self, items: list[str] | None = None) -> None:
        self.recent_menu.clear()
        for p in items if items is not None else self.recent.load():
            act = self.recent_menu.addAction(p)
            act.triggered.connect(lambda _c=False, p=p: self._open_recent(p))
        self.recent_menu.setEnabled(not self.recent_menu.isEmpty())

    def _open_recent(self, path: str) -> None:
        if not Path(path).is_file():
            self._refresh_recent_menu(self.recent.remove(path))
            self._error("cannot open", f"{path} no longer exists")
            return
        if self.maybe_save():
            self._drop_autosave()
            self.open_path(path)

    def closeEvent(self, event: QCloseEvent) -> None:
        if not self.maybe_save():
            event.ignore()
            return
        self._drop_autosave()  # saved, discarded or unchanged: a clean exit leaves no recovery copy
        self.evaluator.shutdown(2.0)
        event.accept()

    def _update_title(self, *_args: Any) -> None:
        try:
            dirty = self.doc.dirty
        except RuntimeError:  # the undo stack is being destroyed with the window
            return
        name = self.doc.graph.path.name if self.doc.graph.path else "untitled"
        self.setWindowTitle(f"{name}{' *' if dirty else ''} — nodeibl")

    def _error(self, title: str, text: str) -> None:
        self.statusBar().showMessage(f"{title}: {text.splitlines()[0] if text else ''}", 8000)
        if self.interactive:
            QMessageBox.warning(self, title, text)


"""The editor window: node editor, viewer, parameter panel and log, the File/Edit/Node menus,
autosave and recovery, and the glue that sends edits to the evaluator and results to the views."""

from __future__ import annotations

import os
import time
from collections import deque
from pathlib import Path
from typing import Any

from PySide6.QtCore import QPointF, QStandardPaths, Qt, QTimer, Signal
from PySide6.QtGui import QAction, QCloseEvent, QGuiApplication, QKeySequence
from PySide6.QtWidgets import (
    QDockWidget,
    QFileDialog,
    QMainWindow,
    QMessageBox,
    QSplitter,
)

from nodeibl.errors import GraphError, NodeiblError
from nodeibl.graph import Graph
from nodeibl.scheduler import Engine

from . import commands, model
from .document import Document
from .evaluator import Evaluator, Job, Result
from .logpanel import LogPanel
from .params import ParamPanel
from .scene import NodeScene
from .view import NodeView
from .viewport import Viewport

AUTOSAVE_MS = 20_000
GRAPH_FILTER = "nodeibl graph (*.json);;all files (*)"
CAMERA_PARAMS = ("yaw", "pitch", "distance")


def app_data_dir() -> Path:
    """Per-user folder for recent files and untitled autosaves (NODEIBL_APP_DIR overrides it)."""
    env = os.environ.get("NODEIBL_APP_DIR")
    if env:
        return Path(env)
    loc = QStandardPaths.writableLocation(QStandardPaths.StandardLocation.AppDataLocation)
    return Path(loc or Path.home() / ".nodeibl")


class MainWindow(QMainWindow):
    evaluated = Signal(object)  # every Result, after the views were updated

    def __init__(self, engine: Engine | None = None, interactive: bool = True, use_gl: bool | None = None) -> None:
        super().__init__()
        self.interactive = interactive  # False: no dialogs (screenshot mode, tests)
        self.doc = Document(Graph(Path.cwd()), self)
        self.scene = NodeScene(self.doc, self)
        self.view = NodeView(self.scene)
        self.viewport = Viewport(use_gl=use_gl)
        self.params = ParamPanel(self.doc)
        self.log = LogPanel()
        self.evaluator = Evaluator(engine, self)
        self.view_id: str | None = None
        self.generation = 0
        self.shown_generation = -1
        self.latencies: deque[float] = deque(maxlen=50)
        self.last_reports: dict[str, Any] = {}
        self.last_result: Result | None = None
        self.recent = model.RecentFiles(app_data_dir() / "recent.json")
        self._autosaved_index = -1
        self._build_layout()
        self._build_actions()
        self._connect()
        self.autosave_timer = QTimer(self)
        self.autosave_timer.timeout.connect(self.autosave)
        self.autosave_timer.start(AUTOSAVE_MS)
        self._eval_timer = QTimer(self)
        self._eval_timer.setSingleShot(True)
        self._eval_timer.timeout.connect(self.request_evaluation)
        self.resize(1500, 950)
        self._update_title()

    # ------------------------------------------------------------------------------ construction
    def _build_layout(self) -> None:
        split = QSplitter(Qt.Orientation.Vertical)
        split.addWidget(self.viewport)
        split.addWidget(self.view)
        split.setSizes([520, 380])
        self.setCentralWidget(split)
        right = QDockWidget("Parameters", self)
        right.setObjectName("params")
        right.setWidget(self.params)
        self.addDockWidget(Qt.DockWidgetArea.RightDockWidgetArea, right)
        bottom = QDockWidget("Log", self)
        bottom.setObjectName("log")
        bottom.setWidget(self.log)
        self.addDockWidget(Qt.DockWidgetArea.RightDockWidgetArea, bottom)
        self.statusBar().showMessage("ready")

    def _action(self, menu: Any, text: str, slot: Any, shortcut: Any = None, local: bool = False) -> QAction:
        act = QAction(text, self)
        if shortcut is not None:
            act.setShortcut(QKeySequence(shortcut))
        act.triggered.connect(lambda _checked=False: slot())
        if local:  # single-key shortcuts only while the node editor has focus (not while typing)
            act.setShortcutContext(Qt.ShortcutContext.WidgetWithChildrenShortcut)
            self.view.addAction(act)
        menu.addAction(act)
        return act

    def _build_actions(self) -> None:
        mb = self.menuBar()
        f = mb.addMenu("&File")
        self._action(f, "&New", self.new_graph, QKeySequence.StandardKey.New)
        self._action(f, "&Open…", self.open_dialog, QKeySequence.StandardKey.Open)
        self.recent_menu = f.addMenu("Open &Recent")
        self._action(f, "&Save", self.save, QKeySequence.StandardKey.Save)
        self._action(f, "Save &As…", self.save_as, QKeySequence("Ctrl+Shift+S"))
        f.addSeparator()
        self._action(f, "&Quit", self.close, QKeySequence.StandardKey.Quit)
        e = mb.addMenu("&Edit")
        undo = self.doc.undo.createUndoAction(self, "&Undo")
        undo.setShortcut(QKeySequence.StandardKey.Undo)
        redo = self.doc.undo.createRedoAction(self, "&Redo")
        redo.setShortcuts([QKeySequence.StandardKey.Redo, QKeySequence("Ctrl+Y")])
        e.addAction(undo)
        e.addAction(redo)
        e.addSeparator()
        self._action(e, "&Copy", self.copy, QKeySequence.StandardKey.Copy, local=True)
        self._action(e, "&Paste", self.paste, QKeySequence.StandardKey.Paste, local=True)
        self._action(e, "&Duplicate", self.duplicate, QKeySequence("Ctrl+D"), local=True)
        self._action(e, "De&lete", self.delete_selected, QKeySequence.StandardKey.Delete, local=True)
        backspace = QAction(self)
        backspace.setShortcut(QKeySequence(Qt.Key.Key_Backspace))
        backspace.setShortcutContext(Qt.ShortcutContext.WidgetWithChildrenShortcut)
        backspace.triggered.connect(self.delete_selected)
        self.view.addAction(backspace)
        self._action(e, "Select &All", lambda: self.scene.select_nodes(list(self.scene.nodes)),
                     QKeySequence.StandardKey.SelectAll, local=True)
        n = mb.addMenu("&Node")
        self._action(n, "&Add… (Tab)", self.view.open_search)
        self._action(n, "&View selected", self.view_selected, QKeySequence("V"), local=True)
        self._action(n, "&Mute / unmute", self.toggle_mute, QKeySequence("M"), local=True)
        self._action(n, "Set as graph &output", self.set_output_selected, QKeySequence("O"), local=True)
        self._action(n, "Auto-&layout", self.auto_layout, QKeySequence("L"), local=True)
        self._action(n, "&Frame selected / all (F)", lambda: self.view.frame(True))
        self._action(n, "Frame all", lambda: self.view.frame(False), QKeySequence("Home"), local=True)
        self._action(n, "Re-&evaluate", self.request_evaluation, QKeySequence("F5"))
        self._refresh_recent_menu()

    def _connect(self) -> None:
        self.doc.changed.connect(self.schedule_evaluation)
        self.doc.undo.cleanChanged.connect(self._update_title)
        self.doc.undo.indexChanged.connect(self._update_title)
        self.doc.nodeRemoved.connect(self._on_node_removed)
        self.doc.outputChanged.connect(self._on_output_changed)
        self.scene.selectionChanged.connect(self._on_selection)
        self.scene.viewRequested.connect(self.set_view)
        self.scene.message.connect(lambda m: self.statusBar().showMessage(m, 5000))
        self.view.addRequested.connect(self.add_node_at)
        self.view.filesDropped.connect(self.drop_files)
        self.evaluator.resultReady.connect(self._on_result)
        self.evaluator.progress.connect(self._on_progress)
        self.log.nodeClicked.connect(self.focus_node)
        self.viewport.cameraEdited.connect(self._on_camera_edit)
        self.setAcceptDrops(True)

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
                graph = model.load_autosave(recovery)
                self.load_graph(graph, path.resolve())
                self.doc.undo.resetClean()  # recovered edits are not in the file: unsaved
            else:
                graph = Graph.load(path)
                self.load_graph(graph, path.resolve())
        except GraphError as exc:
            self._error("cannot open graph", str(exc))
            self.log.clear()
            for p in exc.problems:
                self.log._add(model_node(p.where), f"open {path.name}: {p}", "#ff8a80")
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
                self.load_graph(model.load_autosave(rec))
                self.doc.undo.resetClean()
            except (GraphError, ValueError, OSError) as exc:
                self._error("cannot recover", str(exc))

    def new_graph(self) -> None:
        if not self.maybe_save():
            return
        self._drop_autosave()
        self.load_graph(Graph(Path.cwd()))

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
        if not self.doc.dirty or not self.interactive:
            self._drop_autosave()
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

    # ------------------------------------------------------------------------------ editing
    def add_node_at(self, type_name: str, scene_pos: QPointF, params: dict | None = None) -> str | None:
        try:
            cmd = commands.AddNode(self.doc, type_name, None, params, (scene_pos.x(), scene_pos.y()))
        except GraphError as exc:
            self._error("cannot add node", str(exc))
            return None
        self.doc.undo.push(cmd)
        self.scene.select_nodes([cmd.node_id])
        return cmd.node_id

    def delete_selected(self) -> None:
        ids, edges = self.scene.selected_node_ids(), self.scene.selected_edges()
        if ids or edges:
            self.doc.undo.push(commands.DeleteItems(self.doc, ids, edges))

    def copy(self) -> None:
        ids = self.scene.selected_node_ids()
        if ids:
            QGuiApplication.clipboard().setText(model.clipboard_text(self.doc.graph, ids))
            self.statusBar().showMessage(f"copied {len(ids)} node(s)", 3000)

    def paste(self, text: str | None = None) -> list[str]:
        doc = model.parse_clipboard(text if text is not None else QGuiApplication.clipboard().text())
        if doc is None:
            return []
        nodes, edges = model.remap_for_paste(self.doc.graph, doc)
        if not nodes:
            return []
        try:
            cmd = commands.Paste(self.doc, nodes, edges)
            self.doc.undo.push(cmd)
        except GraphError as exc:
            self._error("cannot paste", str(exc))
            return []
        self.scene.select_nodes(cmd.node_ids)
        return cmd.node_ids

    def duplicate(self) -> list[str]:
        ids = self.scene.selected_node_ids()
        if not ids:
            return []
        nodes, edges = model.remap_for_paste(self.doc.graph, self.doc.graph.subgraph_json(ids))
        cmd = commands.Paste(self.doc, nodes, edges, "Duplicate")
        self.doc.undo.push(cmd)
        self.scene.select_nodes(cmd.node_ids)
        return cmd.node_ids

    def toggle_mute(self) -> None:
        ids = self.scene.selected_node_ids()
        if ids:
            mute = not all(self.doc.graph.nodes[i].mute for i in ids)
            self.doc.undo.push(commands.SetMute(self.doc, ids, mute))

    def set_output_selected(self) -> None:
        ids = self.scene.selected_node_ids()
        if len(ids) == 1 and self.doc.graph.output != ids[0]:
            self.doc.undo.push(commands.SetOutput(self.doc, ids[0]))

    def auto_layout(self) -> None:
        sel = self.scene.selected_node_ids()
        ids = sel if len(sel) > 1 else None
        new = model.auto_layout(self.doc.graph, ids)
        moves = {nid: (model.node_pos(self.doc.graph, nid), pos) for nid, pos in new.items()
                 if model.node_pos(self.doc.graph, nid) != pos}
        if moves:
            self.doc.undo.push(commands.MoveNodes(self.doc, moves, "Auto-layout"))
        self.view.frame(False)

    def drop_files(self, paths: list[str], scene_pos: QPointF) -> list[str]:
        """.hdr/.exr -> HDRLoad, .obj -> Mesh; a dropped .json graph is opened."""
        graphs = [p for p in paths if p.lower().endswith(".json")]
        if graphs:
            if self.maybe_save():
                self._drop_autosave()
                self.open_path(graphs[0])
            return []
        added: list[str] = []
        specs = [(p, model.node_for_file(p, self.doc.graph.base_dir)) for p in paths]
        usable = [(p, s) for p, s in specs if s is not None]
        for p, s in specs:
            if s is None:
                self.statusBar().showMessage(f"no node loads {Path(p).name}", 5000)
        if not usable:
            return []
        self.doc.undo.beginMacro(f"Drop {len(usable)} file" + ("" if len(usable) == 1 else "s"))
        try:
            for i, (_p, (type_name, params)) in enumerate(usable):
                nid = self.add_node_at(type_name, scene_pos + QPointF(0, 140 * i), params)
                if nid:
                    added.append(nid)
        finally:
            self.doc.undo.endMacro()
        self.scene.select_nodes(added)
        return added

    def focus_node(self, nid: str) -> None:
        if nid in self.scene.nodes:
            self.scene.select_nodes([nid])
            self.view.centerOn(self.scene.nodes[nid])

    def _on_selection(self) -> None:
        ids = self.scene.selected_node_ids()
        nid = ids[0] if len(ids) == 1 else None
        if nid != self.params.node_id:
            self.params.set_node(nid)
            rep = self.last_reports.get(nid) if nid else None
            if rep is not None:
                self.params.show_report(rep)

    def _on_camera_edit(self, nid: str, values: dict, key: Any) -> None:
        if nid in self.doc.graph.nodes:
            try:
                self.doc.undo.push(commands.SetParams(self.doc, nid, values, key))
            except GraphError as exc:
                self.statusBar().showMessage(str(exc), 5000)

    # ------------------------------------------------------------------------------ viewing
    def view_selected(self) -> None:
        ids = self.scene.selected_node_ids()
        if ids:
            self.set_view(ids[0])

    def set_view(self, nid: str | None) -> None:
        self.view_id = nid if nid in self.doc.graph.nodes else None
        self.scene.set_viewed(self.viewed_node())
        self._update_camera()
        self.request_evaluation()

    def viewed_node(self) -> str | None:
        """The node the viewer shows: the one chosen with V / double-click, else the graph output."""
        if self.view_id in self.doc.graph.nodes:
            return self.view_id
        ref = self.doc.graph.output_ref()
        return ref[0] if ref and ref[0] in self.doc.graph.nodes else None

    def _view_port(self) -> str | None:
        ref = self.doc.graph.output_ref()
        if self.view_id is None and ref is not None:
            return ref[1]
        return None

    def _on_node_removed(self, nid: str) -> None:
        if nid == self.view_id:
            self.view_id = None
        self.last_reports.pop(nid, None)

    def _on_output_changed(self) -> None:
        self.scene.set_viewed(self.viewed_node())
        self._update_camera()

    def camera_node(self) -> str | None:
        """The nearest node at or upstream of the viewed one with yaw/pitch/distance params."""
        start = self.viewed_node()
        if start is None:
            return None
        g = self.doc.graph
        seen, queue = {start}, [start]
        while queue:
            nid = queue.pop(0)
            cls = g.nodes[nid].cls
            if all(cls.param(p) is not None for p in CAMERA_PARAMS):
                return nid
            for e in g.edges_into(nid):
                if e.src not in seen:
                    seen.add(e.src)
                    queue.append(e.src)
        return None

    def _update_camera(self) -> None:
        cam = self.camera_node()
        if cam is None:
            self.viewport.set_camera(None, {}, None)
            return
        cls = self.doc.graph.nodes[cam].cls
        specs = {p: cls.param(p) for p in CAMERA_PARAMS}

        def getter(nid: str = cam) -> dict[str, float]:
            node = self.doc.graph.nodes.get(nid)
            if node is None:
                return {}
            vals = node.effective_params()
            return {p: float(vals[p]) for p in CAMERA_PARAMS}

        self.viewport.set_camera(cam, specs, getter)

    # ------------------------------------------------------------------------------ evaluation
    def schedule_evaluation(self) -> None:
        """Coalesce the signals of one edit (or many quick ones) into one request."""
        self._update_camera()
        if not self._eval_timer.isActive():
            self._eval_timer.start(0)

    def request_evaluation(self) -> int:
        self.generation += 1
        self.scene.set_viewed(self.viewed_node())
        job = Job(self.doc.graph.copy(), self.viewed_node(), self._view_port(), self.generation)
        self.evaluator.request(job)
        self.statusBar().showMessage("evaluating…")
        return self.generation

    def _on_progress(self, nid: str, fraction: float, message: str) -> None:
        if nid:
            self.statusBar().showMessage(f"evaluating {message} ({fraction * 100:.0f}%)")

    def _on_result(self, result: Result) -> None:
        self.last_result = result
        live = {k: v for k, v in result.reports.items() if k in self.doc.graph.nodes}
        self.last_reports.update(live)
        self.scene.apply_reports(live)
        if result.phase == "view":
            self.viewport.show_value(result.view, result.view_value)
            self.shown_generation = result.generation
            self.latencies.append(time.perf_counter() - result.requested_at)
        else:
            self.scene.apply_thumbnails({k: v for k, v in result.thumbnails.items() if k in self.scene.nodes})
            if self.viewed_node() is None or result.error:
                self.viewport.show_value(self.viewed_node(), None,
                                         result.error or "no output node: select a node and press V")
                self.shown_generation = result.generation
            self.log.show_evaluation(live, self.doc.graph.problems(), result.error)
            errors = sum(1 for r in live.values() if r.status == "error")
            self.statusBar().showMessage(
                f"evaluated in {result.seconds * 1000:.0f} ms" + (f" · {errors} error(s)" if errors else ""), 5000)
        if self.params.node_id in live:
            self.params.show_report(live[self.params.node_id])
        self.evaluated.emit(result)


def model_node(where: str) -> str | None:
    from .logpanel import _node_of

    return _node_of(where)


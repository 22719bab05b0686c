"""The editor window: node editor, viewer, parameter panel and log, the File/Edit/Node menus,
autosave and recovery, and the glue that sends edits to the evaluator and results to the views."""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

from PySide6.QtCore import QPointF, Qt, QTimer, Signal
from PySide6.QtGui import QAction, QCursor, QGuiApplication, QKeySequence
from PySide6.QtWidgets import (
    QDialog,
    QDockWidget,
    QMainWindow,
    QSplitter,
    QUndoView,
)

from nodeibl.errors import GraphError
from nodeibl.graph import Graph
from nodeibl.scheduler import Engine

from . import backdrop, commands, model, resolution, write_action
from .busy import BusyIndicator
from .document import Document
from .evaluator import Evaluator, Job, Result
from .files import FileActions, app_data_dir
from .logpanel import LogPanel
from .params import ParamPanel
from .scene import NodeScene
from .shortcuts import ShortcutsDialog
from .view import NodeView
from .viewport import Viewport

AUTOSAVE_MS = 20_000
PANEL_W = 320
CAMERA_PARAMS = ("yaw", "pitch", "distance")


class MainWindow(FileActions, QMainWindow):
    evaluated = Signal(object)  # every Result, after the views were updated

    def __init__(self, engine: Engine | None = None, interactive: bool = True, use_gl: bool | None = None,
                 registry: Any = None) -> None:  # registry: a nodeibl.registry.Registry (default BUILTINS)
        super().__init__()
        self.interactive = interactive  # False: no dialogs (screenshot mode, tests)
        self.doc = Document(Graph(Path.cwd(), registry), self)  # its registry: every graph opened here
        self.scene = NodeScene(self.doc, self)
        self.view = NodeView(self.scene)
        self.viewport = Viewport(use_gl=use_gl)
        self.params = ParamPanel(self.doc)
        self.log = LogPanel()
        self.evaluator = Evaluator(engine, self)
        self.view_id: str | None = None
        self.compare_id: str | None = None  # the wipe's B: the node viewed before the current one
        self.slots: dict[int, str] = {}  # viewer slots 1-9
        self.dragging = False  # a parameter slider is being dragged
        self.use_proxy = True  # show drag-time results at proxy resolution (ui.proxy)
        self.display_res = True  # evaluate big images at the viewer's display resolution (ui.resolution)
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
        self.writer = write_action.WriteAction(self)  # Node > Write, the Save panel's Write button
        self.autosave_timer = QTimer(self)
        self.autosave_timer.timeout.connect(self.autosave)
        self.autosave_timer.start(AUTOSAVE_MS)
        self._eval_timer = QTimer(self)
        self._eval_timer.setSingleShot(True)
        self._eval_timer.timeout.connect(self.request_evaluation)
        self._zoom_timer = QTimer(self)
        self._zoom_timer.setSingleShot(True)
        self._zoom_timer.timeout.connect(self._zoom_settled)
        self.resize(1500, 950)
        self._update_title()

    # ------------------------------------------------------------------------------ construction
    def _build_layout(self) -> None:
        split = QSplitter(Qt.Orientation.Vertical)
        split.addWidget(self.viewport)
        split.addWidget(self.view)
        split.setSizes([520, 380])
        self.setCentralWidget(split)
        self.docks: dict[str, QDockWidget] = {}
        self.history = QUndoView(self.doc.undo)
        self.history.setEmptyLabel("<opened>")
        for name, title, widget in (("params", "Parameters", self.params), ("log", "Log", self.log),
                                    ("history", "History", self.history)):
            dock = QDockWidget(title, self)
            dock.setObjectName(name)
            dock.setWidget(widget)
            self.addDockWidget(Qt.DockWidgetArea.RightDockWidgetArea, dock)
            self.docks[name] = dock
        self.tabifyDockWidget(self.docks["log"], self.docks["history"])
        self.docks["log"].raise_()
        self.resizeDocks([self.docks["params"]], [PANEL_W], Qt.Orientation.Horizontal)
        self.busy = BusyIndicator(self.statusBar(), self.cancel_evaluation, lambda: not self.evaluator.idle())
        self.progress_bar, self.cancel_button = self.busy.progress_bar, self.busy.cancel_button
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
        self.undo_action = undo = self.doc.undo.createUndoAction(self, "Undo")  # "Undo Set sigma"
        undo.setShortcut(QKeySequence.StandardKey.Undo)
        self.redo_action = redo = self.doc.undo.createRedoAction(self, "Redo")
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
        self._action(n, "Add &backdrop (around the selection)", self.add_backdrop, QKeySequence("B"), local=True)
        self._action(n, "&Frame selected / all (F)", lambda: self.view.frame(True))
        self._action(n, "Frame all", lambda: self.view.frame(False), QKeySequence("Home"), local=True)
        self._action(n, "Re-&evaluate", self.request_evaluation, QKeySequence("F5"))
        self._action(n, "&Cancel evaluation", self.cancel_evaluation, QKeySequence("Esc"), local=True)
        slots = n.addMenu("Viewer &slots")
        for k in range(1, 10):
            self._action(slots, f"Slot {k}", lambda k=k: self.viewer_slot(k), QKeySequence(str(k)), local=True)
        v = mb.addMenu("&View")
        for dock in self.docks.values():
            act = dock.toggleViewAction()
            v.addAction(act)
        self.minimap_action = QAction("&Minimap", self, checkable=True, checked=True)
        self.minimap_action.toggled.connect(self.view.set_minimap_enabled)
        v.addAction(self.minimap_action)
        v.addSeparator()
        self._action(v, "Reset &layout", self.reset_docks)
        h = mb.addMenu("&Help")
        self._action(h, "&Keyboard shortcuts", self.show_shortcuts, QKeySequence("F1"))
        self.help_dialog: QDialog | None = None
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
        self.scene.backdropEdited.connect(self.edit_backdrop)
        self.scene.backdropEditRequested.connect(self.edit_backdrop_text)
        self.view.filesDropped.connect(self.drop_files)
        self.evaluator.resultReady.connect(self._on_result)
        self.evaluator.progress.connect(self._on_progress)
        self.evaluator.jobProgress.connect(self.busy.set_fraction)
        self.evaluator.nodeProgress.connect(self.scene.apply_progress)
        self.evaluator.busyChanged.connect(self._set_busy)
        self.evaluator.cancelled.connect(self._on_cancelled)
        self.log.nodeClicked.connect(self.focus_node)
        self.viewport.cameraEdited.connect(self._on_camera_edit)
        self.viewport.wipeToggled.connect(lambda _on: self.request_evaluation())
        self.viewport.resolutionWanted.connect(lambda _f: self._zoom_timer.start(resolution.ZOOM_SETTLE_MS))
        self.params.dragging.connect(self._on_dragging)
        self.setAcceptDrops(True)

    def show_shortcuts(self) -> QDialog:
        if self.help_dialog is None:
            self.help_dialog = ShortcutsDialog(self.menuBar(), self)
        self.help_dialog.show()
        self.help_dialog.raise_()
        return self.help_dialog

    def reset_docks(self) -> None:
        """Every dock back, in its place (the View menu's way out of a lost panel)."""
        for name, dock in self.docks.items():
            dock.setFloating(False)
            self.addDockWidget(Qt.DockWidgetArea.RightDockWidgetArea, dock)
            dock.show()
            if name == "history":
                self.tabifyDockWidget(self.docks["log"], dock)
        self.docks["log"].raise_()
        self.resizeDocks([self.docks["params"]], [PANEL_W], Qt.Orientation.Horizontal)

    def paste_anchor(self) -> QPointF | None:
        """The scene point under the mouse when it is over the node editor, else None."""
        local = self.view.mapFromGlobal(QCursor.pos())
        if self.view.viewport().rect().contains(local):
            return self.view.mapToScene(local)
        return None

    def _placement(self, doc: dict, at: QPointF | None) -> tuple[float, float]:
        """The offset that puts pasted nodes' top-left at `at` (or the cursor), else beside the
        originals (to the right of their bounding box), never on top of them."""
        xs = [float(n.get("ui", {}).get("pos", [0, 0])[0]) for n in doc.get("nodes", []) if isinstance(n, dict)]
        ys = [float(n.get("ui", {}).get("pos", [0, 0])[1]) for n in doc.get("nodes", []) if isinstance(n, dict)]
        if not xs:
            return (0.0, 0.0)
        at = at if at is not None else self.paste_anchor()
        if at is not None:
            return (at.x() - min(xs), at.y() - min(ys))
        return (max(xs) - min(xs) + model.LAYOUT_DX, 0.0)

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
        gone = {bid for bid, item in self.scene.backdrops.items() if item.isSelected()}
        if gone and not ids and not edges:
            keep = [b for b in backdrop.backdrops(self.doc.graph) if b["id"] not in gone]
            self.doc.undo.push(commands.SetBackdrops(self.doc, keep, "Delete backdrop"))
        elif ids or edges:
            self.doc.undo.push(commands.DeleteItems(self.doc, ids, edges))

    # ------------------------------------------------------------------------------ backdrops
    def add_backdrop(self, title: str = "Notes", note: str = "") -> str:
        """A backdrop around the selected nodes (or in the middle of the view), one undo step."""
        items = backdrop.backdrops(self.doc.graph)
        rects = [(r.left(), r.top(), r.right(), r.bottom()) for r in
                 (self.scene.nodes[n].sceneBoundingRect() for n in self.scene.selected_node_ids())]
        if rects:
            rect = backdrop.around(rects)
        else:
            c = self.view.mapToScene(self.view.viewport().rect().center())
            rect = [round(c.x() - 200, 1), round(c.y() - 120, 1), 400.0, 240.0]
        bid = backdrop.fresh_id(items)
        color = backdrop.COLORS[len(items) % len(backdrop.COLORS)]
        items.append({"id": bid, "title": title, "note": note, "rect": rect, "color": color})
        self.doc.undo.push(commands.SetBackdrops(self.doc, items, "Add backdrop"))
        return bid

    def edit_backdrop(self, bid: str, changes: dict, moves: dict, text: str) -> None:
        items = backdrop.backdrops(self.doc.graph)
        for b in items:
            if b["id"] == bid:
                b.update(changes)
        self.doc.undo.beginMacro(text)
        try:
            self.doc.undo.push(commands.SetBackdrops(self.doc, items, text))
            if moves:
                self.doc.undo.push(commands.MoveNodes(self.doc, moves))
        finally:
            self.doc.undo.endMacro()

    def edit_backdrop_text(self, bid: str) -> None:
        if not self.interactive:
            return
        from PySide6.QtWidgets import QInputDialog

        data = next((b for b in backdrop.backdrops(self.doc.graph) if b["id"] == bid), None)
        if data is None:
            return
        title, ok = QInputDialog.getText(self, "Backdrop", "title:", text=data.get("title", ""))
        if not ok:
            return
        note, ok = QInputDialog.getMultiLineText(self, "Backdrop", "note:", data.get("note", ""))
        if ok:
            self.edit_backdrop(bid, {"title": title, "note": note}, {}, "Edit backdrop")

    def copy(self) -> None:
        ids = self.scene.selected_node_ids()
        if ids:
            QGuiApplication.clipboard().setText(model.clipboard_text(self.doc.graph, ids))
            self.statusBar().showMessage(f"copied {len(ids)} node(s)", 3000)

    def paste(self, text: str | None = None, at: QPointF | None = None) -> list[str]:
        doc = model.parse_clipboard(text if text is not None else QGuiApplication.clipboard().text())
        if doc is None:
            return []
        nodes, edges = model.remap_for_paste(self.doc.graph, doc, self._placement(doc, at))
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

    def duplicate(self, at: QPointF | None = None) -> list[str]:
        ids = self.scene.selected_node_ids()
        if not ids:
            return []
        doc = self.doc.graph.subgraph_json(ids)
        nodes, edges = model.remap_for_paste(self.doc.graph, doc, self._placement(doc, at))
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
                self.params.show_report(rep, model.waiting_for_input(self.doc.graph, nid, rep))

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

    def viewer_slot(self, k: int) -> str | None:
        """Nuke's numbered viewer inputs: with one node selected, key k keeps it in slot k and views
        it; with none, key k views what slot k holds."""
        sel = self.scene.selected_node_ids()
        if len(sel) == 1:
            self.slots[k] = sel[0]
        nid = self.slots.get(k)
        self.viewport.set_slots(self.slots)
        if nid in self.doc.graph.nodes:
            self.set_view(nid)
        return nid

    def set_view(self, nid: str | None) -> None:
        old = self.viewed_node()
        if old is not None and old != nid:
            self.compare_id = old  # the wipe compares with what was viewed before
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
        if nid == self.compare_id:
            self.compare_id = None
        self.slots = {k: v for k, v in self.slots.items() if v != nid}
        self.viewport.set_slots(self.slots)
        self.last_reports.pop(nid, None)

    def _on_output_changed(self) -> None:
        self.scene.set_viewed(self.viewed_node())
        self._update_camera()

    def _nearest_upstream(self, wanted: Callable[[type], bool]) -> str | None:
        """The nearest node at or upstream of the viewed one whose type `wanted` accepts (breadth first)."""
        start = self.viewed_node()
        if start is None:
            return None
        g = self.doc.graph
        seen, queue = {start}, [start]
        while queue:
            nid = queue.pop(0)
            if wanted(g.nodes[nid].cls):
                return nid
            for e in g.edges_into(nid):
                if e.src not in seen:
                    seen.add(e.src)
                    queue.append(e.src)
        return None

    def camera_node(self) -> str | None:
        """The nearest node at or upstream of the viewed one with yaw/pitch/distance params."""
        return self._nearest_upstream(lambda cls: all(cls.param(p) is not None for p in CAMERA_PARAMS))

    def environment_node(self) -> str | None:
        """The nearest node at or upstream of the viewed one with a vec3 `rotation` (CrossToCube)."""
        def has_rotation(cls: type) -> bool:
            spec = cls.param("rotation")
            return spec is not None and spec.kind == "vec3"

        return self._nearest_upstream(has_rotation)

    def _update_camera(self) -> None:
        env = self.environment_node()

        def rotation(nid: str | None = env) -> list[float]:
            node = self.doc.graph.nodes.get(nid) if nid else None
            return [float(v) for v in node.effective_params()["rotation"]] if node else [0.0, 0.0, 0.0]

        self.viewport.set_environment(env, rotation if env else None)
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
        """Coalesce the signals of one edit (or many quick ones) into one request; a slider move
        (one signal) requests at once, ahead of the repaint the move itself causes."""
        self._update_camera()
        if self.dragging:
            self._eval_timer.stop()
            self.request_evaluation()
        elif not self._eval_timer.isActive():
            self._eval_timer.start(0)

    def request_evaluation(self) -> int:
        self.generation += 1
        self.scene.set_viewed(self.viewed_node())
        compare = self.compare_id if self.viewport.wipe.isChecked() else None
        job = Job(self.doc.graph.copy(), self.viewed_node(), self._view_port(), self.generation, compare=compare,
                  interactive=self.dragging and self.use_proxy, drag=self.dragging,
                  zoom=self.viewport.zoom() if self.display_res else None)
        self.evaluator.request(job)
        self.statusBar().showMessage("evaluating…")
        return self.generation

    def _zoom_settled(self) -> None:
        """The viewer zoomed to need another resolution of the viewed node (a drag asks anyway)."""
        if not self.dragging and self.display_res:
            self.request_evaluation()

    def _on_progress(self, nid: str, fraction: float, message: str) -> None:
        if nid:
            self.progress_bar.setFormat(f"{nid} %p%")
            self.statusBar().showMessage(f"evaluating {message}")

    def _on_dragging(self, on: bool) -> None:
        self.dragging = on
        if not on and self.use_proxy:
            self.request_evaluation()  # the drag ended: the full-resolution result replaces the proxy

    def _set_busy(self, busy: bool) -> None:
        self.busy.set_busy(busy)

    def cancel_evaluation(self) -> None:
        """Stop the running evaluation; nodes already finished stay cached, the rest show pending."""
        if self.evaluator.cancel():
            self.statusBar().showMessage("cancelling…")

    def _on_cancelled(self, generation: int) -> None:
        self.scene.clear_progress()
        self._set_busy(False)
        self.statusBar().showMessage("evaluation cancelled: F5 re-evaluates", 8000)

    def _on_result(self, result: Result) -> None:
        self.last_result = result
        if result.phase == "all":
            self.scene.clear_progress()
        live = {k: v for k, v in result.reports.items() if k in self.doc.graph.nodes}
        self.last_reports.update(live)
        self.scene.apply_reports(live)
        if result.phase == "view":
            b = result.compare_value
            if result.proxy and b is None and result.compare == self.viewport.node_b:
                b = self.viewport.value_b  # B depends on the drag too: keep it until the full result
            try:
                self.viewport.show_value(result.view, result.view_value, node_b=result.compare, value_b=b,
                                         proxy=result.proxy, display=result.display, scalable=result.scalable)
            finally:  # the viewer let go of the image before (or failed): the worker goes on (ui.evaluator)
                if result.shown is not None:
                    result.shown.set()
            self.shown_generation = result.generation
            self.latencies.append(time.perf_counter() - result.requested_at)
        else:
            self.scene.apply_thumbnails({k: v for k, v in result.thumbnails.items() if k in self.scene.nodes})
            if self.viewed_node() is None or result.error:
                self.viewport.show_value(self.viewed_node(), None,
                                         result.error or "no output node: select a node and press V")
                self.shown_generation = result.generation
            waiting = {n: m for n, r in live.items() if (m := model.waiting_for_input(self.doc.graph, n, r))}
            self.log.show_evaluation(live, self.doc.graph.problems(), result.error, waiting)
            errors = sum(1 for n, r in live.items() if r.status == "error" and n not in waiting)
            self.statusBar().showMessage(
                f"evaluated in {result.seconds * 1000:.0f} ms" + (f" · {errors} error(s)" if errors else ""), 5000)
        if self.params.node_id in live:
            rep = live[self.params.node_id]
            self.params.show_report(rep, model.waiting_for_input(self.doc.graph, self.params.node_id, rep))
        self.evaluated.emit(result)


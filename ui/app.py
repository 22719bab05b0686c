"""`nodeibl gui [GRAPH] [--screenshot PNG]`: start the editor; with --screenshot, open the graph,
evaluate it, wait until the result is on screen, save a grab of the whole window and exit."""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

SCREENSHOT_TIMEOUT_S = 180.0


def _surface_format() -> None:
    from PySide6.QtGui import QSurfaceFormat

    fmt = QSurfaceFormat()
    fmt.setVersion(3, 3)
    fmt.setProfile(QSurfaceFormat.OpenGLContextProfile.CoreProfile)
    fmt.setDepthBufferSize(24)
    QSurfaceFormat.setDefaultFormat(fmt)


def application() -> object:
    """The QApplication (created once, with the GL format the viewport needs)."""
    from PySide6.QtWidgets import QApplication

    app = QApplication.instance()
    if app is None:
        from .heap import return_big_frees

        return_big_frees()  # the editor's big transient buffers leave the RSS when freed (ui/heap.py)
        _surface_format()
        app = QApplication(sys.argv[:1])
        app.setApplicationName("nodeibl")
        app.setOrganizationName("nodeibl")
        _dark_palette(app)
    return app


def _dark_palette(app: object) -> None:
    """Fusion with a dark palette: images read better on grey than on white, and it matches the node editor."""
    from PySide6.QtGui import QColor, QPalette

    app.setStyle("Fusion")
    pal = QPalette()
    roles = {QPalette.ColorRole.Window: "#353535", QPalette.ColorRole.WindowText: "#e6e6e6",
             QPalette.ColorRole.Base: "#262626", QPalette.ColorRole.AlternateBase: "#303030",
             QPalette.ColorRole.Text: "#e6e6e6", QPalette.ColorRole.Button: "#404040",
             QPalette.ColorRole.ButtonText: "#e6e6e6", QPalette.ColorRole.Highlight: "#3d7ab8",
             QPalette.ColorRole.HighlightedText: "#ffffff", QPalette.ColorRole.ToolTipBase: "#202020",
             QPalette.ColorRole.ToolTipText: "#f0f0f0", QPalette.ColorRole.PlaceholderText: "#909090"}
    for role, color in roles.items():
        pal.setColor(role, QColor(color))
    app.setPalette(pal)


def run_gui(graph_path: str | None, screenshot: str | None, cache_memory: int | None = None) -> int:
    """Entry point of `nodeibl gui`; returns the process exit code. `cache_memory` bounds the
    engine's in-memory result cache in bytes (None: the engine's default)."""
    app = application()
    from PySide6.QtCore import QTimer

    from nodeibl.scheduler import Engine

    from .mainwindow import MainWindow

    interactive = screenshot is None
    win = MainWindow(engine=Engine(memory_bytes=cache_memory, write_outputs=False), interactive=interactive)
    if graph_path:
        if not win.open_path(graph_path, offer_recovery=interactive) and not interactive:
            for _nid, text in win.log.entries():
                print(f"error: {text}", file=sys.stderr)
            return 1
    elif interactive:
        win.offer_untitled_recovery()
    win.show()
    QTimer.singleShot(0, lambda: win.view.frame(False))
    if interactive:
        return int(app.exec())
    return _screenshot(app, win, Path(screenshot))


def wait_until_shown(app: object, win: object, timeout: float = SCREENSHOT_TIMEOUT_S) -> bool:
    """Process events until the latest evaluation finished (both phases) and was painted."""
    from PySide6.QtCore import QEventLoop, QTimer

    t0 = time.perf_counter()
    settled = 0
    while time.perf_counter() - t0 < timeout:
        app.processEvents(QEventLoop.ProcessEventsFlag.AllEvents, 50)
        r = win.last_result
        done = (r is not None and r.phase == "all" and r.generation == win.generation
                and win.evaluator.idle() and not win._eval_timer.isActive())
        settled = settled + 1 if done else 0
        if settled >= 5:  # a few more event rounds so the viewport and thumbnails repaint
            return True
        loop = QEventLoop()
        QTimer.singleShot(20, loop.quit)
        loop.exec()
    return False


def _screenshot(app: object, win: object, target: Path) -> int:
    ok = wait_until_shown(app, win)
    viewed = win.viewed_node()
    if viewed is not None:  # the parameter panel shows the viewed node, as after a click on it
        win.scene.select_nodes([viewed])
        app.processEvents()
    win.view.frame(False)  # again: thumbnails made the nodes taller since the first framing
    win.viewport.canvas.repaint()
    app.processEvents()
    image = win.grab().toImage()
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(f".{target.name}.tmp.png")
    if not image.save(str(tmp), "PNG"):
        print(f"error: cannot write screenshot {target}", file=sys.stderr)
        return 1
    tmp.replace(target)
    info = os.environ.get("NODEIBL_SCREENSHOT_INFO")
    if info:  # where the viewer is in the picture, for tools that crop or check it
        canvas = win.viewport.canvas
        top_left = canvas.mapTo(win, canvas.rect().topLeft())
        dpr = image.devicePixelRatio()
        doc = {"viewport": [round(top_left.x() * dpr), round(top_left.y() * dpr), round(canvas.width() * dpr),
                            round(canvas.height() * dpr)],
               "renderer": win.viewport.describe(), "viewed": win.viewport.node_id, "finished": ok}
        Path(info).write_text(json.dumps(doc) + "\n", encoding="utf-8")
    print(f"wrote {target} (viewport: {win.viewport.describe()})", file=sys.stderr)
    errors = [t for _n, t in win.log.entries() if "  error" in t or "  problem" in t]
    for text in errors:
        print(f"note: {text}", file=sys.stderr)
    win.evaluator.shutdown(2.0)
    win.autosave_timer.stop()
    win.close()
    if not ok:
        print("error: the evaluation did not finish in time; the screenshot shows an unfinished state",
              file=sys.stderr)
        return 1
    return 0

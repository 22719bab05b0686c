"""Helpers shared by the offscreen editor and viewer tests (set QT_QPA_PLATFORM before importing Qt)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import numpy as np


def main_window(qtbot: Any, tmp_path: Any, monkeypatch: Any, size: tuple[int, int] | None = None,
                registry: Any = None) -> Iterator[Any]:
    """A raster (no-GL) MainWindow with its app data in tmp_path, shown; for `yield from` in a fixture.

    `size`: resized and waited for exposure first (tests that click at scene positions need room);
    `registry`: the node catalogue (tests with their own node types pass a fixture registry)."""
    from nodeibl.ui.mainwindow import MainWindow

    monkeypatch.setenv("NODEIBL_APP_DIR", str(tmp_path / "appdata"))
    monkeypatch.chdir(tmp_path)
    w = MainWindow(interactive=False, use_gl=False, registry=registry)
    qtbot.addWidget(w)
    if size is not None:
        w.resize(*size)
    w.show()
    if size is not None:
        qtbot.waitExposed(w)
    yield w
    w.evaluator.shutdown(5.0)


def render_rgb8(gl: Any, draw: Callable[[], None], w: int, h: int) -> np.ndarray:
    """Run `draw` into a fresh w x h framebuffer of `gl`; its RGB as int, top row first."""
    fbo = gl.simple_framebuffer((w, h), components=4)
    try:
        fbo.use()
        draw()
        out = np.frombuffer(fbo.read(components=3), np.uint8).reshape(h, w, 3)[::-1]
    finally:
        fbo.release()
    return out.astype(int)

"""The keyboard and mouse reference (F1 / Help ▸ Keyboard shortcuts), built from the window's own
menus so it never goes out of date, plus the gestures that have no menu entry."""

from __future__ import annotations

import html

from PySide6.QtGui import QAction, QKeySequence
from PySide6.QtWidgets import QDialog, QMenuBar, QTextBrowser, QVBoxLayout, QWidget

GESTURES = (
    ("Node editor", "Tab", "search node types and add one at the cursor"),
    ("Node editor", "drag from a socket", "connect (an incompatible socket says why)"),
    ("Node editor", "drag off a connected input", "pull the wire away to reconnect or drop it (Shift: add a wire)"),
    ("Node editor", "drop a node on a wire", "insert it into that wire"),
    ("Node editor", "wheel / middle drag", "zoom under the cursor / pan"),
    ("Node editor", "double-click a node", "view it"),
    ("Node editor", "Ctrl+V, Ctrl+D", "paste / duplicate at the mouse cursor"),
    ("Node editor", "minimap click or drag", "move the view there"),
    ("Viewer", "1 … 9 (Shift: store)", "show the node kept in viewer slot N; Shift+N keeps the viewed node there"),
    ("Viewer", "R G B A L", "isolate red, green, blue, alpha or luminance (again: all channels)"),
    ("Viewer", "W, Ctrl+drag", "A/B wipe with the node viewed before; Ctrl+drag moves the line"),
    ("Backdrop", "drag title / corner, double-click", "move with its nodes / resize / edit title and note"),
    ("Viewer", "drag / wheel", "orbit / dolly a render's camera, else pan / zoom the image"),
    ("Parameters", "wheel", "scrolls the panel; it changes a value only in the focused field"),
    ("Parameters", "↺", "reset a parameter to its default"),
)


def menu_shortcuts(menubar: QMenuBar) -> list[tuple[str, str, str]]:
    """(menu, key, action) for every menu action with a shortcut."""
    rows = []
    for top in menubar.actions():
        menu = top.menu()
        if menu is None:
            continue
        for act in _walk(menu.actions()):
            keys = ", ".join(k.toString(QKeySequence.SequenceFormat.NativeText) for k in act.shortcuts())
            if keys:
                rows.append((top.text().replace("&", ""), keys, act.text().replace("&", "").split("\t")[0]))
    return rows


def _walk(actions: list[QAction]) -> list[QAction]:
    out = []
    for act in actions:
        if act.menu() is not None:
            out.extend(_walk(act.menu().actions()))
        elif not act.isSeparator():
            out.append(act)
    return out


def shortcuts_html(menubar: QMenuBar) -> str:
    rows = menu_shortcuts(menubar) + list(GESTURES)
    body = "".join(f"<tr><td>{html.escape(a)}</td><td><b>{html.escape(k)}</b></td><td>{html.escape(t)}</td></tr>"
                   for a, k, t in rows)
    return f"<table cellpadding='3'><tr><th>where</th><th>key</th><th>does</th></tr>{body}</table>"


class ShortcutsDialog(QDialog):
    def __init__(self, menubar: QMenuBar, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.setWindowTitle("Keyboard shortcuts — nodeibl")
        self.text = QTextBrowser(self)
        self.text.setHtml(shortcuts_html(menubar))
        lay = QVBoxLayout(self)
        lay.addWidget(self.text)
        self.resize(620, 560)

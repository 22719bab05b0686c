"""The viewer turns the environment: a Shift-drag on the skybox edits the upstream CrossToCube.rotation."""

from __future__ import annotations

import os

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import pytest  # noqa: E402

from tests.test_ui_editor import add, settle, win  # noqa: E402, F401  (win is a fixture)


def test_turning_the_environment_edits_rotation_in_one_undo_step(win, qtbot):  # noqa: F811
    from nodeibl.ui import commands

    add(win, "Constant", "env", {"width": 64, "height": 32})
    add(win, "CrossToCube", "cube", {"layout": "latlong", "size": 8})
    win.doc.undo.push(commands.Connect(win.doc, "env", "image", "cube", "image"))
    win.set_view("cube")
    settle(qtbot, win)
    assert win.viewport.env_node == "cube"
    n = win.doc.undo.count()
    start = win.viewport.environment_rotation()
    assert start == [0.0, 0.0, 0.0]
    win.viewport.turn_environment(start, 50, 0, ("turn", 1))
    win.viewport.turn_environment(start, 100, 25, ("turn", 1))
    assert win.doc.undo.count() == n + 1
    assert win.doc.graph.nodes["cube"].params["rotation"] == pytest.approx([-40.0, -10.0, 0.0])
    win.doc.undo.undo()
    assert win.doc.graph.nodes["cube"].params.get("rotation") in (None, [0.0, 0.0, 0.0])
    win.set_view("env")  # nothing upstream of a Constant has a rotation
    assert win.viewport.env_node is None

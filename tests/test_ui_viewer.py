"""The viewer (offscreen, raster canvas): channel isolation, gamma and false colour through the
display reference, the readout following the image (and on cubes), the A/B wipe between two nodes,
numbered viewer slots."""

from __future__ import annotations

import os

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from PySide6.QtCore import QPointF, Qt  # noqa: E402

from nodeibl.datatypes import Cube, Image  # noqa: E402
from nodeibl.ui import preview  # noqa: E402
from nodeibl.ui.display_gl import ViewParams  # noqa: E402
from nodeibl.ui.viewport import Viewport  # noqa: E402
from tests._ui import main_window  # noqa: E402
from tests.test_ui_editor import add, port, settle  # noqa: E402


@pytest.fixture
def vp(qtbot):
    v = Viewport(use_gl=False)
    qtbot.addWidget(v)
    v.resize(640, 400)
    v.show()
    return v


@pytest.fixture
def win(qtbot, tmp_path, monkeypatch):
    yield from main_window(qtbot, tmp_path, monkeypatch)


def ramp_image(w: int = 32, h: int = 16, scale: float = 1.0) -> Image:
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    px = np.stack([x / w, y / h, np.full_like(x, 0.25), (x + y) / (w + h)], -1) * np.float32(scale)
    return Image(px.astype(np.float32))


def test_channel_gamma_and_false_colour_reach_the_canvas(vp, qtbot):
    img = ramp_image()
    vp.show_value("a", img)
    rgb, alpha = preview.image_rgb(img), preview.image_alpha(img)
    assert (vp.canvas.display_array() == preview.display(rgb, alpha=alpha)).all()
    vp.canvas.setFocus()
    qtbot.keyClick(vp.canvas, Qt.Key.Key_G)
    assert vp.channel.currentText() == "g"
    assert (vp.canvas.display_array() == preview.display(rgb, channel="g", alpha=alpha)).all()
    qtbot.keyClick(vp.canvas, Qt.Key.Key_A)
    assert (vp.canvas.display_array() == preview.display(rgb, channel="a", alpha=alpha)).all()
    qtbot.keyClick(vp.canvas, Qt.Key.Key_A)  # again: back to all channels
    assert vp.channel.currentText() == "rgb"
    vp.gamma.setValue(2.2)
    vp.exposure.setValue(1.0)
    assert (vp.canvas.display_array() == preview.display(rgb, 1.0, 2.2, alpha=alpha)).all()
    vp.false_colour.setChecked(True)
    assert (vp.canvas.display_array() == preview.display(rgb, 1.0, false_colour=True)).all()


def test_readout_follows_the_image_under_a_still_mouse(vp):
    vp.show_value("a", ramp_image())
    vp.canvas.fit()
    p = vp.canvas.params
    vp.canvas.last_pos = QPointF((p.offset[0] + 10.5 * p.scale), (p.offset[1] + 4.5 * p.scale))
    vp.update_readout()
    assert vp.info.text().startswith("(10, 4)") and f"{10 / 32:.4g}" in vp.info.text()
    vp.show_value("a", ramp_image(scale=2.0))  # new pixels under the same mouse position
    assert vp.info.text().startswith("(10, 4)") and f"{2 * 10 / 32:.4g}" in vp.info.text()


def test_cube_readout_in_lat_long_names_the_texel_seen_there(vp):
    from nodeibl.algo.cubemap import face_directions

    faces = (0.5 + 0.4 * face_directions(8)).astype(np.float32)
    cube = Cube(faces)
    vp.show_value("cube", cube)
    vp.canvas.fit()
    p = vp.canvas.params
    x, y = 5.5, 3.5  # in the 16 x 8 lat-long
    vp.canvas.last_pos = QPointF(p.offset[0] + x * p.scale, p.offset[1] + y * p.scale)
    vp.update_readout()
    phi, theta = (2 * x / 16 - 1) * np.pi, y / 8 * np.pi
    d = np.array([np.sin(theta) * np.sin(phi), np.cos(theta), -np.sin(theta) * np.cos(phi)])
    want = preview.cube_texel(cube, d)
    assert vp.info.text().startswith("(5, 3)")
    assert all(f"{v:.4g}" in vp.info.text() for v in want)
    assert np.allclose(want, 0.5 + 0.4 * d, atol=0.4 * 2 / 8 * 1.5)  # the texel faces about d


def test_skybox_readout_direction_is_the_shaders_ray():
    from nodeibl.algo.camera import OrbitCamera

    params = ViewParams(look_yaw=30.0, look_pitch=-20.0, fov=70.0)
    rays = OrbitCamera(yaw=30.0, pitch=-20.0, distance=1.0, fov=70.0).ray_directions(48, 32)
    for x, y in ((0, 0), (47, 31), (20, 9)):
        d = preview.skybox_direction(params, x + 0.5, y + 0.5, 48, 32)
        assert np.allclose(d, rays[y, x] / np.linalg.norm(rays[y, x]), atol=1e-5)


def test_ab_wipe_between_two_nodes_and_viewer_slots(win, qtbot):
    add(win, "Constant", "a", {"intensity": 0.2})
    add(win, "Constant", "b", {"intensity": 0.8}, (0, 200))
    win.scene.select_nodes(["a"])
    assert win.viewer_slot(1) == "a"
    win.scene.select_nodes(["b"])
    assert win.viewer_slot(2) == "b"
    assert win.slots == {1: "a", 2: "b"} and "1:a" in win.viewport.slots_label.text()
    settle(qtbot, win)
    assert win.viewport.node_id == "b" and win.compare_id == "a"
    win.viewport.wipe.setChecked(True)  # B = the node viewed before
    settle(qtbot, win)
    vp = win.viewport
    assert vp.node_b == "a" and isinstance(vp.value_b, Image)
    shown = vp.canvas.display_array()
    w = shown.shape[1]
    cut = int(np.ceil(vp.canvas.params.wipe - 0.5))
    assert 0 < cut < w
    a_px = preview.display(preview.image_rgb(vp.value))[0, 0]
    b_px = preview.display(preview.image_rgb(vp.value_b))[0, 0]
    assert (shown[:, : cut - 1] == a_px).all() and (shown[:, cut + 1:] == b_px).all()
    assert "B: a" in vp.title.text()
    win.scene.clearSelection()
    assert win.viewer_slot(1) == "a"  # nothing selected: key 1 views slot 1
    settle(qtbot, win)
    assert win.viewport.node_id == "a"
    win.scene.select_nodes(["b"])
    win.delete_selected()
    assert win.slots == {1: "a"}
    _ = port  # (imported helpers keep the node types registered)


def test_wipe_between_two_cubes(vp):
    from nodeibl.algo.cubemap import face_directions

    a = Cube((0.2 + 0.0 * face_directions(8)).astype(np.float32))
    b = Cube((0.7 + 0.0 * face_directions(4)).astype(np.float32))  # another size: resampled
    vp.wipe.setChecked(True)
    vp.show_value("sh9", a, node_b="exact", value_b=b)
    shown = vp.canvas.display_array()
    cut = int(np.ceil(vp.canvas.params.wipe - 0.5))
    assert shown.shape[:2] == (8, 16) and cut == 8
    assert (shown[:, :cut] == preview.display(np.full((1, 1, 3), 0.2, np.float32))[0, 0]).all()
    assert (shown[:, cut + 1:] == preview.display(np.full((1, 1, 3), 0.7, np.float32))[0, 0]).all()
    assert "B: exact" in vp.title.text()
    vp.canvas.fit()
    p = vp.canvas.params
    vp.canvas.last_pos = QPointF(p.offset[0] + 12.5 * p.scale, p.offset[1] + 2.5 * p.scale)
    vp.update_readout()
    assert vp.info.text().startswith("B (6, 1)") and "0.7" in vp.info.text()
    vp.show_value("sh9", a, node_b="img", value_b=ramp_image())
    assert "B: img is not a cube" in vp.title.text()

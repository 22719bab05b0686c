"""The viewer: shows the viewed node's output. Images pan/zoom with a display exposure; cubes are a
skybox to look around or a lat-long; when the viewed node is (or comes from) a camera node — one with
`yaw`, `pitch` and `distance` params, like RenderToFBO — dragging orbits that camera by editing those
params through the undo stack, so what you see is what `nodeibl run` renders. In skybox mode a
Shift-drag turns the environment: it edits the `rotation` of the nearest node with one (CrossToCube).

The canvas is a QOpenGLWidget drawing with moderngl when OpenGL is available, else a raster widget
drawing the same numpy display transform (offscreen tests, machines without GL).
"""

from __future__ import annotations

import itertools
import os
from typing import Any

import numpy as np
from PySide6.QtCore import QEvent, QPointF, Qt, Signal
from PySide6.QtGui import QGuiApplication, QImage, QMouseEvent, QOffscreenSurface, QOpenGLContext, QPainter, QWheelEvent
from PySide6.QtWidgets import (
    QComboBox,
    QDoubleSpinBox,
    QHBoxLayout,
    QLabel,
    QPushButton,
    QSizePolicy,
    QSlider,
    QVBoxLayout,
    QWidget,
)

from nodeibl.datatypes import Cube, Image

from . import preview
from .display_gl import ViewParams
from .ocio_view import OcioView

ORBIT_DEG_PER_PX = 0.4
_orbit_ids = itertools.count(1)


def gl_available() -> bool:
    """Can Qt make an OpenGL 3.3 context here? (No on the offscreen platform.)"""
    if os.environ.get("NODEIBL_NO_GL_VIEWPORT"):
        return False
    if QGuiApplication.platformName() in ("offscreen", "minimal", "vnc"):
        return False
    ctx = QOpenGLContext()
    if not ctx.create():
        return False
    surface = QOffscreenSurface()
    surface.create()
    ok = ctx.makeCurrent(surface)
    fmt = ctx.format()
    if ok:
        ctx.doneCurrent()
    return ok and (fmt.majorVersion(), fmt.minorVersion()) >= (3, 3)


class CanvasMixin:
    """Interaction shared by both canvases: pan/zoom, skybox look, camera orbit."""

    def _init_canvas(self, viewport: Viewport) -> None:
        self.vp = viewport
        self.params = ViewParams()
        self.kind: str | None = None
        self.cube_latlong = False
        self.size_px: tuple[int, int] = (0, 0)  # displayed image size (lat-long for cubes)
        self._drag: tuple[Qt.MouseButton, QPointF, Any] | None = None
        self._fit_pending = True
        self.last_pos: QPointF | None = None  # where the mouse last was: the readout follows the image there
        self.setMouseTracking(True)
        self.setFocusPolicy(Qt.FocusPolicy.ClickFocus)
        self.setMinimumSize(200, 150)

    # ------------------------------------------------------------------------------ view state
    def fit(self) -> None:
        w, h = self.size_px
        if not w or not h:
            return
        dpr = self.devicePixelRatioF()
        vw, vh = self.width() * dpr, self.height() * dpr
        s = min(vw / w, vh / h) * 0.96
        self.params.scale = s
        self.params.offset = ((vw - w * s) / 2, (vh - h * s) / 2)
        self._fit_pending = False
        self.update()

    def image_pos(self, pos: QPointF) -> tuple[float, float]:
        dpr = self.devicePixelRatioF()
        return ((pos.x() * dpr - self.params.offset[0]) / self.params.scale,
                (pos.y() * dpr - self.params.offset[1]) / self.params.scale)

    def zoom_at(self, pos: QPointF, factor: float) -> None:
        dpr = self.devicePixelRatioF()
        px, py = pos.x() * dpr, pos.y() * dpr
        s0 = self.params.scale
        s1 = min(max(s0 * factor, 0.02), 64.0)
        ox, oy = self.params.offset
        self.params.scale = s1
        self.params.offset = (px - (px - ox) * s1 / s0, py - (py - oy) * s1 / s0)
        self.update()

    def resizeEvent(self, event: Any) -> None:
        super().resizeEvent(event)
        if self._fit_pending or self.kind is not None:
            self.fit()

    # ------------------------------------------------------------------------------ mouse
    def _skybox(self) -> bool:
        return self.kind == "cube" and not self.cube_latlong and self.vp.gl

    def mousePressEvent(self, event: QMouseEvent) -> None:
        start = None
        if (event.button() == Qt.MouseButton.LeftButton and self.params.wipe is not None
                and event.modifiers() & Qt.KeyboardModifier.ControlModifier):
            self._drag = (event.button(), event.position(), "wipe")
            self._move_wipe(event.position())
            event.accept()
            return
        if event.button() == Qt.MouseButton.LeftButton and self.vp.camera_node and not self._skybox():
            start = (self.vp.camera_values(), ("orbit", next(_orbit_ids)))
        elif (event.button() == Qt.MouseButton.LeftButton and self._skybox() and self.vp.env_node
              and event.modifiers() & Qt.KeyboardModifier.ShiftModifier):
            start = (self.vp.environment_rotation(), ("turn", next(_orbit_ids)))
        self._drag = (event.button(), event.position(), start)
        event.accept()

    def _move_wipe(self, pos: QPointF) -> None:
        x, _y = self.image_pos(pos)
        self.params.wipe = min(max(x, 0.0), float(self.size_px[0]))
        self.refresh()

    def mouseMoveEvent(self, event: QMouseEvent) -> None:
        self.last_pos = event.position()
        if self._drag is None:
            self.vp.update_readout()
            return
        if self._drag[2] == "wipe":
            self._move_wipe(event.position())
            return
        button, last, start = self._drag
        pos = event.position()
        d = pos - last
        if button == Qt.MouseButton.LeftButton and start is not None:
            values, key = start
            total = pos - self._drag[1]
            if key[0] == "turn":
                self.vp.turn_environment(values, total.x(), total.y(), key)
            else:
                self.vp.orbit(values, total.x(), total.y(), key)
            return  # keep the press point: orbit is relative to where the drag started
        if button == Qt.MouseButton.LeftButton and self._skybox():
            self.params.look_yaw -= d.x() * self.params.fov / max(self.height(), 1)
            self.params.look_pitch = min(89.0, max(-89.0, self.params.look_pitch + d.y() * self.params.fov
                                                   / max(self.height(), 1)))
        else:
            dpr = self.devicePixelRatioF()
            ox, oy = self.params.offset
            self.params.offset = (ox + d.x() * dpr, oy + d.y() * dpr)
        self._drag = (button, pos, start)
        self.update()

    def mouseReleaseEvent(self, event: QMouseEvent) -> None:
        self._drag = None
        event.accept()

    def wheelEvent(self, event: QWheelEvent) -> None:
        steps = event.angleDelta().y() / 120.0
        if self.vp.camera_node and not event.modifiers() & Qt.KeyboardModifier.ControlModifier:
            self.vp.dolly(steps)
        elif self._skybox():
            self.params.fov = min(120.0, max(10.0, self.params.fov * 0.9 ** steps))
            self.update()
        else:
            self.zoom_at(event.position(), 1.2 ** steps)
        event.accept()

    def mouseDoubleClickEvent(self, event: QMouseEvent) -> None:
        self.fit()


class RasterCanvas(CanvasMixin, QWidget):
    """No-GL fallback: the numpy display transform painted with QPainter (cubes as lat-long)."""

    def __init__(self, viewport: Viewport) -> None:
        QWidget.__init__(self, viewport)
        self._init_canvas(viewport)
        self.rgb: np.ndarray | None = None
        self.alpha: np.ndarray | None = None
        self.rgb_b: np.ndarray | None = None
        self.alpha_b: np.ndarray | None = None
        self.encoded = self.encoded_b = False
        self.proxy = 1.0  # full-frame pixels per shown pixel (> 1 for a drag-time proxy)
        self.qimage: QImage | None = None

    def show_array(self, kind: str | None, rgb: np.ndarray | None, faces: np.ndarray | None,
                   alpha: np.ndarray | None = None, encoded: bool = False,
                   proxy: tuple[int, int] | None = None) -> None:
        self.kind, self.encoded = kind, encoded
        self.proxy = proxy[0] / rgb.shape[1] if proxy and rgb is not None else 1.0
        if kind == "cube" and faces is not None:
            from nodeibl.algo.cubemap import cube_to_latlong

            f = faces[..., :3] if faces.shape[3] >= 3 else np.repeat(faces[..., :1], 3, 3)
            rgb = cube_to_latlong(f, 2 * faces.shape[1]).astype(np.float32)  # the readout's 2N x N
        self.rgb, self.alpha = rgb, alpha
        new_size = (0, 0) if rgb is None else (proxy or (rgb.shape[1], rgb.shape[0]))
        if new_size != self.size_px:
            self._fit_pending = True
        self.size_px = new_size
        self.refresh()
        if self._fit_pending:
            self.fit()

    def set_cube_mode(self, latlong: bool) -> None:
        self.cube_latlong = latlong

    def show_b(self, rgb: np.ndarray | None, alpha: np.ndarray | None = None, encoded: bool = False,
               faces: np.ndarray | None = None) -> None:
        if faces is not None:  # a cube B is wiped in its lat-long view, like A
            from nodeibl.algo.cubemap import cube_to_latlong

            f = faces[..., :3] if faces.shape[3] >= 3 else np.repeat(faces[..., :1], 3, 3)
            rgb = cube_to_latlong(f, 2 * faces.shape[1]).astype(np.float32)
        self.rgb_b, self.alpha_b, self.encoded_b = rgb, alpha, encoded
        self.refresh()

    def display_array(self) -> np.ndarray:
        """What this canvas shows, in image pixels: the display transform of A, and B right of the
        wipe line (B resampled onto A's pixels, as the shader does)."""
        v = self.params
        out = preview.display(self.rgb, v.exposure, v.gamma, v.channel, v.false_colour, self.alpha, self.encoded)
        if v.wipe is not None and self.rgb_b is not None and self.kind in ("image", "cube"):
            h, w = out.shape[:2]
            hb, wb = self.rgb_b.shape[:2]
            ys = np.minimum(((np.arange(h) + 0.5) * hb / h).astype(int), hb - 1)
            xs = np.minimum(((np.arange(w) + 0.5) * wb / w).astype(int), wb - 1)
            alpha_b = self.alpha_b[ys][:, xs] if self.alpha_b is not None else None
            b = preview.display(self.rgb_b[ys][:, xs], v.exposure, v.gamma, v.channel, v.false_colour, alpha_b,
                                self.encoded_b)
            cut = int(np.clip(np.ceil(v.wipe / self.proxy - 0.5), 0, w))  # the line is in full-frame pixels
            out = out.copy()
            out[:, cut:] = b[:, cut:]
            if 0 <= cut < w:
                out[:, cut] = (255, 204, 51)
        return out

    def refresh(self) -> None:
        if self.rgb is None:
            self.qimage = None
        else:
            a = np.ascontiguousarray(self.display_array())
            h, w = a.shape[:2]
            self.qimage = QImage(a.data, w, h, 3 * w, QImage.Format.Format_RGB888).copy()
        self.update()

    def paintEvent(self, event: Any) -> None:
        p = QPainter(self)
        p.fillRect(self.rect(), Qt.GlobalColor.darkGray)
        if self.qimage is not None:
            dpr = self.devicePixelRatioF()
            s = self.params.scale * self.proxy / dpr
            p.setRenderHint(QPainter.RenderHint.SmoothPixmapTransform, self.params.scale < 3)
            p.translate(self.params.offset[0] / dpr, self.params.offset[1] / dpr)
            p.scale(s, s)
            p.drawImage(0, 0, self.qimage)
        p.end()


def _make_gl_canvas(viewport: Viewport) -> QWidget:
    from PySide6.QtOpenGLWidgets import QOpenGLWidget

    from .display_gl import DisplayRenderer

    class GLCanvas(CanvasMixin, QOpenGLWidget):
        """moderngl on Qt's context; uploads happen in paintGL, where the context is current."""

        def __init__(self, vp: Viewport) -> None:
            QOpenGLWidget.__init__(self, vp)
            self._init_canvas(vp)
            self.renderer: DisplayRenderer | None = None
            self._pending: tuple[str | None, Any, Any, Any, bool] | None = None
            self._pending_b: tuple[Any, Any, bool, Any] | None = None
            self.frames = 0
            self.gl_error: str | None = None

        def show_array(self, kind: str | None, rgb: np.ndarray | None, faces: np.ndarray | None,
                       alpha: np.ndarray | None = None, encoded: bool = False,
                       proxy: tuple[int, int] | None = None) -> None:
            self.kind = kind
            self._pending = (kind, rgb, faces, alpha, encoded)
            if kind == "image" and rgb is not None:
                new_size = proxy or (rgb.shape[1], rgb.shape[0])  # a proxy fills the full frame
            elif kind == "cube" and faces is not None:
                new_size = (2 * faces.shape[1], faces.shape[1])
            else:
                new_size = (0, 0)
            if new_size != self.size_px:
                self._fit_pending = True
            self.size_px = new_size
            if self._fit_pending:
                self.fit()
            self.update()

        def set_cube_mode(self, latlong: bool) -> None:
            self.cube_latlong = latlong
            if self.renderer is not None:
                self.renderer.set_cube_mode(latlong)
            self.update()

        def show_b(self, rgb: np.ndarray | None, alpha: np.ndarray | None = None, encoded: bool = False,
                   faces: np.ndarray | None = None) -> None:
            self._pending_b = (rgb, alpha, encoded, faces)
            self.update()

        def refresh(self) -> None:
            self.update()

        def initializeGL(self) -> None:
            import moderngl

            try:
                self.mgl = moderngl.create_context()
                self.renderer = DisplayRenderer(self.mgl)
            except Exception as exc:  # noqa: BLE001 - shown in the viewer's info line
                self.gl_error = f"viewport GL failed: {exc}"
                self.vp.info.setText(self.gl_error)

        def paintGL(self) -> None:
            if self.renderer is None:
                return
            fbo = self.mgl.detect_framebuffer(self.defaultFramebufferObject())
            fbo.use()
            if self._pending_b is not None:
                rgb_b, alpha_b, enc_b, faces_b = self._pending_b
                self.renderer.set_image_b(rgb_b, alpha_b, enc_b)
                self.renderer.set_cube_b(faces_b)
                self._pending_b = None
            if self._pending is not None:
                kind, rgb, faces, alpha, encoded = self._pending
                self._pending = None
                if kind == "image" and rgb is not None:
                    self.renderer.set_image(rgb, alpha, encoded)
                elif kind == "cube" and faces is not None:
                    self.renderer.set_cube(faces, self.cube_latlong)
                else:
                    self.renderer.clear()
            dpr = self.devicePixelRatioF()
            virtual = (float(self.size_px[0]), float(self.size_px[1])) if self.kind == "image" else None
            self.renderer.draw((int(self.width() * dpr), int(self.height() * dpr)), self.params, virtual)
            self.frames += 1
            self.vp.framePainted.emit()

    return GLCanvas(viewport)


def _extent(value: Any) -> tuple[int, int]:
    """The viewer's image size of a value: an image's, or a cube's 2N x N lat-long."""
    return (value.width, value.height) if isinstance(value, Image) else (2 * value.size, value.size)


class Viewport(QWidget):
    """Viewer panel, as a compositor's: a toolbar (exposure, gamma, channel, false colour, A/B wipe,
    a slot for display/view menus, cube mode, fit) over the canvas, and a readout line that follows
    the image under the mouse. Keys on the canvas: R G B A L isolate a channel (again: all), W wipe."""

    cameraEdited = Signal(str, dict, object)  # node id, {param: value}, merge key
    framePainted = Signal()
    shown = Signal()  # a new value is on screen (or in the pending GL upload)
    wipeToggled = Signal(bool)

    def __init__(self, parent: QWidget | None = None, use_gl: bool | None = None) -> None:
        super().__init__(parent)
        self.gl = gl_available() if use_gl is None else use_gl
        self.value: Any = None
        self.node_id: str | None = None
        self.value_b: Any = None
        self.node_b: str | None = None
        self.proxy = 1
        self.camera_node: str | None = None
        self.camera_specs: dict[str, Any] = {}
        self._camera_getter: Any = None
        self.env_node: str | None = None  # the node whose `rotation` a Shift-drag on the skybox turns
        self._env_getter: Any = None
        bar = QHBoxLayout()
        bar.setContentsMargins(4, 2, 4, 2)
        self.title = QLabel("no node viewed")
        self.title.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Preferred)
        bar.addWidget(self.title, 1)
        bar.addSpacing(10)
        bar.addWidget(QLabel("exposure"))
        self.exposure_slider = QSlider(Qt.Orientation.Horizontal)
        self.exposure_slider.setRange(-100, 100)
        self.exposure_slider.setFixedWidth(110)
        self.exposure = QDoubleSpinBox()
        self.exposure.setRange(-10.0, 10.0)
        self.exposure.setSingleStep(0.1)
        self.exposure.setDecimals(1)
        self.exposure.setToolTip("display exposure in stops (the graph is not changed)")
        self.exposure_slider.valueChanged.connect(lambda v: self.exposure.setValue(v / 10.0))
        self.exposure.valueChanged.connect(self._exposure_changed)
        bar.addWidget(self.exposure_slider)
        bar.addWidget(self.exposure)
        bar.addWidget(QLabel("gamma"))
        self.gamma = QDoubleSpinBox()
        self.gamma.setRange(0.2, 5.0)
        self.gamma.setSingleStep(0.1)
        self.gamma.setValue(1.0)
        self.gamma.setToolTip("viewer gamma, applied after exposure (display only)")
        self.gamma.valueChanged.connect(lambda v: self._set_view(gamma=float(v)))
        bar.addWidget(self.gamma)
        self.channel = QComboBox()
        self.channel.addItems(list(preview.CHANNELS))
        self.channel.setToolTip("channel isolation (keys R G B A L on the viewer)")
        self.channel.currentTextChanged.connect(lambda t: self._set_view(channel=t))
        bar.addWidget(self.channel)
        self.false_colour = QPushButton("false colour")
        self.false_colour.setCheckable(True)
        self.false_colour.setToolTip("luminance in stops around middle grey: dark blue -6 EV … white +6 EV")
        self.false_colour.toggled.connect(lambda on: self._set_view(false_colour=bool(on)))
        bar.addWidget(self.false_colour)
        self.wipe = QPushButton("A/B wipe")
        self.wipe.setCheckable(True)
        self.wipe.setToolTip("compare with viewer slot B (the node viewed before, W); Ctrl+drag moves the line")
        self.wipe.toggled.connect(self._wipe_toggled)
        bar.addWidget(self.wipe)
        self.display_slot = QHBoxLayout()  # hook: display/view menus (e.g. OCIO) go here
        self.display_slot.setContentsMargins(0, 0, 0, 0)
        bar.addLayout(self.display_slot)
        self.ocio_view = OcioView()  # OpenColorIO display / view menu
        self.ocio_view.changed.connect(lambda: self.show_value(self.node_id, self.value))
        self.display_slot.addWidget(self.ocio_view)
        self.cube_mode = QComboBox()
        self.cube_mode.addItems(["skybox", "lat-long"] if self.gl else ["lat-long"])
        self.cube_mode.setToolTip("how a cubemap is shown")
        self.cube_mode.currentTextChanged.connect(self._cube_mode_changed)
        bar.addWidget(self.cube_mode)
        fit = QPushButton("fit")
        fit.clicked.connect(lambda: self.canvas.fit())
        bar.addWidget(fit)
        for toggle in (self.false_colour, self.wipe):  # on must look on
            toggle.setStyleSheet("QPushButton:checked { background-color: #3d6a8a; color: white; }")
        self.canvas = _make_gl_canvas(self) if self.gl else RasterCanvas(self)
        self.canvas.set_cube_mode(not self.gl)
        self.canvas.installEventFilter(self)
        self.info = QLabel("")
        self.info.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.slots_label = QLabel("")
        self.slots_label.setToolTip("viewer slots: 1–9 in the node editor keeps/shows a node")
        foot = QHBoxLayout()
        foot.setContentsMargins(4, 0, 4, 0)
        foot.addWidget(self.info, 1)
        foot.addWidget(self.slots_label)
        lay = QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.setSpacing(0)
        lay.addLayout(bar)
        lay.addWidget(self.canvas, 1)
        lay.addLayout(foot)

    def describe(self) -> str:
        """'OpenGL <renderer>, N frames' or 'raster fallback' (printed by screenshot mode)."""
        mgl = getattr(self.canvas, "mgl", None)
        if mgl is None:
            return "raster fallback" + (f" ({self.canvas.gl_error})" if getattr(self.canvas, "gl_error", None) else "")
        return f"OpenGL {mgl.info.get('GL_RENDERER', '?')}, {self.canvas.frames} frame(s)"

    # ------------------------------------------------------------------------------ content
    def set_camera(self, node_id: str | None, specs: dict[str, Any], getter: Any) -> None:
        """The camera node the mouse orbits (None: plain image navigation)."""
        self.camera_node, self.camera_specs, self._camera_getter = node_id, specs, getter

    def camera_values(self) -> dict[str, float]:
        return dict(self._camera_getter()) if self._camera_getter else {}

    def show_value(self, node_id: str | None, value: Any, note: str = "", node_b: str | None = None,
                   value_b: Any = None, proxy: tuple[int, int] | None = None) -> None:
        """Show `value` (A) and keep `value_b` (B) for the wipe; the readout re-reads the new pixels.
        `proxy`: `value` is a drag-time result standing for an image of that full size (w, h)."""
        self.node_id, self.value = node_id, value
        self.proxy = round(proxy[0] / value.width) if proxy and isinstance(value, Image) else 1
        self.node_b, self.value_b = node_b, value_b
        kind = preview.display_kind(value)
        if kind and self.ocio_view.present(self.canvas, value, self.exposure.value()):
            pass
        elif kind == "image":
            rgb, encoded = preview.image_display(value)
            self.canvas.show_array("image", rgb, None, preview.image_alpha(value), encoded, proxy)
        elif kind == "cube":
            self.canvas.show_array("cube", None, value.faces)
        else:
            self.canvas.show_array(None, None, None)
        if preview.display_kind(value_b) == "image" and kind == "image":
            rgb_b, enc_b = preview.image_display(value_b)
            self.canvas.show_b(rgb_b, preview.image_alpha(value_b), enc_b)
        elif preview.display_kind(value_b) == "cube" and kind == "cube":
            self.canvas.show_b(None, faces=value_b.faces)
        else:
            self.canvas.show_b(None)
        w = self.canvas.size_px[0]
        if self.wipe.isChecked() and not 0 < (self.canvas.params.wipe or 0) < w:
            self.canvas.params.wipe = w / 2.0  # a new image: the line starts in its middle
            self.canvas.refresh()
        what = preview.summary(value) if value is not None else (note or "nothing to show")
        cam = f" · drag: orbit '{self.camera_node}', wheel: distance" if self.camera_node else ""
        same = node_b is not None and preview.display_kind(value_b) == kind
        wipe = (f" · B: {node_b}" if same else f" · B: {node_b} is not {'an' if kind == 'image' else 'a'} {kind}"
                ) if self.wipe.isChecked() and node_b else ""
        px = f" · proxy 1/{self.proxy} while dragging" if self.proxy > 1 else ""
        self.title.setText((f"{node_id}: {what}" if node_id else what) + px + wipe + cam)
        self.update_readout()
        self.shown.emit()

    def set_slots(self, slots: dict[int, str]) -> None:
        self.slots_label.setText("  ".join(f"{k}:{v}" for k, v in sorted(slots.items())))

    def _set_view(self, **changes: Any) -> None:
        for k, v in changes.items():
            setattr(self.canvas.params, k, v)
        self.canvas.refresh()

    def set_channel(self, channel: str) -> None:
        """Isolate a channel; asking for the one already shown goes back to all (Nuke's toggle)."""
        self.channel.setCurrentText("rgb" if self.channel.currentText() == channel else channel)

    def _wipe_toggled(self, on: bool) -> None:
        self.canvas.params.wipe = (self.canvas.size_px[0] / 2.0) if on else None
        self.canvas.refresh()
        self.wipeToggled.emit(on)

    def _cube_mode_changed(self, text: str) -> None:
        self.canvas.set_cube_mode(text == "lat-long")
        self.update_readout()

    def _exposure_changed(self, v: float) -> None:
        self.exposure_slider.blockSignals(True)
        self.exposure_slider.setValue(round(v * 10))
        self.exposure_slider.blockSignals(False)
        self.canvas.params.exposure = float(v)
        if self.ocio_view.selection() is not None:
            self.show_value(self.node_id, self.value)
        self.canvas.refresh()

    def eventFilter(self, obj: Any, event: Any) -> bool:
        if obj is self.canvas and event.type() == QEvent.Type.KeyPress and not event.modifiers():
            keys = {Qt.Key.Key_R: "r", Qt.Key.Key_G: "g", Qt.Key.Key_B: "b", Qt.Key.Key_A: "a",
                    Qt.Key.Key_L: "luminance"}
            if event.key() in keys:
                self.set_channel(keys[event.key()])
                return True
            if event.key() == Qt.Key.Key_W:
                self.wipe.toggle()
                return True
        return super().eventFilter(obj, event)

    # ------------------------------------------------------------------------------ readout
    def readout(self) -> str:
        """What is under the mouse: position and linear values of A, or of B right of the wipe line;
        for a cube in the skybox, the direction and the texel seen there."""
        pos = self.canvas.last_pos
        if pos is None or self.value is None:
            return ""
        x, y = self.canvas.image_pos(pos)  # canvas image pixels: where the wipe line is
        wipe = self.canvas.params.wipe
        b_side = wipe is not None and x >= wipe and type(self.value_b) is type(self.value)
        if isinstance(self.value, Cube) and self.canvas._skybox():
            d = preview.skybox_direction(self.canvas.params, pos.x(), pos.y(), max(self.canvas.width(), 1),
                                         max(self.canvas.height(), 1))
            cube, tag = (self.value_b, "B ") if b_side else (self.value, "")  # the shader's `right` test
            px = preview.cube_texel(cube, d)
            return f"{tag}dir ({d[0]:+.3f}, {d[1]:+.3f}, {d[2]:+.3f})  " + "  ".join(f"{v:.4g}" for v in px)
        value, tag = self.value, ""
        sx, sy = self.canvas.size_px
        if self.proxy > 1:
            tag = f"proxy 1/{self.proxy} "
        if b_side:  # B is drawn over A's whole frame, whatever its own size
            value, tag = self.value_b, "B "
        vw, vh = _extent(value)
        if (sx, sy) != (vw, vh):  # a drag-time proxy, an OCIO view of a shrunk copy, a B of another size
            x, y = x * vw / max(sx, 1), y * vh / max(sy, 1)
        px = preview.pixel_under(value, x, y)
        if px is None:
            return ""
        return f"{tag}({int(x)}, {int(y)})  " + "  ".join(f"{v:.4g}" for v in px)

    def update_readout(self) -> None:
        self.info.setText(self.readout())

    # ------------------------------------------------------------------------------ camera
    def _clamp(self, name: str, v: float) -> float:
        spec = self.camera_specs.get(name)
        if spec is not None:
            if spec.min is not None:
                v = max(v, spec.min)
            if spec.max is not None:
                v = min(v, spec.max)
        return v

    def orbit(self, start: dict[str, float], dx: float, dy: float, key: Any) -> None:
        if not self.camera_node or "yaw" not in start:
            return
        yaw = start["yaw"] - dx * ORBIT_DEG_PER_PX
        spec = self.camera_specs.get("yaw")
        if spec is not None and spec.min is not None and spec.max is not None and spec.max - spec.min >= 360:
            yaw = (yaw - spec.min) % 360.0 + spec.min
        values = {"yaw": round(self._clamp("yaw", yaw), 3),
                  "pitch": round(self._clamp("pitch", min(89.0, max(-89.0, start["pitch"] + dy * ORBIT_DEG_PER_PX))),
                                 3)}
        self.cameraEdited.emit(self.camera_node, values, key)

    def set_environment(self, node_id: str | None, getter: Any) -> None:
        """The node with a `rotation` [yaw, pitch, roll] param that a Shift-drag on the skybox edits."""
        self.env_node, self._env_getter = node_id, getter

    def environment_rotation(self) -> list[float]:
        return list(self._env_getter()) if self._env_getter else [0.0, 0.0, 0.0]

    def turn_environment(self, start: list[float], dx: float, dy: float, key: Any) -> None:
        """Drag right: what is in front moves right (yaw -), drag down: it moves down (pitch -)."""
        if not self.env_node or len(start) != 3:
            return
        yaw = (start[0] - dx * ORBIT_DEG_PER_PX + 180.0) % 360.0 - 180.0
        pitch = min(90.0, max(-90.0, start[1] - dy * ORBIT_DEG_PER_PX))
        self.cameraEdited.emit(self.env_node, {"rotation": [round(yaw, 3), round(pitch, 3), float(start[2])]}, key)

    def dolly(self, steps: float) -> None:
        if not self.camera_node:
            return
        d = self.camera_values().get("distance")
        if d is None:
            return
        self.cameraEdited.emit(self.camera_node, {"distance": round(self._clamp("distance", d * 0.9 ** steps), 4)},
                               ("dolly", self.camera_node))

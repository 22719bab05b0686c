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
from PySide6.QtCore import QPointF, Qt, Signal
from PySide6.QtGui import QGuiApplication, QImage, QMouseEvent, QOffscreenSurface, QOpenGLContext, QPainter, QWheelEvent
from PySide6.QtWidgets import (
    QComboBox,
    QDoubleSpinBox,
    QHBoxLayout,
    QLabel,
    QPushButton,
    QSlider,
    QVBoxLayout,
    QWidget,
)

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
        self.setMouseTracking(True)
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
        if event.button() == Qt.MouseButton.LeftButton and self.vp.camera_node and not self._skybox():
            start = (self.vp.camera_values(), ("orbit", next(_orbit_ids)))
        elif (event.button() == Qt.MouseButton.LeftButton and self._skybox() and self.vp.env_node
              and event.modifiers() & Qt.KeyboardModifier.ShiftModifier):
            start = (self.vp.environment_rotation(), ("turn", next(_orbit_ids)))
        self._drag = (event.button(), event.position(), start)
        event.accept()

    def mouseMoveEvent(self, event: QMouseEvent) -> None:
        if self._drag is None:
            x, y = self.image_pos(event.position())
            self.vp.show_pixel(x, y)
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
        self.qimage: QImage | None = None

    def show_array(self, kind: str | None, rgb: np.ndarray | None, faces: np.ndarray | None) -> None:
        self.kind = kind
        if kind == "cube" and faces is not None:
            from nodeibl.algo.cubemap import cube_to_latlong

            f = faces[..., :3] if faces.shape[3] >= 3 else np.repeat(faces[..., :1], 3, 3)
            rgb = cube_to_latlong(f, min(4 * faces.shape[1], 1024)).astype(np.float32)
        self.rgb = rgb
        new_size = (0, 0) if rgb is None else (rgb.shape[1], rgb.shape[0])
        if new_size != self.size_px:
            self._fit_pending = True
        self.size_px = new_size
        self.refresh()
        if self._fit_pending:
            self.fit()

    def set_cube_mode(self, latlong: bool) -> None:
        self.cube_latlong = latlong

    def refresh(self) -> None:
        if self.rgb is None:
            self.qimage = None
        else:
            a = np.ascontiguousarray(preview.to_srgb8(self.rgb, self.params.exposure))
            h, w = a.shape[:2]
            self.qimage = QImage(a.data, w, h, 3 * w, QImage.Format.Format_RGB888).copy()
        self.update()

    def paintEvent(self, event: Any) -> None:
        p = QPainter(self)
        p.fillRect(self.rect(), Qt.GlobalColor.darkGray)
        if self.qimage is not None:
            dpr = self.devicePixelRatioF()
            s = self.params.scale / dpr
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
            self._pending: tuple[str | None, Any, Any] | None = None
            self.frames = 0
            self.gl_error: str | None = None

        def show_array(self, kind: str | None, rgb: np.ndarray | None, faces: np.ndarray | None) -> None:
            self.kind = kind
            self._pending = (kind, rgb, faces)
            if kind == "image" and rgb is not None:
                new_size = (rgb.shape[1], rgb.shape[0])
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
            if self._pending is not None:
                kind, rgb, faces = self._pending
                self._pending = None
                if kind == "image" and rgb is not None:
                    self.renderer.set_image(rgb)
                elif kind == "cube" and faces is not None:
                    self.renderer.set_cube(faces, self.cube_latlong)
                else:
                    self.renderer.clear()
            dpr = self.devicePixelRatioF()
            self.renderer.draw((int(self.width() * dpr), int(self.height() * dpr)), self.params)
            self.frames += 1
            self.vp.framePainted.emit()

    return GLCanvas(viewport)


class Viewport(QWidget):
    """Viewer panel: a toolbar (exposure, cube mode, fit) over the canvas and an info line."""

    cameraEdited = Signal(str, dict, object)  # node id, {param: value}, merge key
    framePainted = Signal()
    shown = Signal()  # a new value is on screen (or in the pending GL upload)

    def __init__(self, parent: QWidget | None = None, use_gl: bool | None = None) -> None:
        super().__init__(parent)
        self.gl = gl_available() if use_gl is None else use_gl
        self.value: Any = None
        self.node_id: str | None = None
        self.camera_node: str | None = None
        self.camera_specs: dict[str, Any] = {}
        self._camera_getter: Any = None
        self.env_node: str | None = None  # the node whose `rotation` a Shift-drag on the skybox turns
        self._env_getter: Any = None
        bar = QHBoxLayout()
        bar.setContentsMargins(4, 2, 4, 2)
        self.title = QLabel("no node viewed")
        bar.addWidget(self.title, 1)
        bar.addWidget(QLabel("exposure"))
        self.exposure_slider = QSlider(Qt.Orientation.Horizontal)
        self.exposure_slider.setRange(-100, 100)
        self.exposure_slider.setFixedWidth(140)
        self.exposure = QDoubleSpinBox()
        self.exposure.setRange(-10.0, 10.0)
        self.exposure.setSingleStep(0.1)
        self.exposure.setDecimals(1)
        self.exposure_slider.valueChanged.connect(lambda v: self.exposure.setValue(v / 10.0))
        self.exposure.valueChanged.connect(self._exposure_changed)
        bar.addWidget(self.exposure_slider)
        bar.addWidget(self.exposure)
        self.cube_mode = QComboBox()
        self.cube_mode.addItems(["skybox", "lat-long"] if self.gl else ["lat-long"])
        self.cube_mode.setToolTip("how a cubemap is shown")
        self.cube_mode.currentTextChanged.connect(lambda t: self.canvas.set_cube_mode(t == "lat-long"))
        bar.addWidget(self.cube_mode)
        self.ocio_view = OcioView()  # display / view menu (issue 16)
        self.ocio_view.changed.connect(lambda: self.show_value(self.node_id, self.value))
        bar.addWidget(self.ocio_view)
        fit = QPushButton("fit")
        fit.clicked.connect(lambda: self.canvas.fit())
        bar.addWidget(fit)
        self.canvas = _make_gl_canvas(self) if self.gl else RasterCanvas(self)
        self.canvas.set_cube_mode(not self.gl)
        self.info = QLabel("")
        self.info.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        lay = QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.setSpacing(0)
        lay.addLayout(bar)
        lay.addWidget(self.canvas, 1)
        lay.addWidget(self.info)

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

    def show_value(self, node_id: str | None, value: Any, note: str = "") -> None:
        self.node_id, self.value = node_id, value
        kind = preview.display_kind(value)
        if kind and self.ocio_view.present(self.canvas, value, self.exposure.value()):
            pass
        elif kind == "image":
            self.canvas.show_array("image", preview.image_rgb(value), None)
        elif kind == "cube":
            self.canvas.show_array("cube", None, value.faces)
        else:
            self.canvas.show_array(None, None, None)
        what = preview.summary(value) if value is not None else (note or "nothing to show")
        cam = f" · drag: orbit '{self.camera_node}', wheel: distance" if self.camera_node else ""
        self.title.setText(f"{node_id}: {what}{cam}" if node_id else what)
        self.shown.emit()

    def _exposure_changed(self, v: float) -> None:
        self.exposure_slider.blockSignals(True)
        self.exposure_slider.setValue(round(v * 10))
        self.exposure_slider.blockSignals(False)
        self.canvas.params.exposure = float(v)
        if self.ocio_view.selection() is not None:
            self.show_value(self.node_id, self.value)
        self.canvas.refresh()

    def show_pixel(self, x: float, y: float) -> None:
        px = preview.pixel_under(self.value, x * self.ocio_view.step, y * self.ocio_view.step)
        if px is not None:
            self.info.setText(f"({int(x)}, {int(y)})  " + "  ".join(f"{v:.4g}" for v in px))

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

"""The viewer's canvases: a QOpenGLWidget drawing with moderngl when OpenGL is available, else a raster
widget drawing the same numpy display transform (offscreen tests, machines without GL). Both share
`CanvasMixin`'s pan/zoom/orbit/wipe gestures; the `Viewport` (ui/viewport.py) owns the toolbar.
"""

from __future__ import annotations

import itertools
import os
from typing import Any

import numpy as np
from PySide6.QtCore import QPointF, Qt
from PySide6.QtGui import QGuiApplication, QImage, QMouseEvent, QOffscreenSurface, QOpenGLContext, QPainter, QWheelEvent
from PySide6.QtWidgets import QWidget

from nodeibl.color import as_rgb

from . import preview
from .display_gl import ViewParams
from .resolution import FIT_MARGIN

# The canvases' `viewport` is the owning ui.viewport.Viewport (not imported: it imports this module).
Viewport = Any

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
        s = min(vw / w, vh / h) * FIT_MARGIN
        self.params.scale = s
        self.params.offset = ((vw - w * s) / 2, (vh - h * s) / 2)
        self._fit_pending = False
        self.update()
        self.vp.zoom_changed()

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
        self.vp.zoom_changed()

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

            rgb = cube_to_latlong(as_rgb(faces), 2 * faces.shape[1]).astype(np.float32)  # the readout's 2N x N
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

            rgb = cube_to_latlong(as_rgb(faces), 2 * faces.shape[1]).astype(np.float32)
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


def make_gl_canvas(viewport: Viewport) -> QWidget:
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
            if self.renderer is not None:
                self.renderer.forget_big(rgb if kind == "image" else None)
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

"""The viewer: shows the viewed node's output. Images pan/zoom with a display exposure; cubes are a
skybox to look around or a lat-long; when the viewed node is (or comes from) a camera node — one with
`yaw`, `pitch` and `distance` params, like RenderToFBO — dragging orbits that camera by editing those
params through the undo stack, so what you see is what `nodeibl run` renders. In skybox mode a
Shift-drag turns the environment: it edits the `rotation` of the nearest node with one (CrossToCube).

The canvas (ui/canvas.py) is a QOpenGLWidget drawing with moderngl when OpenGL is available, else a
raster widget drawing the same numpy display transform (offscreen tests, machines without GL).
"""

from __future__ import annotations

from typing import Any

from PySide6.QtCore import QEvent, Qt, Signal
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

from . import preview, resolution
from .canvas import RasterCanvas, gl_available, make_gl_canvas
from .ocio_view import OcioView

ORBIT_DEG_PER_PX = 0.4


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
    resolutionWanted = Signal(int)  # a zoom needs the viewed node at another display factor (1: full)

    def __init__(self, parent: QWidget | None = None, use_gl: bool | None = None) -> None:
        super().__init__(parent)
        self.gl = gl_available() if use_gl is None else use_gl
        self.value: Any = None
        self.node_id: str | None = None
        self.value_b: Any = None
        self.node_b: str | None = None
        self.proxy = 1  # full-frame pixels per shown pixel (a drag proxy or a display resolution)
        self.display = False  # the value is at display resolution (ui.resolution), not a drag proxy
        self.scalable = False  # the viewed node can be evaluated at display resolution
        self._asked = 0  # the factor last asked for with resolutionWanted (0: none since the last value)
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
        self.canvas = make_gl_canvas(self) if self.gl else RasterCanvas(self)
        self.canvas.set_cube_mode(not self.gl)
        self.canvas.installEventFilter(self)
        self.info = QLabel("")
        self.info.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.slots_label = QLabel("")
        self.slots_label.setToolTip("viewer slots: 1–9 in the node editor keeps/shows a node")
        foot = QHBoxLayout()
        foot.setContentsMargins(4, 0, 4, 0)
        self.resolution = QLabel("")  # what resolution is shown, where the title has no room left
        self.resolution.setStyleSheet("color: #e0b050;")
        foot.addWidget(self.info, 1)
        foot.addWidget(self.resolution)
        foot.addSpacing(12)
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
                   value_b: Any = None, proxy: tuple[int, int] | None = None, display: bool = False,
                   scalable: bool = False) -> None:
        """Show `value` (A) and keep `value_b` (B) for the wipe; the readout re-reads the new pixels.
        `proxy`: `value` stands for an image of that full size (w, h): a drag-time proxy, or with
        `display` the viewed node at display resolution; `scalable`: zooming may ask for another."""
        self.node_id, self.value = node_id, value
        self.proxy = round(proxy[0] / value.width) if proxy and isinstance(value, Image) else 1
        self.display = display and self.proxy > 1
        self.scalable, self._asked = scalable, 0
        self.node_b, self.value_b = node_b, value_b
        kind = preview.display_kind(value)
        if not (kind and self.ocio_view.present(self.canvas, value, self.exposure.value())):
            self._show_a(kind, value, proxy)  # the built-in sRGB view (the OCIO view showed it otherwise)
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
        if self.proxy > 1 and proxy:
            what = f"image {proxy[0]}x{proxy[1]}x{value.channels}"  # the frame it stands for
        cam = f" · drag: orbit '{self.camera_node}', wheel: distance" if self.camera_node else ""
        same = node_b is not None and preview.display_kind(value_b) == kind
        wipe = (f" · B: {node_b}" if same else f" · B: {node_b} is not {'an' if kind == 'image' else 'a'} {kind}"
                ) if self.wipe.isChecked() and node_b else ""
        self.title.setText((f"{node_id}: {what}" if node_id else what) + self.resolution_label() + wipe + cam)
        full_at = "zoom in to 1:1 for full resolution" if self.display else "full resolution on release"
        self.resolution.setText(f"{self.resolution_label().strip(' ·')} · {full_at}" if self.proxy > 1 else "")
        self.update_readout()
        self.shown.emit()

    def resolution_label(self) -> str:
        """What resolution the viewer shows, for its title ('' at full resolution)."""
        if self.proxy <= 1 or not isinstance(self.value, Image):
            return ""
        size = f"{self.value.width}x{self.value.height}"
        if self.display:
            return f" · shown at 1/{self.proxy} ({size})"
        return f" · proxy 1/{self.proxy} while dragging"

    def zoom(self) -> resolution.Zoom:
        """The zoom a display resolution is chosen from (device pixels)."""
        c = self.canvas
        dpr = c.devicePixelRatioF()
        return resolution.Zoom(float(c.params.scale), (round(c.width() * dpr), round(c.height() * dpr)),
                               tuple(c.size_px))

    def wanted_factor(self) -> int:
        """The display factor the current zoom needs for the viewed image (1: full resolution)."""
        if not self.scalable or not isinstance(self.value, Image):
            return 1
        return resolution.factor_for(tuple(self.canvas.size_px), self.zoom())

    def zoom_changed(self) -> None:
        """The canvas zoomed, fitted or resized: ask for the viewed node again when what is shown is
        not at the resolution the new zoom needs (zoom in to 1:1: full; out: display resolution)."""
        if not self.scalable or not isinstance(self.value, Image):
            return
        want = self.wanted_factor()
        shown = self.proxy if self.display else 1
        if want != shown and want != self._asked and not (self.proxy > 1 and not self.display):
            self._asked = want
            self.resolutionWanted.emit(want)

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
    def _show_a(self, kind: str | None, value: Any, proxy: Any) -> None:
        if kind == "image":
            rgb, encoded = preview.image_display(value)
            self.canvas.show_array("image", rgb, None, preview.image_alpha(value), encoded, proxy)
        elif kind == "cube":
            self.canvas.show_array("cube", None, value.faces)
        else:
            self.canvas.show_array(None, None, None)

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
            tag = f"1/{self.proxy} " if self.display else f"proxy 1/{self.proxy} "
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

"""The viewer's OpenColorIO display/view menu (like Nuke's viewer process).

Why the CPU processor: OCIO display transforms are per-pixel, so the viewer transforms the shown
image (or each cube face) on the CPU and hands the canvas values that its own exposure + sRGB
stage turns back into exactly OCIO's display values: canvas_rgb = srgb_to_linear(ocio(x * 2^e)) / 2^e.
The canvas shaders stay untouched. Images above `MAX_PIXELS` (and faces above `MAX_FACE`) are
box-shrunk first, so a change of view or exposure stays interactive; `step` maps readouts back.
Display-referred images (tone mapper / DisplayTransform outputs) are shown as they are.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from PySide6.QtCore import Signal
from PySide6.QtWidgets import QComboBox

from nodeibl.algo import ocio
from nodeibl.color import as_rgb
from nodeibl.datatypes import Cube, Image
from nodeibl.io.images import srgb_to_linear

BUILTIN = "sRGB (built-in)"
MAX_PIXELS = 1_000_000
MAX_FACE = 256


def _shrink(a: np.ndarray, step: int) -> np.ndarray:
    """Box average by an integer `step` over the two axes before the channel axis."""
    if step <= 1:
        return a
    h, w = (a.shape[-3] // step) * step, (a.shape[-2] // step) * step
    a = a[..., :h, :w, :]
    s = a.reshape(*a.shape[:-3], h // step, step, w // step, step, a.shape[-1])
    return s.mean(axis=(-4, -2)).astype(np.float32)


def canvas_values(sel: ocio.Selection, rgb: np.ndarray, exposure: float) -> np.ndarray:
    """What to give the canvas so its exposure + sRGB stage shows OCIO's display values of `rgb`."""
    gain = np.float32(2.0 ** exposure)
    out = ocio.apply(sel, np.asarray(rgb, np.float32) * gain)
    return (srgb_to_linear(np.clip(out, 0.0, 1.0)) / gain).astype(np.float32)


def display_arrays(sel: ocio.Selection, value: Any, exposure: float
                   ) -> tuple[str, np.ndarray | None, np.ndarray | None, int] | None:
    """(kind, image rgb, cube faces, step) for the canvas, or None when OCIO does not apply."""
    if isinstance(value, Image) and not value.display_referred:
        step = int(np.ceil(np.sqrt(value.width * value.height / MAX_PIXELS)))
        return "image", canvas_values(sel, _shrink(value.rgb, step), exposure), None, max(step, 1)
    if isinstance(value, Cube):
        faces = as_rgb(value.faces)
        step = max(1, int(np.ceil(value.size / MAX_FACE)))
        return "cube", None, canvas_values(sel, _shrink(faces, step), exposure), step
    return None


class OcioView(QComboBox):
    """'sRGB (built-in)' plus every 'display / view' of the config ($OCIO or the built-in ACES one)."""

    changed = Signal()

    def __init__(self, config: str = "") -> None:
        super().__init__()
        self.step = 1
        self._items: dict[str, tuple[str, str]] = {}
        self.addItem(BUILTIN)
        try:
            ch = ocio.choices(config)
            self.config = ocio.config_name(config)
            for d in ch.displays:
                for v in ch.views[d]:
                    self._items[f"{d} / {v}"] = (d, v)
                    self.addItem(f"{d} / {v}")
            self.setToolTip(f"display / view of the OCIO config {self.config} (input: scene_linear)")
        except (ocio.OcioError, ImportError) as exc:
            self.config = ""
            self.setToolTip(f"OCIO unavailable: {exc}")
        # the names are long ("ACES 1.0 - SDR Video / Rec.1886 Rec.709 - Display"): a compact box on
        # the toolbar (it would push the viewer's title out), the full names in its popup
        self.setSizeAdjustPolicy(QComboBox.SizeAdjustPolicy.AdjustToMinimumContentsLengthWithIcon)
        self.setMinimumContentsLength(16)
        self.view().setMinimumWidth(self.view().sizeHintForColumn(0) + 24)
        self.currentTextChanged.connect(lambda _t: self.changed.emit())

    def selection(self) -> ocio.Selection | None:
        pick = self._items.get(self.currentText())
        return None if pick is None else ocio.resolve(self.config, pick[0], pick[1])

    def present(self, canvas: Any, value: Any, exposure: float) -> bool:
        """Show `value` through the chosen view; False when the built-in transform should draw it."""
        sel = self.selection()
        arrays = None if sel is None else display_arrays(sel, value, exposure)
        if arrays is None:
            self.step = 1
            return False
        kind, rgb, faces, self.step = arrays
        canvas.show_array(kind, rgb, faces)
        return True

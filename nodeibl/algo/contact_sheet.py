"""Put display-ready images side by side with a label under each (figures for docs, e.g. seed Figure 20).

Text is drawn with OpenImageIO's render_text (its bundled or the system's fonts), so no Qt is needed.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import OpenImageIO as oiio


def _rgb(img: np.ndarray) -> np.ndarray:
    a = np.asarray(img, dtype=np.float32)
    if a.ndim == 2:
        a = a[:, :, None]
    if a.shape[2] == 1:
        a = np.repeat(a, 3, axis=2)
    return a[:, :, :3]


def _label(text: str, width: int, height: int, size: int, color: Sequence[float]) -> np.ndarray:
    buf = oiio.ImageBuf(oiio.ImageSpec(width, height, 3, oiio.FLOAT))
    if text and not oiio.ImageBufAlgo.render_text(buf, max(2, size // 3), height - max(2, size // 3) - 2, text,
                                                  size, "", tuple(float(c) for c in color)):
        raise RuntimeError(f"cannot draw label {text!r}: {oiio.geterror()}")
    return buf.get_pixels(oiio.FLOAT).reshape(height, width, 3)


def contact_sheet(images: Sequence[tuple[str, np.ndarray]], gap: int = 8, font_size: int = 18,
                  background: Sequence[float] = (0.1, 0.1, 0.1), text_color: Sequence[float] = (1.0, 1.0, 1.0)
                  ) -> np.ndarray:
    """(label, image) pairs -> one (H, W, 3) float32 image: tiles top-aligned in a row, labels below.

    Images should already be display-encoded (e.g. Exposure with transform srgb) and share a scale.
    """
    if not images:
        raise ValueError("contact_sheet needs at least one image")
    tiles = [(label, _rgb(img)) for label, img in images]
    tile_h = max(t.shape[0] for _, t in tiles)
    label_h = int(font_size * 1.6)
    width = gap + sum(t.shape[1] + gap for _, t in tiles)
    height = gap + tile_h + label_h + gap
    sheet = np.empty((height, width, 3), np.float32)
    sheet[:] = np.asarray(background, np.float32)
    x = gap
    for label, t in tiles:
        h, w = t.shape[:2]
        sheet[gap:gap + h, x:x + w] = t
        strip = _label(label, w, label_h, font_size, text_color)
        region = sheet[gap + tile_h:gap + tile_h + label_h, x:x + w]
        np.maximum(region, strip, out=region)
        x += w + gap
    return sheet

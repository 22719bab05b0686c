"""What the editor can show of a port value: display arrays, thumbnails, one-line summaries.

Pure numpy (no Qt) so the worker thread can prepare thumbnails and tests can check the numbers.
The display transform (exposure, then the sRGB curve) here is the reference for the viewport shader.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from nodeibl.algo.camera import OrbitCamera
from nodeibl.color import REC709_Y, as_rgb, srgb_decode, srgb_encode
from nodeibl.datatypes import Cube, Curve, Image, Lights, Mesh

THUMB_W, THUMB_H = 112, 56
CHANNELS = ("rgb", "r", "g", "b", "a", "luminance")
LUMA = REC709_Y
# false colour: luminance in stops around middle grey (0.18), -6 .. +6 EV, evenly spaced keys
FALSE_COLOUR = np.array([[0.0, 0.0, 0.5], [0.0, 0.5, 1.0], [0.0, 0.8, 0.2], [1.0, 1.0, 0.0], [1.0, 0.4, 0.0],
                         [1.0, 1.0, 1.0]], np.float32)


def display_kind(value: Any) -> str | None:
    """'image' or 'cube' for values the viewport can draw, else None."""
    if isinstance(value, Image):
        return "image"
    if isinstance(value, Cube):
        return "cube"
    return None


def to_srgb8(rgb: np.ndarray, exposure: float = 0.0) -> np.ndarray:
    """Linear RGB -> 8-bit sRGB after `exposure` stops (the viewport shader does the same)."""
    x = np.clip(np.asarray(rgb, np.float32) * np.float32(2.0 ** exposure), 0.0, 1.0)
    x = np.nan_to_num(x, nan=0.0)
    s = srgb_encode(x)
    return (s * 255.0 + 0.5).astype(np.uint8)


def display(rgb: np.ndarray, exposure: float = 0.0, gamma: float = 1.0, channel: str = "rgb",
            false_colour: bool = False, alpha: np.ndarray | None = None, encoded: bool = False) -> np.ndarray:
    """The viewer's display transform, the reference for its shader: exposure (stops), then false
    colour (luminance in stops around middle grey on a ramp), or a channel (r, g, b, a, luminance
    as grey) with the viewer gamma and the sRGB curve. (H, W, 3) linear -> uint8. `encoded`: the
    values are display-referred sRGB (a tone mapper's output), decoded first (on the GPU in the
    shader, so a 1024² tone-mapped image costs the UI thread no decode)."""
    x = np.nan_to_num(np.asarray(rgb, np.float32)[..., :3])
    if encoded:
        x = srgb_decode(np.clip(x, 0.0, 1.0))
    x = x * np.float32(2.0 ** exposure)
    if false_colour:
        lum = np.maximum(x, 0.0) @ LUMA
        ev = np.log2(np.maximum(lum, 1e-10) / 0.18)
        u = np.clip((ev + 6.0) / 12.0, 0.0, 1.0) * 5.0
        i = np.minimum(np.floor(u).astype(int), 4)
        f = (u - i)[..., None]
        out = FALSE_COLOUR[i] * (1 - f) + FALSE_COLOUR[i + 1] * f
        return (out * 255.0 + 0.5).astype(np.uint8)
    if channel in ("r", "g", "b"):
        x = np.repeat(x[..., "rgb".index(channel)][..., None], 3, axis=-1)
    elif channel == "a":
        a = np.ones(x.shape[:-1], np.float32) if alpha is None else np.asarray(alpha, np.float32)
        x = np.repeat(a[..., None], 3, axis=-1)
    elif channel == "luminance":
        x = np.repeat((x @ LUMA)[..., None], 3, axis=-1)
    elif channel != "rgb":
        raise ValueError(f"unknown channel {channel!r}; expected one of {', '.join(CHANNELS)}")
    x = np.power(np.maximum(x, 0.0), np.float32(1.0 / max(gamma, 1e-3)))
    return to_srgb8(x, 0.0)


def image_alpha(value: Image) -> np.ndarray | None:
    """The alpha channel of a 4-channel image (a view: the GL viewer then uploads the image's own
    RGBA buffer), else None (shown as opaque)."""
    return value.pixels[..., 3] if value.channels == 4 else None


def image_display(value: Image) -> tuple[np.ndarray, bool]:
    """(RGB as stored, whether it is display-encoded): what the viewer uploads, untouched."""
    return value.rgb, value.display_referred


def image_rgb(value: Image) -> np.ndarray:
    """Linear RGB for the display transform. A display-referred image (a tone mapper's output) is
    decoded from sRGB first, so the viewer shows exactly the values a PNG of it holds."""
    if value.display_referred:
        return np.ascontiguousarray(srgb_decode(np.clip(np.nan_to_num(value.rgb), 0.0, 1.0)))
    return np.ascontiguousarray(value.rgb, np.float32)


def cube_latlong(value: Cube, width: int) -> np.ndarray:
    """A cube shown as a 2:1 lat-long (the fallback viewer and thumbnails use this)."""
    from nodeibl.algo.cubemap import cube_to_latlong

    return np.ascontiguousarray(cube_to_latlong(as_rgb(value.faces), width, filter="bilinear"), np.float32)


def _shrink(rgb: np.ndarray, w: int, h: int) -> np.ndarray:
    """Box-average down to fit (w, h), keeping the aspect ratio (cheap: strided means)."""
    H, W = rgb.shape[:2]
    scale = max(W / w, H / h, 1.0)
    step = max(1, int(scale))
    if step > 1:
        Hc, Wc = (H // step) * step, (W // step) * step
        rgb = rgb[:Hc, :Wc].reshape(Hc // step, step, Wc // step, step, -1).mean(axis=(1, 3))
    H, W = rgb.shape[:2]
    tw, th = max(1, min(w, round(W / (scale / step)))), max(1, min(h, round(H / (scale / step))))
    ys = np.minimum((np.arange(th) + 0.5) * H / th, H - 1).astype(int)
    xs = np.minimum((np.arange(tw) + 0.5) * W / tw, W - 1).astype(int)
    return rgb[ys][:, xs]


def auto_exposure(rgb: np.ndarray) -> float:
    """Stops that put the image's 90th-percentile luminance at 0.8 (thumbnails of any range stay readable)."""
    lum = rgb.reshape(-1, 3) @ REC709_Y
    lum = lum[np.isfinite(lum)]
    if lum.size == 0:
        return 0.0
    p = float(np.percentile(lum, 90))
    return float(np.clip(np.log2(0.8 / p), -16, 16)) if p > 1e-8 else 0.0


def thumbnail(value: Any, w: int = THUMB_W, h: int = THUMB_H) -> np.ndarray | None:
    """(h', w', 3) uint8 sRGB preview of an image or cube, auto-exposed; None for other values."""
    kind = display_kind(value)
    if kind == "image":
        if value.display_referred:  # shown as stored: shrink the encoded values
            enc = np.clip(np.nan_to_num(_shrink(value.rgb, w, h)), 0.0, 1.0)
            return np.ascontiguousarray((enc * 255.0 + 0.5).astype(np.uint8))
        rgb = _shrink(image_rgb(value), w, h)
    elif kind == "cube":
        rgb = cube_latlong(value, max(8, min(2 * value.size, w)))
        rgb = _shrink(rgb, w, h)
    else:
        return None
    return np.ascontiguousarray(to_srgb8(rgb, auto_exposure(rgb)))


def summary(value: Any) -> str:
    """One line describing a value (shown in the viewport and node tooltips)."""
    if isinstance(value, Image):
        return f"image {value.width}x{value.height}x{value.channels}"
    if isinstance(value, Cube):
        levels = f", {1 + len(value.mips)} levels" if value.mips else ""
        return f"cube 6x{value.size}x{value.size}x{value.faces.shape[3]}{levels}"
    if isinstance(value, Mesh):
        return f"mesh: {len(value.positions)} vertices, {len(value.indices)} triangles"
    if isinstance(value, Lights):
        return f"lights: {len(value)} directional"
    if isinstance(value, Curve):
        return f"curve: {len(value.x)} points x {value.y.shape[1]} channels ({value.meta.get('kind', 'curve')})"
    name = getattr(type(value), "type_name", type(value).__name__)
    return f"{name} value"


def pixel_under(value: Any, x: float, y: float) -> tuple[float, ...] | None:
    """The linear value under the viewer's image point (x, y), for the readout: an image's pixel,
    or for a cube the texel seen at lat-long pixel (x, y) of its (2N x N) lat-long view."""
    if isinstance(value, Cube):
        w, h = 2 * value.size, value.size
        if not (0 <= x < w and 0 <= y < h):
            return None
        phi = (2.0 * x / w - 1.0) * np.pi
        theta = y / h * np.pi
        d = np.array([np.sin(theta) * np.sin(phi), np.cos(theta), -np.sin(theta) * np.cos(phi)])
        return cube_texel(value, d)
    if not isinstance(value, Image):
        return None
    ix, iy = int(x), int(y)
    if 0 <= ix < value.width and 0 <= iy < value.height:
        return tuple(float(v) for v in value.pixels[iy, ix])
    return None


def cube_texel(value: Cube, direction: np.ndarray) -> tuple[float, ...]:
    """The cube's texel in `direction` (nearest: the value stored, not a filtered one)."""
    from nodeibl.algo.cubemap import sample_cube

    return tuple(float(v) for v in sample_cube(value.faces, np.asarray(direction, np.float64)[None], "nearest")[0])


def cam_to_world(yaw: float, pitch: float) -> np.ndarray:
    """Rotation from camera to world for a skybox look direction (the orbit camera's convention)."""
    view = OrbitCamera(yaw=yaw, pitch=pitch, distance=1.0).view()
    return np.ascontiguousarray(view[:3, :3].T, np.float32)


def skybox_direction(params: Any, x: float, y: float, w: float, h: float) -> np.ndarray:
    """The world direction the skybox view shows at widget point (x, y) of a w x h view (the
    shader's mapping, so the readout names the texel under the cursor)."""
    import math

    ndc_x, ndc_y = x / w * 2.0 - 1.0, y / h * 2.0 - 1.0
    t = math.tan(math.radians(params.fov) / 2)
    d = cam_to_world(params.look_yaw, params.look_pitch) @ np.array([ndc_x * t * w / h, -ndc_y * t, -1.0])
    return d / np.linalg.norm(d)

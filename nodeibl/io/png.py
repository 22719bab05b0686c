"""An 8-bit PNG encoder of our own: every row `Up`-filtered in one numpy subtraction, one zlib stream.

Why not Pillow (through imageio): on a 1024^2 render Pillow's per-row adaptive filter choice and zlib
level 3 took ~105 ms and importing imageio another ~45 ms of a cold `nodeibl run`; this takes ~35 ms at
zlib level 1 for a file ~13 % larger (see `images.PNG_COMPRESS_LEVEL`). The pixels are the same: PNG
is lossless, and any decoder reads the standard filter type 2 (Up) and a plain zlib stream.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np

_COLOR_TYPES = {1: 0, 2: 4, 3: 2, 4: 6}  # channels -> PNG colour type: grey, grey+alpha, RGB, RGBA
_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_UP = 2  # PNG filter type: each byte minus the byte above it


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def up_filtered(data: np.ndarray) -> np.ndarray:
    """(H, 1 + W*C) uint8 scanlines of an (H, W, C) uint8 image, each with filter byte 2 (Up): the
    first row as is (the row above is zeros), every other one minus the row above, modulo 256."""
    h = data.shape[0]
    rows = data.reshape(h, -1)
    out = np.empty((h, rows.shape[1] + 1), np.uint8)
    out[:, 0] = _UP
    out[:1, 1:] = rows[:1]
    np.subtract(rows[1:], rows[:-1], out=out[1:, 1:])  # uint8 arithmetic wraps, as the filter defines
    return out


def encode_png(data: np.ndarray, level: int) -> bytes:
    """PNG file bytes of an (H, W) or (H, W, C) uint8 image, C 1-4 (grey, grey+alpha, RGB, RGBA), at zlib
    `level` (0-9)."""
    a = np.asarray(data)
    if a.ndim == 2:
        a = a[:, :, None]
    if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] not in _COLOR_TYPES:
        raise ValueError(f"encode_png takes (H, W, 1-4) uint8 pixels, got {a.dtype} {a.shape}")
    h, w, c = a.shape
    if h < 1 or w < 1:
        raise ValueError(f"a PNG needs at least one pixel, got {w}x{h}")
    if not 0 <= level <= 9:
        raise ValueError(f"zlib level must be 0-9, got {level}")
    header = struct.pack(">IIBBBBB", w, h, 8, _COLOR_TYPES[c], 0, 0, 0)
    body = zlib.compress(up_filtered(np.ascontiguousarray(a)).data, level)
    return _SIGNATURE + _chunk(b"IHDR", header) + _chunk(b"IDAT", body) + _chunk(b"IEND", b"")

"""Radiance RGBE (`.hdr`) reading.

The header is parsed here (magic `#?RADIANCE` or `#?RGBE`, FORMAT, cumulative EXPOSURE, and the
resolution line with any of its eight orientations), so the declared size is checked against the
memory limit *before* anything is allocated. Pixel decoding uses OpenImageIO (fast C++); a numpy
decoder covers what OpenImageIO refuses (e.g. the `#?RGBE` magic) and serves as a cross-check.
"""

from __future__ import annotations

import io
import math
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import numpy as np

from ..errors import InputError

_RES = re.compile(rb"^([+-])([XY]) (\d+) ([+-])([XY]) (\d+)$")
MAX_HEADER = 64 * 1024
PROGRESS_LINES = 64  # scanlines the numpy decoder reads between progress reports (cancellation points)


@dataclass(frozen=True)
class HdrHeader:
    """What a Radiance header declares. `rows`/`cols` are counts in file order."""

    width: int
    height: int
    exposure: float
    fmt: str
    orientation: bytes  # e.g. b"-Y +X"
    data_offset: int

    @property
    def transposed(self) -> bool:
        return self.orientation[1:2] == b"X"


def read_header(path: Path, data: bytes | None = None) -> HdrHeader:
    """Parse and validate the header; raises InputError naming the file."""
    if data is None:
        try:
            with open(path, "rb") as fh:
                data = fh.read(MAX_HEADER)
        except OSError as exc:
            raise InputError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if not (data.startswith(b"#?RADIANCE") or data.startswith(b"#?RGBE")):
        raise InputError(f"{path}: not a Radiance .hdr file (missing '#?RADIANCE' or '#?RGBE' magic)")
    end = data.find(b"\n\n")
    if end < 0:
        raise InputError(f"{path}: truncated or corrupt header (no blank line before the resolution)")
    exposure, fmt = 1.0, "32-bit_rle_rgbe"
    for line in data[:end].split(b"\n")[1:]:
        if line.startswith(b"FORMAT="):
            fmt = line[7:].strip().decode("ascii", "replace")
        elif line.startswith(b"EXPOSURE="):
            try:
                exposure *= float(line[9:].strip())
            except ValueError:
                raise InputError(f"{path}: bad EXPOSURE line {line[:40]!r}") from None
    if fmt not in ("32-bit_rle_rgbe", "32-bit_rle_xyze"):
        raise InputError(f"{path}: unsupported FORMAT '{fmt}' (expected 32-bit_rle_rgbe or 32-bit_rle_xyze)")
    if not (exposure > 0 and math.isfinite(exposure)):
        raise InputError(f"{path}: EXPOSURE must be a positive finite number, got {exposure}")
    nl = data.find(b"\n", end + 2)
    if nl < 0:
        raise InputError(f"{path}: truncated header (no resolution line)")
    m = _RES.match(data[end + 2:nl].strip())
    if not m or m.group(2) == m.group(5):
        raise InputError(f"{path}: bad resolution line {data[end + 2:nl][:40]!r} (expected like '-Y 512 +X 1024')")
    n1, n2 = int(m.group(3)), int(m.group(6))
    if n1 <= 0 or n2 <= 0:
        raise InputError(f"{path}: image size must be positive, got {n2}x{n1}")
    orientation = m.group(1) + m.group(2) + b" " + m.group(4) + m.group(5)
    # In file order the first axis counts scanlines. The image's height is the Y extent.
    height, width = (n1, n2) if m.group(2) == b"Y" else (n2, n1)
    return HdrHeader(width, height, exposure, fmt, orientation, nl + 1)


def check_size(path: Path, width: int, height: int, channels: float, memory_limit: int) -> None:
    """Refuse, before allocating, an image whose float32 pixels would exceed `memory_limit` bytes
    (`channels` float32 values per pixel; fractional when a band of rows is part of the peak)."""
    need = int(width * height * channels * 4)
    if need > memory_limit:
        raise InputError(f"{path}: declared size {width}x{height} would need {need / 2**30:.1f} GiB, "
                         f"more than the {memory_limit / 2**30:.1f} GiB limit")


def orient(rows: np.ndarray, orientation: bytes) -> np.ndarray:
    """Turn pixels in file order (scanline, position) into the image (row 0 = top, col 0 = left)."""
    first, second = orientation[:2], orientation[3:5]
    if first[1:] == b"Y":  # scanlines are rows
        img = rows
        if first[:1] == b"+":   # +Y: first scanline is the bottom
            img = img[::-1]
        if second[:1] == b"-":  # -X: scanline runs right to left
            img = img[:, ::-1]
    else:  # scanlines are columns
        img = rows.transpose(1, 0, 2)
        if first[:1] == b"-":   # -X: first column is the right one
            img = img[:, ::-1]
        if second[:1] == b"+":  # +Y along a column: bottom to top
            img = img[::-1]
    return np.ascontiguousarray(img)


def rgbe_to_float(rgbe: np.ndarray) -> np.ndarray:
    """(…, 4) uint8 RGBE -> (…, 3) float32: mantissa * 2^(e-136), the convention OpenImageIO and
    stb_image decode with (so both decoders agree bit for bit)."""
    e = rgbe[..., 3].astype(np.int32)
    scale = np.where(e > 0, np.ldexp(1.0, e - 136).astype(np.float32), 0.0).astype(np.float32)
    return (rgbe[..., :3].astype(np.float32) * scale[..., None]).astype(np.float32)


def scanline_bound(length: int) -> int:
    """The most bytes one scanline can take: a 4-byte marker and, per channel, a count byte per
    literal value (new-style RLE), or 4 bytes per pixel (flat)."""
    return 4 + 8 * length


def iter_scanlines(path: Path, fh: BinaryIO, header: HdrHeader) -> Iterator[np.ndarray]:
    """Decode new-style RLE and flat scanlines from `fh` (positioned at the pixel data), yielding
    each as a (length, 4) uint8 RGBE view of one reused buffer.

    Streams: the input held at any time is at most one scanline's bound (`scanline_bound`), topped
    up from `fh` as scanlines are consumed, so trailing bytes or a huge file never get read whole."""
    n_lines = header.width if header.transposed else header.height
    length = header.height if header.transposed else header.width
    bound = scanline_bound(length)
    line = np.empty((length, 4), np.uint8)
    pending = b""
    eof = False
    for y in range(n_lines):
        if not eof and len(pending) < bound:
            more = fh.read(bound - len(pending))
            eof = len(more) < bound - len(pending)
            pending += more
        buf = np.frombuffer(pending, np.uint8)
        pos = _decode_scanline(path, buf, line, y, n_lines)
        pending = pending[pos:]
        yield line


def _decode_scanline(path: Path, buf: np.ndarray, line: np.ndarray, y: int, n_lines: int) -> int:
    """Decode scanline `y` from the start of `buf` into `line`; returns the bytes it used."""
    length = line.shape[0]
    size = len(buf)
    if size < 4:
        raise InputError(f"{path}: truncated at scanline {y} of {n_lines}")
    b0, b1, b2, b3 = (int(v) for v in buf[:4])
    rle = 8 <= length < 32768 and b0 == 2 and b1 == 2 and not b2 & 0x80
    if rle and (b2 << 8 | b3) != length:  # as Radiance's own reader: not flat data
        raise InputError(f"{path}: run-length scanline {y} declares width {b2 << 8 | b3}, "
                         f"the header says {length}")
    if not rle:
        end = 4 * length
        if end > size:
            raise InputError(f"{path}: truncated at scanline {y} of {n_lines}")
        line[:] = buf[:end].reshape(length, 4)
        return end
    pos = 4
    for c in range(4):
        x = 0
        chan = line[:, c]
        while x < length:
            if pos >= size:
                raise InputError(f"{path}: truncated at scanline {y} of {n_lines}")
            count = int(buf[pos])
            pos += 1
            if count > 128:
                count -= 128
                if x + count > length or pos >= size:
                    raise InputError(f"{path}: corrupt run-length data at scanline {y}")
                chan[x:x + count] = buf[pos]
                pos += 1
            else:
                if count == 0 or x + count > length or pos + count > size:
                    raise InputError(f"{path}: corrupt run-length data at scanline {y}")
                chan[x:x + count] = buf[pos:pos + count]
                pos += count
            x += count
    return pos


def decode_pixels(path: Path, data: bytes, header: HdrHeader) -> np.ndarray:
    """Numpy decoder over bytes in memory -> (scanlines, length, 4) uint8 RGBE in file order (the
    cross-check and fuzzing entry; `read_hdr` streams from the file instead)."""
    n_lines = header.width if header.transposed else header.height
    length = header.height if header.transposed else header.width
    out = np.empty((n_lines, length, 4), np.uint8)
    stream = io.BytesIO(memoryview(data)[header.data_offset:])
    for y, line in enumerate(iter_scanlines(path, stream, header)):
        out[y] = line
    return out


def decode_stream(path: Path, fh: BinaryIO, header: HdrHeader, progress=None) -> np.ndarray:
    """Stream scanlines from `fh` into one preallocated (scanlines, length, 3) float32 array,
    converting RGBE to float PROGRESS_LINES scanlines at a time (a small uint8 block) and calling
    `progress(fraction)` after each block (it may raise to cancel)."""
    n_lines = header.width if header.transposed else header.height
    length = header.height if header.transposed else header.width
    out = np.empty((n_lines, length, 3), np.float32)
    block = np.empty((min(PROGRESS_LINES, n_lines), length, 4), np.uint8)
    for y, line in enumerate(iter_scanlines(path, fh, header)):
        k = y % PROGRESS_LINES
        block[k] = line
        if k == len(block) - 1 or y == n_lines - 1:
            out[y - k:y + 1] = rgbe_to_float(block[:k + 1])
            if progress is not None:
                progress((y + 1) / n_lines)
    return out


def _xyz_to_rgb(xyz: np.ndarray) -> np.ndarray:
    m = np.array([[3.2404542, -1.5371385, -0.4985314],
                  [-0.9692660, 1.8760108, 0.0415560],
                  [0.0556434, -0.2040259, 1.0572252]], np.float32)
    big = float(np.finfo(np.float32).max)  # huge XYZ must not become +-Inf RGB
    return np.ascontiguousarray(np.clip(xyz.astype(np.float64) @ m.T.astype(np.float64), -big, big), dtype=np.float32)


def read_hdr(path: str | Path, memory_limit: int, progress=None) -> tuple[np.ndarray, dict]:
    """Read a Radiance file into (H, W, 3) float32 linear radiance (EXPOSURE divided out);
    `progress` reaches the numpy fallback decoder (OpenImageIO decodes in one call)."""
    path = Path(path)
    header = read_header(path)
    check_size(path, header.width, header.height, 3, memory_limit)
    rows = None
    if header.fmt == "32-bit_rle_rgbe":
        rows = _decode_with_oiio(path)
    if rows is None:  # the numpy fallback streams: the float rows + one scanline of input
        length = header.height if header.transposed else header.width
        check_size(path, header.width, header.height, 3, memory_limit - 2 * scanline_bound(length))
        try:
            with open(path, "rb") as fh:
                fh.seek(header.data_offset)
                rows = decode_stream(path, fh, header, progress)
        except OSError as exc:
            raise InputError(f"{path}: cannot read: {exc.strerror or exc}") from None
    n_lines = header.width if header.transposed else header.height
    length = header.height if header.transposed else header.width
    if rows.shape[:2] != (n_lines, length):
        raise InputError(f"{path}: decoded {rows.shape[1]}x{rows.shape[0]} pixels, header says {length}x{n_lines}")
    img = orient(rows, header.orientation)
    if header.fmt == "32-bit_rle_xyze":
        img = _xyz_to_rgb(img)
    if header.exposure != 1.0:
        img = _unexpose(path, img, header.exposure)
    meta = {"format": "hdr", "exposure": header.exposure, "orientation": header.orientation.decode()}
    return np.ascontiguousarray(img, dtype=np.float32), meta


def _unexpose(path: Path, img: np.ndarray, exposure: float) -> np.ndarray:
    """Divide EXPOSURE out in float64, refusing a factor that overflows float32 or zeroes the image
    (EXPOSURE=1e-40 would load as all +Inf, EXPOSURE=1e300 as black)."""
    top = float(img.max()) if img.size else 0.0
    if top / exposure > float(np.finfo(np.float32).max):
        raise InputError(f"{path}: EXPOSURE={exposure:g} scales pixels beyond the float32 range")
    out = np.empty(img.shape, np.float32)
    for r in range(0, img.shape[0], 256):  # float64 in row blocks: the temporary stays small
        out[r:r + 256] = img[r:r + 256].astype(np.float64) / exposure
    if top > 0 and float(out.max()) == 0.0:
        raise InputError(f"{path}: EXPOSURE={exposure:g} scales every pixel to zero")
    return out


def _decode_with_oiio(path: Path) -> np.ndarray | None:
    """Scanlines in file order via OpenImageIO, or None if it cannot open the file."""
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        oiio.geterror()
        return None
    try:
        spec = inp.spec()
        pixels = inp.read_image(0, 0, 0, 3, oiio.FLOAT)
        if pixels is None or not hasattr(pixels, "shape"):
            msg = inp.geterror() or "unknown read error"
            raise InputError(f"{path}: truncated or corrupt pixel data ({msg})")
        # OpenImageIO returns scanlines in file order and reports the orientation separately.
        if pixels.shape[:2] != (spec.height, spec.width):
            raise InputError(f"{path}: unexpected pixel array shape {pixels.shape}")
        return np.asarray(pixels, dtype=np.float32)
    finally:
        inp.close()

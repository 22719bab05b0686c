"""Image files in and out: Radiance `.hdr`, OpenEXR (OpenImageIO), PNG/JPEG and other LDR (imageio).

Everything reads into float32 linear RGB(A); LDR files are linearised from sRGB. Writers are atomic.
Float formats keep values above 1; 8-bit formats get the sRGB transfer curve after `exposure` stops.
"""

from __future__ import annotations

import math
import queue
import threading
from pathlib import Path
from typing import Any

import numpy as np

from ..color import as_rgb, srgb_decode, srgb_encode
from ..errors import InputError
from ..pages import prefault
from .atomic import atomic_path
from .hdr import check_size, read_hdr
from .paths import check_input_file

FLOAT_EXTS = {".hdr", ".exr"}
LDR_EXTS = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".tga"}
READ_EXTS = FLOAT_EXTS | LDR_EXTS | {".ktx2"}


def srgb_to_linear(v: np.ndarray) -> np.ndarray:
    """sRGB code values -> linear float32 (`nodeibl.color.srgb_decode`)."""
    return srgb_decode(v)


def linear_to_srgb(v: np.ndarray) -> np.ndarray:
    """Linear -> sRGB code values in [0, 1] for 8-bit files: NaN -> 0, then clamped, then
    `nodeibl.color.srgb_encode`."""
    v = np.clip(np.nan_to_num(np.asarray(v, np.float32), nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0)
    return srgb_encode(v)


COLORSPACES = ("auto", "linear", "srgb", "raw")


def read_image(path: str | Path, memory_limit: int, colorspace: str = "auto",
               progress=None) -> tuple[np.ndarray, dict]:
    """Read any supported image into (H, W, C) float32, C = 3 or 4. Errors name the file.

    `colorspace` says how integer (LDR) code values become floats: `auto`/`srgb` decode the sRGB
    curve, `linear` and `raw` only scale to [0, 1] (`raw` marks them as camera code values for
    response recovery). Float files are linear already; `srgb` on them decodes the curve anyway."""
    if colorspace not in COLORSPACES:
        raise InputError(f"{path}: unknown colorspace {colorspace!r}; expected one of {', '.join(COLORSPACES)}")
    path = check_input_file(path)  # stat first: a FIFO or device is refused, never opened
    ext = path.suffix.lower()
    if ext == ".hdr" or _starts_with(path, (b"#?RADIANCE", b"#?RGBE")):
        return _float_colorspace(*read_hdr(path, memory_limit, progress), colorspace)
    if ext == ".exr":
        return _float_colorspace(*_read_exr(path, memory_limit, progress), colorspace)
    if ext in LDR_EXTS:
        return _read_ldr(path, memory_limit, colorspace)
    if ext == ".ktx2":
        from .ktx2 import read_image as read_ktx2  # a cube comes back as a 6:1 strip of GL faces

        return _float_colorspace(*read_ktx2(path, memory_limit), colorspace)
    raise InputError(f"{path}: unsupported image type '{ext}' (supported: {', '.join(sorted(READ_EXTS))})")


def _starts_with(path: Path, magics: tuple[bytes, ...]) -> bool:
    try:
        with open(path, "rb") as fh:
            head = fh.read(16)
    except OSError:
        return False
    return head.startswith(magics)


#: scanlines an EXR is decoded in per call (OpenEXR still decodes a call's blocks on its threads)
EXR_BAND_ROWS = 128
#: threads decoding bands of one EXR at once (8K half EXR: ~0.45 -> ~0.35 s on 2 cores)
EXR_DECODERS = 2


def _exr_pick(names: list[str]) -> list[int] | None:
    """Channel indices of R, G, B(, A) in that order, or None when the file has no R, G and B."""
    pick = [names.index(c) for c in ("R", "G", "B") if c in names]
    if len(pick) != 3:
        return None
    if "A" in names:
        pick.append(names.index("A"))
    return pick


def _read_exr(path: Path, memory_limit: int, progress=None) -> tuple[np.ndarray, dict]:
    """An EXR as (H, W, 3 or 4) float32. Scanline files are decoded a band of rows at a time
    straight into the result (no full-size decode buffer and copy next to it: about half the
    peak memory and page faults of one `read_image`; `progress(fraction)` between bands, which
    may raise to cancel); tiled ones in one call."""
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise InputError(f"{path}: cannot open as OpenEXR ({oiio.geterror() or 'corrupt header'})")
    try:
        spec = inp.spec()
        names = list(spec.channelnames)
        pick = _exr_pick(names)
        if spec.tile_width == 0 and spec.deep is False and pick is not None:
            # the peak: the RGB(A) result plus a band of every channel (float32) per decoder
            band = EXR_DECODERS * min(EXR_BAND_ROWS, spec.height) / max(1, spec.height)  # one per decoder
            check_size(path, spec.width, spec.height, len(pick) + band * spec.nchannels, memory_limit)
            pixels = _read_exr_bands(path, inp, spec, pick, progress)
        else:
            # the peak holds every channel as float32 (read_image decodes them all) plus the RGB(A) result
            check_size(path, spec.width, spec.height, spec.nchannels + min(4, max(3, spec.nchannels)),
                       memory_limit)
            pixels = inp.read_image(0, 0, 0, spec.nchannels, oiio.FLOAT)
            if pixels is None or not hasattr(pixels, "shape"):
                raise InputError(f"{path}: truncated or corrupt pixel data ({inp.geterror() or 'read error'})")
            pixels = np.asarray(pixels, np.float32).reshape(spec.height, spec.width, spec.nchannels)
            if pick is not None:
                if pick != list(range(pixels.shape[2])):  # already R, G, B(, A) in order: no copy
                    pixels = pixels[:, :, pick]
            elif pixels.shape[2] == 1 or pixels.shape[2] == 2:
                pixels = as_rgb(pixels)
            else:
                pixels = pixels[:, :, :4]
    finally:
        inp.close()
    return np.ascontiguousarray(pixels), {"format": "exr", "channels": names}


def _read_exr_bands(path: Path, inp: Any, spec: Any, pick: list[int], progress=None) -> np.ndarray:
    """Bands of EXR_BAND_ROWS scanlines decoded straight into the result by EXR_DECODERS threads, one
    ImageInput each (OpenImageIO releases the GIL while it decodes, and one band's zlib blocks alone
    leave a core idle). `progress(fraction)` is called in this thread as bands arrive; an exception it
    raises (a cancel) stops the decoders after their current band."""
    import OpenImageIO as oiio

    lo, hi = min(pick), max(pick) + 1  # one contiguous channel range per call
    sel = [c - lo for c in pick]
    out = np.empty((spec.height, spec.width, len(pick)), np.float32)
    y0 = spec.y
    starts = list(range(0, spec.height, EXR_BAND_ROWS))
    extra = [oiio.ImageInput.open(str(path)) for _ in range(min(EXR_DECODERS, len(starts)) - 1)]
    handles = [inp] + [h for h in extra if h is not None]
    stop = threading.Event()
    done: queue.SimpleQueue = queue.SimpleQueue()  # rows decoded, or the exception a decoder raised

    def decode(handle: Any, mine: list[int]) -> None:
        try:
            for r in mine:
                if stop.is_set():
                    return
                r1 = min(r + EXR_BAND_ROWS, spec.height)
                prefault(out[r:r1])  # the band's pages in one call, not one fault per page
                band = handle.read_scanlines(0, 0, y0 + r, y0 + r1, 0, lo, hi, oiio.FLOAT)
                if band is None or not hasattr(band, "shape"):
                    raise InputError(f"{path}: truncated or corrupt pixel data "
                                     f"({handle.geterror() or 'read error'})")
                band = np.asarray(band, np.float32).reshape(r1 - r, spec.width, hi - lo)
                out[r:r1] = band if sel == list(range(hi - lo)) else band[:, :, sel]
                done.put(r1 - r)
        except BaseException as exc:  # re-raised below, in the calling thread
            done.put(exc)

    threads = [threading.Thread(target=decode, args=(h, starts[k::len(handles)]), daemon=True,
                                name="nodeibl-exr") for k, h in enumerate(handles)]
    try:
        for t in threads:
            t.start()
        rows = 0
        while rows < spec.height:  # every band arrives once, or a decoder's exception does
            item = done.get()
            if isinstance(item, BaseException):
                raise item
            rows += item
            if progress is not None:
                progress(rows / spec.height)
    finally:
        stop.set()
        for t in threads:
            t.join()
        for h in handles[1:]:
            h.close()
    return out


def _float_colorspace(pixels: np.ndarray, meta: dict, colorspace: str) -> tuple[np.ndarray, dict]:
    if colorspace == "srgb":
        pixels = pixels.copy()
        pixels[:, :, :3] = srgb_to_linear(np.maximum(pixels[:, :, :3], 0))
    return pixels, {**meta, "colorspace": "srgb" if colorspace == "srgb" else "linear"}


def _read_ldr(path: Path, memory_limit: int, colorspace: str = "auto") -> tuple[np.ndarray, dict]:
    import imageio.v3 as iio
    import OpenImageIO as oiio

    from .exif import camera_settings

    inp = oiio.ImageInput.open(str(path))  # header only: the size check happens before decoding
    exif: dict = {}
    if inp is not None:
        spec = inp.spec()
        inp.close()
        # decoded as its own dtype, converted to float32, then linearised: about three float copies
        check_size(path, spec.width, spec.height, 3 * max(3, spec.nchannels), memory_limit)
        exif = camera_settings(spec)
    else:
        oiio.geterror()
    data = _read_uint16(path) if inp is not None and spec.format == oiio.UINT16 else None
    if data is None:  # imageio's PNG reader narrows 16-bit files to 8 bits: those go through OIIO
        try:
            data = iio.imread(path)
        except Exception as exc:  # noqa: BLE001 - imageio raises many types for corrupt data
            raise InputError(f"{path}: cannot decode image ({exc})") from None
    if data.ndim == 2:
        data = data[:, :, None]
    if data.ndim != 3:
        raise InputError(f"{path}: unsupported image layout {data.shape}")
    integer = data.dtype.kind in "ui"
    maxv = float(np.iinfo(data.dtype).max) if integer else 1.0
    v = data.astype(np.float32) / np.float32(maxv)
    if v.shape[2] in (1, 2):
        v = np.concatenate([as_rgb(v), v[:, :, 1:]], axis=2)
    applied = ("srgb" if integer else "linear") if colorspace == "auto" else colorspace
    rgb = srgb_to_linear(v[:, :, :3]) if applied == "srgb" else v[:, :, :3]
    out = np.concatenate([rgb, v[:, :, 3:4]], axis=2) if v.shape[2] >= 4 else rgb
    meta = {"format": path.suffix.lower().lstrip("."), "srgb": applied == "srgb", "colorspace": applied,
            "bits": int(data.dtype.itemsize * 8) if integer else 32, **exif}
    return np.ascontiguousarray(out, dtype=np.float32), meta


def _read_uint16(path: Path) -> np.ndarray:
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    try:
        spec = inp.spec()
        data = inp.read_image(0, 0, 0, spec.nchannels, oiio.UINT16)
        if data is None or not hasattr(data, "shape"):
            raise InputError(f"{path}: truncated or corrupt pixel data ({inp.geterror() or 'read error'})")
    finally:
        inp.close()
    return np.asarray(data, np.uint16).reshape(spec.height, spec.width, spec.nchannels)


PRECISIONS = ("auto", "half", "float")
HALF_MAX = 65504.0
#: the largest relative error `auto` accepts from half floats (half keeps ~4.9e-4 on normal values)
HALF_TOLERANCE = 1e-3


def write_image(path: str | Path, pixels: np.ndarray, exposure: float = 0.0, display_referred: bool = False,
                precision: str = "auto") -> Path:
    """Write (H, W, C) float pixels atomically; the format follows the extension.

    8-bit files get the sRGB curve unless the pixels are already display-referred (the output of a
    tone mapper or display transform: meta["encoding"] == "display"), which are written as is.
    EXR `precision`: `auto` writes half floats only when every value survives them within 1e-3
    relative (else float32, so a 1e5 sun pixel never becomes +Inf); `half` / `float` force one."""
    path = Path(path)
    ext = path.suffix.lower()
    px = np.asarray(pixels, np.float32)
    if px.ndim == 2:
        px = px[:, :, None]
    if not (math.isfinite(exposure) and abs(exposure) <= 64):
        raise InputError(f"{path}: exposure must be between -64 and 64 stops, got {exposure}")
    if exposure:
        px = px.copy()
        px[:, :, :3] *= np.float32(2.0**exposure)
    if precision not in PRECISIONS:
        raise InputError(f"{path}: precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
    if ext in FLOAT_EXTS:
        _write_float(path, px, precision)
    elif ext in (".png", ".jpg", ".jpeg", ".bmp", ".tga", ".tif", ".tiff"):
        _write_ldr(path, px, display_referred)
    elif ext == ".ktx2":
        from .ktx2 import write_image as write_ktx2

        write_ktx2(path, px)
    else:
        raise InputError(f"{path}: cannot write images as '{ext}' (use .png, .jpg, .hdr, .exr or .ktx2)")
    return path


#: below this magnitude a half (subnormal, spacing 2^-24) is off by more than 1e-3 relative
HALF_SMALLEST = 2.0**-25 / HALF_TOLERANCE


def half_is_exact_enough(px: np.ndarray) -> bool:
    """True when every value of `px` round-trips through float16 within 1e-3 relative (conservative).

    A range test, not a conversion: normal halves (2^-14 .. 65504) keep 2^-11 relative, subnormal
    ones |x| * 1e-3 >= 2^-25 (half their spacing); done in row blocks so no full-size temporary."""
    rows = px.reshape(px.shape[0], -1) if px.ndim > 1 else px.reshape(1, -1)
    step = max(1, (1 << 20) // max(1, rows.shape[1]))
    for r in range(0, rows.shape[0], step):
        a = np.abs(rows[r:r + step])
        if a.size == 0:
            continue
        if float(a.max()) > HALF_MAX:
            return False
        if float(a.min()) < HALF_SMALLEST and np.count_nonzero((a < HALF_SMALLEST) & (a > 0)):
            return False
    return True


def _write_float(path: Path, px: np.ndarray, precision: str = "auto") -> None:
    import OpenImageIO as oiio

    exr = path.suffix.lower() == ".exr"
    if not exr:
        px = as_rgb(px)
    big = float(np.finfo(np.float32).max)
    px = np.ascontiguousarray(np.nan_to_num(px, nan=0.0, posinf=big, neginf=0.0), np.float32)
    half = exr and (precision == "half" or (precision == "auto" and half_is_exact_enough(px)))
    if half:
        px = np.clip(px, -HALF_MAX, HALF_MAX)  # forced half: the largest half, never +Inf
    h, w, c = px.shape
    fmt = oiio.HALF if half else oiio.FLOAT
    spec = oiio.ImageSpec(w, h, c, fmt)
    if path.suffix.lower() == ".exr":
        spec.attribute("compression", "zip")
    with atomic_path(path) as tmp:
        out = oiio.ImageOutput.create(str(tmp))
        if out is None or not out.open(str(tmp), spec):
            raise InputError(f"{path}: cannot write ({oiio.geterror()})")
        ok = out.write_image(px)
        out.close()
        if not ok:
            raise InputError(f"{path}: write failed ({oiio.geterror()})")


#: zlib level of written PNGs (0-9): what `run -o x.png`, Save and the figures get. Level 1 with libpng's
#: Up filter on every row (OpenImageIO's `png:filter`): a 1024^2 render in ~32 ms, where Pillow through
#: imageio (adaptive filters, level 3) took ~105 ms plus ~45 ms to import imageio; files ~15 % larger
#: (the issue-10 chain's frame: 855 KB against 725 KB)
PNG_COMPRESS_LEVEL = 1
_PNG_FILTER_UP = 16  # libpng's PNG_FILTER_UP flag


def encode_8bit(px: np.ndarray, display_referred: bool) -> np.ndarray:
    """(H, W, 3) uint8 code values of float pixels: sRGB-encoded, or (display-referred) as is, clamped to
    [0, 1], rounded half to even. RGB only: a render's alpha is object coverage while its RGB already
    holds the background, so an RGBA file would show the background as transparent (EXR keeps alpha)."""
    rgb = as_rgb(px)
    if display_referred:
        enc = np.nan_to_num(rgb, nan=0.0, posinf=1.0, neginf=0.0)  # a new array: the rest works in place
        np.clip(enc, 0, 1, out=enc)
    else:
        enc = linear_to_srgb(rgb)
    enc *= np.float32(255.0)
    np.rint(enc, out=enc)
    return enc.astype(np.uint8)


def _write_ldr(path: Path, px: np.ndarray, display_referred: bool) -> None:
    data = encode_8bit(px, display_referred)
    ext = path.suffix.lower()
    with atomic_path(path) as tmp:
        if ext == ".png":
            _write_png(tmp, data, path)
            return
        import imageio.v3 as iio

        iio.imwrite(tmp, data, extension=ext)


def _write_png(tmp: Path, data: np.ndarray, path: Path) -> None:
    """(H, W, C) uint8 to a PNG at `tmp` with OpenImageIO (already loaded for every HDR format): zlib
    level PNG_COMPRESS_LEVEL, the Up filter on every row."""
    import OpenImageIO as oiio

    h, w, c = data.shape
    spec = oiio.ImageSpec(w, h, c, oiio.UINT8)
    spec.attribute("png:compressionLevel", PNG_COMPRESS_LEVEL)
    spec.attribute("png:filter", _PNG_FILTER_UP)
    out = oiio.ImageOutput.create(str(tmp))
    if out is None or not out.open(str(tmp), spec):
        raise InputError(f"{path}: cannot write ({oiio.geterror()})")
    ok = out.write_image(np.ascontiguousarray(data))
    out.close()
    if not ok:
        raise InputError(f"{path}: write failed ({oiio.geterror()})")

"""Image files in and out: Radiance `.hdr`, OpenEXR (OpenImageIO), PNG/JPEG and other LDR (imageio).

Everything reads into float32 linear RGB(A); LDR files are linearised from sRGB. Writers are atomic.
Float formats keep values above 1; 8-bit formats get the sRGB transfer curve after `exposure` stops.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from .atomic import atomic_path
from .hdr import check_size, read_hdr

FLOAT_EXTS = {".hdr", ".exr"}
LDR_EXTS = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".tga"}
READ_EXTS = FLOAT_EXTS | LDR_EXTS


def srgb_to_linear(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, np.float32)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4).astype(np.float32)


def linear_to_srgb(v: np.ndarray) -> np.ndarray:
    v = np.clip(np.nan_to_num(np.asarray(v, np.float32), nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0)
    return np.where(v <= 0.0031308, v * 12.92, 1.055 * np.power(v, 1 / 2.4) - 0.055).astype(np.float32)


def read_image(path: str | Path, memory_limit: int) -> tuple[np.ndarray, dict]:
    """Read any supported image into (H, W, C) float32 linear, C = 3 or 4. Errors name the file."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if path.is_dir():
        raise InputError(f"{path}: is a folder, not an image")
    ext = path.suffix.lower()
    if ext == ".hdr" or _starts_with(path, (b"#?RADIANCE", b"#?RGBE")):
        return read_hdr(path, memory_limit)
    if ext == ".exr":
        return _read_exr(path, memory_limit)
    if ext in LDR_EXTS:
        return _read_ldr(path, memory_limit)
    raise InputError(f"{path}: unsupported image type '{ext}' (supported: {', '.join(sorted(READ_EXTS))})")


def _starts_with(path: Path, magics: tuple[bytes, ...]) -> bool:
    try:
        with open(path, "rb") as fh:
            head = fh.read(16)
    except OSError:
        return False
    return head.startswith(magics)


def _read_exr(path: Path, memory_limit: int) -> tuple[np.ndarray, dict]:
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise InputError(f"{path}: cannot open as OpenEXR ({oiio.geterror() or 'corrupt header'})")
    try:
        spec = inp.spec()
        check_size(path, spec.width, spec.height, 4, memory_limit)
        names = list(spec.channelnames)
        pixels = inp.read_image(0, 0, 0, spec.nchannels, oiio.FLOAT)
        if pixels is None or not hasattr(pixels, "shape"):
            raise InputError(f"{path}: truncated or corrupt pixel data ({inp.geterror() or 'read error'})")
    finally:
        inp.close()
    pixels = np.asarray(pixels, np.float32).reshape(spec.height, spec.width, spec.nchannels)
    pick = [names.index(c) for c in ("R", "G", "B") if c in names]
    if len(pick) == 3:
        if "A" in names:
            pick.append(names.index("A"))
        if pick != list(range(pixels.shape[2])):  # already R, G, B(, A) in order: no copy
            pixels = pixels[:, :, pick]
    elif pixels.shape[2] == 1 or pixels.shape[2] == 2:
        pixels = np.repeat(pixels[:, :, :1], 3, axis=2)
    else:
        pixels = pixels[:, :, :4]
    return np.ascontiguousarray(pixels), {"format": "exr", "channels": names}


def _read_ldr(path: Path, memory_limit: int) -> tuple[np.ndarray, dict]:
    import imageio.v3 as iio
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))  # header only: the size check happens before decoding
    if inp is not None:
        spec = inp.spec()
        inp.close()
        check_size(path, spec.width, spec.height, max(3, spec.nchannels), memory_limit)
    else:
        oiio.geterror()
    try:
        data = iio.imread(path)
    except Exception as exc:  # noqa: BLE001 - imageio raises many types for corrupt data
        raise InputError(f"{path}: cannot decode image ({exc})") from None
    if data.ndim == 2:
        data = data[:, :, None]
    if data.ndim != 3:
        raise InputError(f"{path}: unsupported image layout {data.shape}")
    maxv = 65535.0 if data.dtype == np.uint16 else 255.0 if data.dtype == np.uint8 else 1.0
    v = data.astype(np.float32) / np.float32(maxv)
    if v.shape[2] in (1, 2):
        v = np.concatenate([np.repeat(v[:, :, :1], 3, axis=2), v[:, :, 1:]], axis=2)
    rgb = srgb_to_linear(v[:, :, :3])
    out = np.concatenate([rgb, v[:, :, 3:4]], axis=2) if v.shape[2] >= 4 else rgb
    return np.ascontiguousarray(out, dtype=np.float32), {"format": path.suffix.lower().lstrip("."),
                                                         "srgb": True}


def write_image(path: str | Path, pixels: np.ndarray, exposure: float = 0.0, display_referred: bool = False) -> Path:
    """Write (H, W, C) float pixels atomically; the format follows the extension.

    8-bit files get the sRGB curve unless the pixels are already display-referred (the output of a
    tone mapper or display transform: meta["encoding"] == "display"), which are written as is."""
    path = Path(path)
    ext = path.suffix.lower()
    px = np.asarray(pixels, np.float32)
    if px.ndim == 2:
        px = px[:, :, None]
    if exposure:
        px = px.copy()
        px[:, :, :3] *= np.float32(2.0**exposure)
    if ext in FLOAT_EXTS:
        _write_float(path, px)
    elif ext in (".png", ".jpg", ".jpeg", ".bmp", ".tga", ".tif", ".tiff"):
        _write_ldr(path, px, display_referred)
    else:
        raise InputError(f"{path}: cannot write images as '{ext}' (use .png, .jpg, .hdr or .exr)")
    return path


def _write_float(path: Path, px: np.ndarray) -> None:
    import OpenImageIO as oiio

    if path.suffix.lower() == ".hdr":
        px = px[:, :, :3] if px.shape[2] >= 3 else np.repeat(px[:, :, :1], 3, axis=2)
    px = np.ascontiguousarray(np.nan_to_num(px, nan=0.0, posinf=65504.0, neginf=0.0), np.float32)
    h, w, c = px.shape
    fmt = oiio.HALF if path.suffix.lower() == ".exr" else oiio.FLOAT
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


def _write_ldr(path: Path, px: np.ndarray, display_referred: bool) -> None:
    import imageio.v3 as iio

    # 8-bit files are for viewing: RGB only. A render's alpha is object coverage while its RGB already
    # holds the background, so an RGBA PNG would show the background as transparent. EXR keeps alpha.
    rgb = px[:, :, :3] if px.shape[2] >= 3 else np.repeat(px[:, :, :1], 3, axis=2)
    if display_referred:
        enc = np.clip(np.nan_to_num(rgb, nan=0.0, posinf=1.0, neginf=0.0), 0, 1)
    else:
        enc = linear_to_srgb(rgb)
    data = np.round(enc * 255.0).astype(np.uint8)
    with atomic_path(path) as tmp:
        iio.imwrite(tmp, data, extension=path.suffix.lower())

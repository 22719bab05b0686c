"""KTX 2.0 container for float textures: cube maps (with mip chains) and 2D images, written and read.

Why our own: no Python KTX2 library installs here, and the subset engines need for IBL is small:
uncompressed RGBA16F (vkFormat 97) or RGBA32F (109, chosen where half would overflow), no
supercompression, a basic Data Format Descriptor and `KTXwriter` metadata (KTX 2.0 spec, sections
3-4; Khronos Data Format 1.3 for the DFD). Layout facts the reader and the tests rely on:

- cube faces are stored +X, -X, +Y, -Y, +Z, -Z, each with the top-left origin (`rd`) that KTX2
  defines to be directly uploadable to GL/Vulkan cube samplers; `Cube.faces[f]` (row = GL t) is
  therefore written as is, no flips (docs/conventions.md);
- the level index lists level 0 (largest) first, the data is stored smallest level first, each level
  starting at a multiple of lcm(texel block size, 4) bytes (`mipPadding`); rows are tightly packed,
  no cube padding.
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..color import as_rgb
from ..errors import InputError
from .atomic import atomic_write_bytes

IDENTIFIER = b"\xabKTX 20\xbb\r\n\x1a\n"
VK_R16G16B16A16_SFLOAT = 97
VK_R32G32B32A32_SFLOAT = 109
#: vkFormat -> (numpy dtype, bytes per component)
FORMATS = {VK_R16G16B16A16_SFLOAT: (np.float16, 2), VK_R32G32B32A32_SFLOAT: (np.float32, 4)}
FORMAT_NAMES = {"rgba16f": VK_R16G16B16A16_SFLOAT, "rgba32f": VK_R32G32B32A32_SFLOAT}
HALF_MAX = 65504.0
HEADER_SIZE = 80  # identifier + 9 UInt32 + index (4 UInt32 + 2 UInt64)
LEVEL_ENTRY = 24  # 3 UInt64 per level
VENDOR_KEY = "nodeibl"  # our own metadata (JSON): per-level GGX roughness, units


@dataclass
class Texture:
    """A decoded KTX2 texture: `levels[p]` is (faces, h, w, 4) float32, level 0 the largest."""

    levels: list[np.ndarray]
    vk_format: int
    metadata: dict[str, bytes] = field(default_factory=dict)

    @property
    def faces(self) -> int:
        return int(self.levels[0].shape[0])

    def info(self) -> dict:
        """The `nodeibl` vendor metadata as a dict ({} when absent or unreadable)."""
        raw = self.metadata.get(VENDOR_KEY, b"").rstrip(b"\0")
        try:
            data = json.loads(raw.decode("utf-8")) if raw else {}
        except (UnicodeDecodeError, json.JSONDecodeError):
            return {}
        return data if isinstance(data, dict) else {}


# --------------------------------------------------------------------------------------- writing


def to_rgba(a: np.ndarray) -> np.ndarray:
    """(..., C) with C in 1..4 -> (..., 4) float32: grey is broadcast to RGB, missing alpha is 1."""
    a = np.asarray(a, np.float32)
    c = a.shape[-1]
    if c == 4:
        return a
    if c in (1, 2):
        rgb = as_rgb(a)
        alpha = a[..., 1:2] if c == 2 else np.ones_like(a[..., :1])
    else:
        rgb, alpha = a[..., :3], np.ones_like(a[..., :1])
    return np.concatenate([rgb, alpha], axis=-1)


def choose_format(levels: list[np.ndarray], fmt: str = "auto") -> int:
    """vkFormat for `fmt` ("auto": RGBA16F unless a finite value's magnitude exceeds half's 65504)."""
    if fmt != "auto":
        if fmt not in FORMAT_NAMES:
            raise InputError(f"KTX2 format '{fmt}': expected auto, {', '.join(FORMAT_NAMES)}")
        return FORMAT_NAMES[fmt]
    for a in levels:
        finite = np.abs(a[np.isfinite(a)])
        if finite.size and float(finite.max()) > HALF_MAX:
            return VK_R32G32B32A32_SFLOAT
    return VK_R16G16B16A16_SFLOAT


def dfd_block(vk_format: int) -> bytes:
    """Data Format Descriptor (dfdTotalSize + one basic block) of a linear BT.709 RGBA float format."""
    _, comp = FORMATS[vk_format]
    samples = b""
    for i, channel in enumerate((0, 1, 2, 15)):  # KHR_DF_CHANNEL_RGBSDA_R, G, B, ALPHA
        channel_type = channel | 0x80 | 0x40  # qualifiers: FLOAT, SIGNED
        samples += struct.pack("<HBB", i * comp * 8, comp * 8 - 1, channel_type)
        samples += struct.pack("<I", 0)  # samplePosition0..3
        samples += struct.pack("<II", 0xBF800000, 0x3F800000)  # sampleLower -1.0f, sampleUpper 1.0f
    block_size = 24 + len(samples)
    block = struct.pack("<I", 0)  # vendorId 0 (Khronos), descriptorType 0 (basic)
    block += struct.pack("<HH", 2, block_size)  # versionNumber 2 (KDF 1.3), descriptorBlockSize
    block += struct.pack("<BBBB", 1, 1, 1, 0)  # model RGBSDA, primaries BT709, transfer LINEAR, straight alpha
    block += struct.pack("<BBBB", 0, 0, 0, 0)  # texelBlockDimension 1x1x1x1 (stored minus one)
    block += struct.pack("<BBBBBBBB", 4 * comp, 0, 0, 0, 0, 0, 0, 0)  # bytesPlane0..7
    block += samples
    return struct.pack("<I", 4 + len(block)) + block


def kvd_block(metadata: dict[str, bytes]) -> bytes:
    """Key/value data, sorted by key, each entry padded to 4 bytes."""
    out = b""
    for key in sorted(metadata):
        kv = key.encode("utf-8") + b"\0" + metadata[key]
        out += struct.pack("<I", len(kv)) + kv + b"\0" * (-len(kv) % 4)
    return out


def encode(levels: list[np.ndarray], fmt: str = "auto", writer: str | None = None,
           info: dict | None = None) -> bytes:
    """KTX2 bytes of `levels` ((faces, h, w, C) each, faces 1 or 6, level p = level 0 >> p)."""
    levels = [to_rgba(np.asarray(a)) for a in levels]
    if not levels:
        raise InputError("KTX2: nothing to write (no levels)")
    f0, h0, w0, _ = levels[0].shape
    if f0 not in (1, 6) or (f0 == 6 and h0 != w0):
        raise InputError(f"KTX2: expected 1 image or 6 square cube faces, got shape {levels[0].shape}")
    for p, a in enumerate(levels):
        want = (f0, max(1, h0 >> p), max(1, w0 >> p), 4)
        if a.shape != want:
            raise InputError(f"KTX2: mip level {p} is {a.shape[1]}x{a.shape[2]}, expected {want[1]}x{want[2]}")
    vk_format = choose_format(levels, fmt)
    dtype, comp = FORMATS[vk_format]
    align = math.lcm(4 * comp, 4)
    from .. import __version__

    meta = {"KTXwriter": f"nodeibl {writer or __version__}".encode() + b"\0"}
    if info:
        meta[VENDOR_KEY] = json.dumps(info, sort_keys=True).encode("utf-8") + b"\0"
    dfd = dfd_block(vk_format)
    kvd = kvd_block(meta)
    n = len(levels)
    dfd_offset = HEADER_SIZE + LEVEL_ENTRY * n
    kvd_offset = dfd_offset + len(dfd)
    with np.errstate(over="ignore"):
        blobs = [np.ascontiguousarray(a.astype("<f2" if dtype is np.float16 else "<f4")).tobytes() for a in levels]
    # data: smallest level first, each at an aligned offset
    body = bytearray()
    offsets = [0] * n
    pos = kvd_offset + len(kvd)
    for p in reversed(range(n)):
        pad = -pos % align
        body += b"\0" * pad
        pos += pad
        offsets[p] = pos
        body += blobs[p]
        pos += len(blobs[p])
    header = IDENTIFIER + struct.pack("<9I", vk_format, comp, w0, h0, 0, 0, f0, n, 0)
    header += struct.pack("<IIIIQQ", dfd_offset, len(dfd), kvd_offset, len(kvd), 0, 0)
    index = b"".join(struct.pack("<QQQ", offsets[p], len(blobs[p]), len(blobs[p])) for p in range(n))
    return bytes(header + index + dfd + kvd + body)


ORIENTATIONS = ("gl", "threejs")


def mirror_x(faces: np.ndarray) -> np.ndarray:
    """The cube M with M(d) = C(-dx, dy, dz): +X and -X swapped, every face's columns reversed.

    Why: three.js samples a (non render-target) CubeTexture at (-x, y, z) (its `flipEnvMap`), so
    it needs this mirror of a GL-oriented right-handed cube to show it unmirrored. Its own inverse."""
    return np.ascontiguousarray(np.asarray(faces)[[1, 0, 2, 3, 4, 5], :, ::-1])


def write_cube(path: str | Path, cube: object, fmt: str = "auto", orientation: str = "gl") -> Path:
    """Write a `Cube` (level 0 + its mips) atomically as a KTX2 cube map.

    `gl`: faces exactly as `Cube.faces` (GL cube sampler, nodeibl's right-handed world, no flip);
    `threejs`: mirrored in x for three.js's CubeTexture convention (recorded in our metadata)."""
    path = Path(path)
    if orientation not in ORIENTATIONS:
        raise InputError(f"{path}: orientation '{orientation}': expected one of {', '.join(ORIENTATIONS)}")
    levels = [np.asarray(a) for a in cube.levels]  # type: ignore[attr-defined]
    if orientation == "threejs":
        levels = [mirror_x(a) for a in levels]
    info: dict = {"units": str(cube.meta.get("units", "radiance")),  # type: ignore[attr-defined]
                  "orientation": orientation}
    if cube.roughness:  # type: ignore[attr-defined]
        info["roughness"] = list(cube.roughness)  # type: ignore[attr-defined]
        mapping = cube.meta.get("level_mapping")  # type: ignore[attr-defined]
        if mapping:  # how a shader turns roughness into lod (SpecularConvolve.level_mapping)
            info["level_mapping"] = str(mapping)
    try:
        data = encode(levels, fmt, info=info)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    atomic_write_bytes(path, data)
    return path


def write_image(path: str | Path, pixels: np.ndarray, fmt: str = "auto") -> Path:
    """Write an (H, W, C) image atomically as a one-level 2D KTX2 texture (row 0 = top, `rd`)."""
    path = Path(path)
    px = np.asarray(pixels, np.float32)
    if px.ndim == 2:
        px = px[:, :, None]
    try:
        data = encode([px[None]], fmt)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    atomic_write_bytes(path, data)
    return path


# --------------------------------------------------------------------------------------- reading


def decode(data: bytes, source: str = "KTX2 data") -> Texture:
    """Parse KTX2 bytes written in the subset above; anything else is an InputError naming `source`."""

    def bad(msg: str) -> InputError:
        return InputError(f"{source}: {msg}")

    if len(data) < HEADER_SIZE or data[:12] != IDENTIFIER:
        raise bad("not a KTX 2.0 file (bad identifier)")
    vk_format, _type_size, w, h, depth, layers, faces, level_count, scheme = struct.unpack_from("<9I", data, 12)
    dfd_off, dfd_len, kvd_off, kvd_len, _sgd_off, sgd_len = struct.unpack_from("<IIIIQQ", data, 48)
    if vk_format not in FORMATS:
        raise bad(f"vkFormat {vk_format} is not supported (only 97 RGBA16F and 109 RGBA32F)")
    if scheme != 0 or sgd_len:
        raise bad(f"supercompression scheme {scheme} is not supported (only 0, none)")
    if depth or layers:
        raise bad("3D and array textures are not supported")
    if faces not in (1, 6) or w == 0 or (faces == 6 and h != w) or (faces == 1 and h == 0):
        raise bad(f"unsupported shape: {w}x{h}, {faces} face(s)")
    n = max(1, level_count)
    if n > 1 + int(math.log2(max(w, h))):
        raise bad(f"{n} mip levels do not fit a {w}x{h} texture")
    if HEADER_SIZE + LEVEL_ENTRY * n > len(data) or dfd_off + dfd_len > len(data) or kvd_off + kvd_len > len(data):
        raise bad("truncated file (index points past the end)")
    dtype, comp = FORMATS[vk_format]
    metadata = _read_kvd(data[kvd_off:kvd_off + kvd_len], bad)
    levels = []
    for p in range(n):
        off, length, _ulen = struct.unpack_from("<QQQ", data, HEADER_SIZE + LEVEL_ENTRY * p)
        lw, lh = max(1, w >> p), max(1, h >> p)
        want = faces * lh * lw * 4 * comp
        if length != want:
            raise bad(f"level {p} holds {length} bytes, expected {want} for {faces}x{lw}x{lh} RGBA")
        if off + length > len(data):
            raise bad(f"truncated file (level {p} ends past the end)")
        arr = np.frombuffer(data, "<f2" if dtype is np.float16 else "<f4", count=want // comp, offset=off)
        levels.append(arr.astype(np.float32).reshape(faces, lh, lw, 4))
    return Texture(levels, vk_format, metadata)


def _read_kvd(kvd: bytes, bad) -> dict[str, bytes]:
    out: dict[str, bytes] = {}
    pos = 0
    while pos + 4 <= len(kvd):
        (length,) = struct.unpack_from("<I", kvd, pos)
        entry = kvd[pos + 4:pos + 4 + length]
        if len(entry) != length or b"\0" not in entry:
            raise bad("malformed key/value data")
        key, value = entry.split(b"\0", 1)
        out[key.decode("utf-8", "replace")] = value
        pos += 4 + length + (-length % 4)
    return out


def read(path: str | Path, memory_limit: int | None = None) -> Texture:
    """Read a KTX2 file (errors name the file); `memory_limit` bounds the float32 pixels decoded."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if path.is_dir():
        raise InputError(f"{path}: is a folder, not a KTX2 file")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if memory_limit is not None and len(data) >= HEADER_SIZE:
        _, type_size, w, h, _, _, faces = struct.unpack_from("<7I", data, 12)
        if w * max(h, 1) * max(faces, 1) * 16 > memory_limit:
            raise InputError(f"{path}: {w}x{h}x{faces} texels exceed the memory limit")
    return decode(data, str(path))


def read_cube(path: str | Path, memory_limit: int | None = None):
    """A `Cube` from a KTX2 cube map (level 0 as faces, the rest as mips, roughness from our metadata)."""
    from ..datatypes import Cube

    tex = read(path, memory_limit)
    if tex.faces != 6:
        raise InputError(f"{path}: is a 2D KTX2 texture, not a cube map")
    info = tex.info()
    rough = info.get("roughness", [])
    rough = tuple(rough) if isinstance(rough, list) and len(rough) == len(tex.levels) else ()
    levels = tex.levels
    if info.get("orientation") == "threejs":  # written mirrored for three.js: undo it
        levels = [mirror_x(a) for a in levels]
    meta = {"format": "ktx2"}
    if rough and isinstance(info.get("level_mapping"), str):
        meta["level_mapping"] = info["level_mapping"]
    return Cube(levels[0], mips=tuple(levels[1:]), roughness=rough, meta=meta)


def read_image(path: str | Path, memory_limit: int | None = None) -> tuple[np.ndarray, dict]:
    """Level 0 as an image: a 2D texture as is; a cube as a 6:1 strip of its raw GL faces (the `strip`
    layout of CrossToCube, which rebuilds the cube from it texel for texel)."""
    tex = read(path, memory_limit)
    top = tex.levels[0]
    if tex.faces == 6:
        n = top.shape[1]
        pixels = np.concatenate(list(top), axis=1)  # (n, 6n, 4): faces side by side
        return np.ascontiguousarray(pixels), {"format": "ktx2", "layout": "strip", "face_size": n,
                                              "levels": len(tex.levels)}
    return np.ascontiguousarray(top[0]), {"format": "ktx2", "levels": len(tex.levels)}

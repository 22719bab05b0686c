"""Image reading and writing: Radiance .hdr in every orientation, RLE and flat, EXPOSURE, the probes
compared with an independent decoder, EXR/PNG round trips, and every kind of bad file."""

from __future__ import annotations

import numpy as np
import pytest

from nodeibl.errors import InputError
from nodeibl.io.images import linear_to_srgb, read_image, srgb_to_linear, write_image
from nodeibl.testing import run_node
from tests.conftest import LATLONG_PROBES, PROBES

LIMIT = 2 * 1024**3


# ---------------------------------------------------------------- an independent RGBE codec for the tests
def to_rgbe(rgb: np.ndarray) -> np.ndarray:
    m = rgb.max(axis=-1)
    mant, exp = np.frexp(m)
    scale = np.where(m > 1e-32, mant * 256.0 / np.where(m > 0, m, 1), 0)
    out = np.zeros(rgb.shape[:-1] + (4,), np.uint8)
    out[..., :3] = np.clip(rgb * scale[..., None], 0, 255).astype(np.uint8)
    out[..., 3] = np.where(m > 1e-32, exp + 128, 0)
    return out


def from_rgbe(rgbe: np.ndarray) -> np.ndarray:
    e = rgbe[..., 3].astype(np.float64)
    f = np.where(rgbe[..., 3] > 0, 2.0 ** (e - 136), 0.0)
    return (rgbe[..., :3] * f[..., None]).astype(np.float32)


def rle_channel(values: bytes) -> bytes:
    out, i, n = bytearray(), 0, len(values)
    while i < n:
        j = i
        while j < n and j - i < 127 and values[j] == values[i]:
            j += 1
        if j - i >= 3:
            out += bytes([128 + j - i, values[i]])
            i = j
            continue
        j = i
        while j < n and j - i < 128 and not (j + 2 < n and values[j] == values[j + 1] == values[j + 2]):
            j += 1
        out += bytes([j - i]) + values[i:j]
        i = j
    return bytes(out)


def make_hdr(img: np.ndarray, orientation: str = "-Y +X", rle: bool = True, magic: bytes = b"#?RADIANCE",
             exposure: str | None = None) -> bytes:
    """Encode `img` (H, W, 3; row 0 top) with the given Radiance orientation, walking the axes as the
    format defines them (first axis: scanlines; '-Y' = top first; '+X' = left first)."""
    h, w = img.shape[:2]
    (s1, a1), (s2, _a2) = (orientation[0], orientation[1]), (orientation[3], orientation[4])
    rows_y = range(h) if (s1 if a1 == "Y" else s2) == "-" else range(h - 1, -1, -1)
    cols_x = range(w) if (s1 if a1 == "X" else s2) == "+" else range(w - 1, -1, -1)
    if a1 == "Y":
        lines = [[img[y, x] for x in cols_x] for y in rows_y]
        res = f"{s1}Y {h} {s2}X {w}"
    else:
        lines = [[img[y, x] for y in rows_y] for x in cols_x]
        res = f"{s1}X {w} {s2}Y {h}"
    header = magic + b"\n# test\nFORMAT=32-bit_rle_rgbe\n"
    if exposure:
        header += exposure.encode() + b"\n"
    body = bytearray(header + b"\n" + res.encode() + b"\n")
    for line in lines:
        rgbe = to_rgbe(np.array(line, np.float64))
        n = len(line)
        if rle and 8 <= n < 32768:
            body += bytes([2, 2, n >> 8, n & 255])
            for c in range(4):
                body += rle_channel(rgbe[:, c].tobytes())
        else:
            body += rgbe.tobytes()
    return bytes(body)


def decode_independently(data: bytes) -> np.ndarray:
    """Plain-Python decoder for standard '-Y N +X M' files (new-style RLE or flat)."""
    end = data.index(b"\n\n")
    nl = data.index(b"\n", end + 2)
    parts = data[end + 2:nl].split()
    assert parts[0] == b"-Y" and parts[2] == b"+X"
    h, w = int(parts[1]), int(parts[3])
    pos, out = nl + 1, np.zeros((h, w, 4), np.uint8)
    for y in range(h):
        if data[pos] == 2 and data[pos + 1] == 2:
            pos += 4
            for c in range(4):
                x = 0
                while x < w:
                    count = data[pos]
                    pos += 1
                    if count > 128:
                        out[y, x:x + count - 128, c] = data[pos]
                        pos += 1
                        x += count - 128
                    else:
                        out[y, x:x + count, c] = list(data[pos:pos + count])
                        pos += count
                        x += count
        else:
            out[y] = np.frombuffer(data[pos:pos + 4 * w], np.uint8).reshape(w, 4)
            pos += 4 * w
    return from_rgbe(out)


@pytest.fixture
def gradient() -> np.ndarray:
    """A 9 x 13 image where every pixel is distinct, values spanning many stops."""
    y, x = np.mgrid[0:9, 0:13].astype(np.float64)
    return np.stack([2.0 ** (x - 4), 1.0 + y, (x + 13 * y) / 50.0 + 0.01], axis=-1)


ORIENTATIONS = ["-Y +X", "+Y +X", "-Y -X", "+Y -X", "+X -Y", "+X +Y", "-X -Y", "-X +Y"]


@pytest.mark.parametrize("orientation", ORIENTATIONS)
@pytest.mark.parametrize("rle", [True, False])
def test_every_orientation_reads_upright(tmp_path, gradient, orientation, rle):
    p = tmp_path / "o.hdr"
    p.write_bytes(make_hdr(gradient, orientation, rle=rle))
    img, meta = read_image(p, LIMIT)
    expected = from_rgbe(to_rgbe(gradient))
    assert img.shape == (9, 13, 3)
    assert np.array_equal(img, expected)
    assert meta["orientation"] == orientation


def test_rgbe_magic_and_cumulative_exposure(tmp_path, gradient):
    p = tmp_path / "e.hdr"
    p.write_bytes(make_hdr(gradient, magic=b"#?RGBE", exposure="EXPOSURE=2\nEXPOSURE=  4.0"))
    img, meta = read_image(p, LIMIT)
    assert meta["exposure"] == 8.0
    assert np.allclose(img, from_rgbe(to_rgbe(gradient)) / 8.0, rtol=1e-6)


@pytest.mark.parametrize("name", LATLONG_PROBES + ["grace_angular"])
def test_probes_match_an_independent_decoder(name):
    path = PROBES / f"{name}.hdr"
    img, _ = read_image(path, LIMIT)
    assert np.array_equal(img, decode_independently(path.read_bytes()))
    assert img.dtype == np.float32 and img.shape[2] == 3 and np.isfinite(img).all()


def test_numpy_fallback_decoder_matches_openimageio():
    from nodeibl.io.hdr import decode_pixels, read_header, rgbe_to_float

    path = PROBES / "uffizi.hdr"
    data = path.read_bytes()
    ours = rgbe_to_float(decode_pixels(path, data, read_header(path)))
    assert np.array_equal(ours, read_image(path, LIMIT)[0])


def test_truncated_file_fails_clearly(tmp_path):
    data = (PROBES / "grace.hdr").read_bytes()
    p = tmp_path / "cut.hdr"
    p.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match=r"cut\.hdr.*(truncated|corrupt)"):
        read_image(p, LIMIT)


def test_corrupt_rle_and_headers_fail_clearly(tmp_path):
    good = (PROBES / "grace.hdr").read_bytes()
    end = good.index(b"\n", good.index(b"\n\n") + 2) + 1
    cases = {
        "garbage.hdr": good[:end] + bytes([2, 2, 1, 0]) + b"\x00" * 64,
        "nomagic.hdr": b"P6\n" + good[10:],
        "nores.hdr": b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y abc +X 7\n",
        "format.hdr": b"#?RADIANCE\nFORMAT=weird\n\n-Y 2 +X 2\n",
        "header.hdr": b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n",
    }
    for name, data in cases.items():
        p = tmp_path / name
        p.write_bytes(data)
        with pytest.raises(InputError) as info:
            read_image(p, LIMIT)
        assert name in str(info.value)


def test_huge_declared_size_is_refused_before_allocating(tmp_path):
    p = tmp_path / "huge.hdr"
    p.write_bytes(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 200000 +X 400000\n" + b"\x02\x02")
    with pytest.raises(InputError, match=r"huge\.hdr: declared size 400000x200000 would need .* GiB"):
        read_image(p, LIMIT)
    out, _ = run_node("HDRLoad", path=str(PROBES / "grace.hdr"))
    assert out["image"].width == 256


def test_missing_folder_and_unknown_extension(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_image(tmp_path / "nope.hdr", LIMIT)
    with pytest.raises(InputError, match="is a folder"):
        read_image(tmp_path, LIMIT)
    (tmp_path / "x.xyz").write_bytes(b"data")
    with pytest.raises(InputError, match="unsupported image type '.xyz'"):
        read_image(tmp_path / "x.xyz", LIMIT)


def test_exr_round_trip_keeps_hdr_values(tmp_path):
    img = np.random.default_rng(1).uniform(0, 50, (7, 11, 3)).astype(np.float32)
    write_image(tmp_path / "a.exr", img)
    back, meta = read_image(tmp_path / "a.exr", LIMIT)
    assert meta["format"] == "exr"
    assert np.allclose(back, img, rtol=1e-3)  # stored as half floats


def test_hdr_write_round_trip(tmp_path):
    img = np.random.default_rng(2).uniform(0, 1000, (5, 9, 3)).astype(np.float32)
    write_image(tmp_path / "a.hdr", img)
    back, _ = read_image(tmp_path / "a.hdr", LIMIT)
    assert np.all(np.abs(back - img) <= img.max(axis=-1, keepdims=True) / 128)  # RGBE: shared exponent


def test_png_is_linearised_from_srgb(tmp_path):
    lin = np.linspace(0, 1, 48, dtype=np.float32).reshape(4, 4, 3)
    write_image(tmp_path / "a.png", lin)
    back, meta = read_image(tmp_path / "a.png", LIMIT)
    assert meta["srgb"] is True
    assert np.allclose(back, lin, atol=0.01)
    assert np.allclose(srgb_to_linear(linear_to_srgb(lin)), lin, atol=1e-5)


def test_png_write_clamps_and_applies_exposure(tmp_path):
    import imageio.v3 as iio

    img = np.array([[[0.5, 4.0, -1.0]]], np.float32)
    write_image(tmp_path / "e.png", img, exposure=1.0)
    px = iio.imread(tmp_path / "e.png")
    assert px.tolist() == [[[255, 255, 0]]]


def test_failed_write_leaves_no_partial_file(tmp_path):
    with pytest.raises(InputError):
        write_image(tmp_path / "x.webq", np.ones((2, 2, 3)))
    assert list(tmp_path.iterdir()) == []


def test_hdrload_stats():
    _, ctx = run_node("HDRLoad", path=str(PROBES / "grace.hdr"))
    st = ctx.stats
    assert (st["width"], st["height"], st["channels"]) == (256, 128, 3)
    assert st["max_luminance"] > 1000 and 0.3 < st["mean_luminance"] < 0.6


def test_display_referred_images_are_written_without_a_second_srgb_curve(tmp_path):
    import imageio.v3 as iio

    from nodeibl.datatypes import Image
    from nodeibl.writers import write_value

    px = np.full((1, 1, 3), 0.5, np.float32)
    write_value(Image(px), tmp_path / "lin.png")
    write_value(Image(px, {"encoding": "display"}), tmp_path / "disp.png")
    assert iio.imread(tmp_path / "lin.png")[0, 0, 0] == 188  # sRGB(0.5)
    assert iio.imread(tmp_path / "disp.png")[0, 0, 0] == 128
    out, _ = run_node("SCurve", {"image": Image(px)})
    assert out["image"].meta["encoding"] == "display"


def test_written_files_get_normal_permissions(tmp_path):
    import os

    write_image(tmp_path / "p.exr", np.ones((2, 2, 3)))
    umask = os.umask(0)
    os.umask(umask)
    assert (tmp_path / "p.exr").stat().st_mode & 0o777 == 0o666 & ~umask

"""Our PNG encoder (io/png.py) and the 8-bit writer on it: every decoder reads back the exact pixels."""

from __future__ import annotations

import io

import numpy as np
import OpenImageIO as oiio
import pytest
from PIL import Image

from nodeibl.io import images
from nodeibl.io.png import encode_png, up_filtered


def _pil(data: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(data)))


@pytest.mark.parametrize("channels", [1, 2, 3, 4])
@pytest.mark.parametrize("shape", [(1, 1), (7, 5), (33, 64)])
def test_encode_png_round_trips_through_pillow_and_oiio(tmp_path, channels, shape):
    rng = np.random.default_rng(channels * 100 + shape[0])
    px = rng.integers(0, 256, shape + (channels,), dtype=np.uint8)
    px[0] = 255  # the Up filter wraps modulo 256 below a bright row and above a dark one
    if shape[0] > 1:
        px[1] = 0
    data = encode_png(px, 1)
    got = _pil(data)
    assert np.array_equal(got.reshape(px.shape), px)
    path = tmp_path / "x.png"
    path.write_bytes(data)
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)  # as stored (OIIO premultiplies by default)
    inp = oiio.ImageInput.open(str(path), config)
    try:
        assert inp.spec().nchannels == channels
        assert np.array_equal(np.asarray(inp.read_image(oiio.UINT8)).reshape(px.shape), px)
    finally:
        inp.close()


def test_encode_png_grey_2d_and_levels():
    px = (np.add.outer(np.arange(40), np.arange(50)) % 256).astype(np.uint8)  # a smooth ramp
    fast, small = encode_png(px, 1), encode_png(px, 9)
    assert np.array_equal(_pil(fast), px) and np.array_equal(_pil(small), px)
    assert len(small) <= len(fast)
    assert len(encode_png(px, 0)) > px.size  # stored: every byte and a filter byte a row


def test_up_filter_is_the_difference_to_the_row_above():
    px = np.array([[[10, 200, 3]], [[5, 250, 3]], [[0, 0, 255]]], np.uint8)  # 3 rows, 1 pixel
    f = up_filtered(px)
    assert f.shape == (3, 4) and np.all(f[:, 0] == 2)
    assert f[0, 1:].tolist() == [10, 200, 3]
    assert f[1, 1:].tolist() == [(5 - 10) % 256, 50, 0]
    assert f[2, 1:].tolist() == [(0 - 5) % 256, (0 - 250) % 256, 252]


@pytest.mark.parametrize("bad", [np.zeros((4, 4, 3), np.float32), np.zeros((4, 4, 5), np.uint8),
                                 np.zeros((0, 4, 3), np.uint8), np.zeros((2, 2, 2, 2), np.uint8)])
def test_encode_png_refuses_what_it_cannot_write(bad):
    with pytest.raises(ValueError):
        encode_png(bad, 1)
    with pytest.raises(ValueError, match="level"):
        encode_png(np.zeros((2, 2, 3), np.uint8), 10)


@pytest.mark.parametrize("display_referred", [True, False])
def test_write_image_png_holds_the_8bit_encoding(tmp_path, display_referred):
    """The writer's bytes decode to exactly the code values: round(255 * clip(v)) (or of sRGB(v)),
    half to even, NaN 0, +Inf 1; alpha dropped."""
    rng = np.random.default_rng(2)
    px = (rng.random((20, 30, 4)) * 1.4 - 0.2).astype(np.float32)
    px[0, 0, 0], px[0, 1, 1], px[0, 2, 2] = np.nan, np.inf, -np.inf
    px[1, 0, 0] = 0.5 / 255.0  # a tie: rounds to even (0)
    path = images.write_image(tmp_path / "f.png", px, display_referred=display_referred)
    got = np.asarray(Image.open(path))
    rgb = np.nan_to_num(px[..., :3], nan=0.0, posinf=1.0, neginf=0.0)
    enc = np.clip(rgb, 0, 1) if display_referred else images.linear_to_srgb(px[..., :3])
    want = np.round(enc * 255.0).astype(np.uint8)
    assert got.shape == (20, 30, 3) and np.array_equal(got, want)
    assert np.array_equal(images.encode_8bit(px, display_referred), want)
    if display_referred:
        assert got[0, 0, 0] == 0 and got[0, 1, 1] == 255 and got[0, 2, 2] == 0 and got[1, 0, 0] == 0
    assert not list(tmp_path.glob(".*"))  # atomic: no temp file left behind

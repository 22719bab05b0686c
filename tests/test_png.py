"""The 8-bit PNG writer (OpenImageIO, zlib level 1, Up filter): every decoder reads back the exact pixels."""

from __future__ import annotations

import numpy as np
import OpenImageIO as oiio
import pytest
from PIL import Image

from nodeibl.io import images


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


def test_png_writer_level_and_filter_round_trip_through_oiio(tmp_path):
    px = (np.add.outer(np.arange(40), np.arange(50))[..., None] % 256 / 255.0).repeat(3, axis=2).astype(np.float32)
    path = images.write_image(tmp_path / "ramp.png", px, display_referred=True)
    inp = oiio.ImageInput.open(str(path))
    try:
        got = np.asarray(inp.read_image(oiio.UINT8))
    finally:
        inp.close()
    assert np.array_equal(got, images.encode_8bit(px, True))
    assert images.PNG_COMPRESS_LEVEL == 1

"""Issue 12 follow-up: the fallback .hdr decoder streams (one scanline of input at a time)."""

from __future__ import annotations

import io
import tracemalloc

import numpy as np
import pytest

from nodeibl.errors import InputError
from nodeibl.io.hdr import (
    _xyz_to_rgb,
    decode_pixels,
    decode_stream,
    read_hdr,
    read_header,
    rgbe_to_float,
    scanline_bound,
)
from nodeibl.io.images import write_image


class _SpyFile(io.BytesIO):
    """Records the size of every read."""

    def __init__(self, data: bytes) -> None:
        super().__init__(data)
        self.reads: list[int] = []

    def read(self, n: int = -1) -> bytes:  # type: ignore[override]
        self.reads.append(n)
        return super().read(n)


def _rgbe(tmp_path, px, name="s.hdr"):
    p = tmp_path / name
    write_image(p, px)
    return p


def test_each_read_is_at_most_one_scanline_and_nothing_past_the_pixels(tmp_path):
    rng = np.random.default_rng(3)
    px = rng.random((24, 40, 3), dtype=np.float32) * 50
    p = _rgbe(tmp_path, px)
    data = p.read_bytes() + b"\x07" * 100_000  # trailing junk
    header = read_header(p, data[:65536])
    spy = _SpyFile(data[header.data_offset:])
    rows = decode_stream(p, spy, header)
    assert spy.reads and max(spy.reads) <= scanline_bound(40) and min(spy.reads) >= 0
    assert spy.tell() <= len(data) - 100_000 + scanline_bound(40)  # at most one bound past the last scanline
    np.testing.assert_array_equal(rows, rgbe_to_float(decode_pixels(p, data, header)))
    np.testing.assert_allclose(rows, px, atol=0.4)  # RGBE: 8 mantissa bits of the pixel's largest channel


def test_streaming_read_keeps_only_the_output_alive(tmp_path):
    """A 64x512 flat-RGBE file (fallback magic) behind 64 MiB of trailing bytes: the peak is the
    float output and its float64 XYZ->RGB temporaries, not the file."""
    h, w = 64, 512
    p = tmp_path / "flat.hdr"
    rgbe = np.full((h, w, 4), 128, np.uint8)  # XYZE: only the numpy decoder reads it
    p.write_bytes(b"#?RADIANCE\nFORMAT=32-bit_rle_xyze\n\n" + f"-Y {h} +X {w}\n".encode() + rgbe.tobytes()
                  + b"\0" * (64 * 2**20))
    tracemalloc.start()
    img, _ = read_hdr(p, 2**30)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    out = h * w * 3 * 4
    assert img.shape == (h, w, 3) and np.allclose(img, _xyz_to_rgb(rgbe_to_float(rgbe[:1, :1]))[0, 0])
    assert peak < 6 * out + 8 * scanline_bound(w) + 2**20, peak  # the file is 64 MiB


def test_truncation_mid_stream_names_the_scanline(tmp_path):
    px = np.full((8, 16, 3), 0.25, np.float32)
    p = _rgbe(tmp_path, px)
    data = p.read_bytes()
    header = read_header(p, data)
    cut = tmp_path / "cut.hdr"
    cut.write_bytes(data[:header.data_offset + 60].replace(b"32-bit_rle_rgbe", b"32-bit_rle_xyze"))
    with pytest.raises(InputError, match=r"cut\.hdr: truncated at scanline \d+ of 8"):
        read_hdr(cut, 2**30)


def test_streamed_decoder_matches_openimageio_on_a_real_probe():
    from pathlib import Path

    from nodeibl.io.images import read_image

    path = Path(__file__).resolve().parents[1] / "graphs" / "probes" / "grace.hdr"
    header = read_header(path)
    with open(path, "rb") as fh:
        fh.seek(header.data_offset)
        rows = decode_stream(path, fh, header)
    assert np.array_equal(rows, read_image(path, 2**30)[0])

"""HDRLoad's banded EXR decode (nodeibl.io.images._read_exr): the same pixels as one OpenImageIO
read_image for every channel layout, data windows and tiled files, progress between bands, cancel."""

from __future__ import annotations

import numpy as np
import OpenImageIO as oiio
import pytest

from nodeibl.errors import Cancelled
from nodeibl.io import images
from nodeibl.io.images import read_image

LIMIT = 1 << 30


def write_exr(path, px: np.ndarray, names: list[str], tile: int = 0, origin: tuple[int, int] = (0, 0)) -> None:
    h, w, c = px.shape
    spec = oiio.ImageSpec(w, h, c, oiio.HALF)
    spec.channelnames = tuple(names)
    spec.x, spec.y = origin
    if tile:
        spec.tile_width = spec.tile_height = tile
    spec.attribute("compression", "zip")
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec)
    assert out.write_image(px)
    out.close()


def one_call(path) -> tuple[np.ndarray, list[str]]:
    """The decode before bands: one read_image of every channel (in the reader's channel order)."""
    inp = oiio.ImageInput.open(str(path))
    spec = inp.spec()
    px = inp.read_image(0, 0, 0, spec.nchannels, oiio.FLOAT)
    inp.close()
    return np.asarray(px, np.float32).reshape(spec.height, spec.width, spec.nchannels), list(spec.channelnames)


@pytest.fixture
def small_bands(monkeypatch):
    monkeypatch.setattr(images, "EXR_BAND_ROWS", 7)  # 61 rows: 9 bands, the last one short


def pixels(c: int, h: int = 61, w: int = 40) -> np.ndarray:
    rng = np.random.default_rng(c)
    return (rng.uniform(0, 50, (h, w, c)) ** 2).astype(np.float16).astype(np.float32)


@pytest.mark.parametrize("names, want", [
    (["R", "G", "B"], "RGB"),
    (["R", "G", "B", "A"], "RGBA"),
    (["A", "B", "G", "R"], "RGBA"),  # written out of order
    (["R", "G", "B", "Z"], "RGB"),  # an extra channel is left out
    (["R", "G", "B", "A", "Z", "Y"], "RGBA"),
    (["Z", "R", "G", "B"], "RGB"),
])
def test_banded_decode_is_read_image_with_the_rgba_pick(tmp_path, small_bands, names, want):
    px = pixels(len(names))
    write_exr(tmp_path / "a.exr", px, names)
    got, meta = read_image(tmp_path / "a.exr", LIMIT)
    assert got.flags.c_contiguous and got.dtype == np.float32
    ref, read_names = one_call(tmp_path / "a.exr")
    assert np.array_equal(got, ref[:, :, [read_names.index(c) for c in want]])
    written = {n: px[:, :, i] for i, n in enumerate(names)}
    assert all(np.array_equal(got[:, :, i], written[c]) for i, c in enumerate(want))
    assert meta["channels"] == read_names


def test_data_window_tiled_and_grey_files_decode_as_before(tmp_path, small_bands):
    px = pixels(3)
    write_exr(tmp_path / "w.exr", px, ["R", "G", "B"], origin=(5, 9))
    assert np.array_equal(read_image(tmp_path / "w.exr", LIMIT)[0], px)
    write_exr(tmp_path / "t.exr", px, ["R", "G", "B"], tile=16)
    assert np.array_equal(read_image(tmp_path / "t.exr", LIMIT)[0], px)
    grey = pixels(1)
    write_exr(tmp_path / "y.exr", grey, ["Y"])
    got = read_image(tmp_path / "y.exr", LIMIT)[0]
    assert got.shape == (61, 40, 3) and np.array_equal(got[:, :, 1], grey[:, :, 0])


def test_progress_between_bands_and_a_cancel_stops_the_decode(tmp_path, small_bands):
    write_exr(tmp_path / "a.exr", pixels(3), ["R", "G", "B"])
    seen: list[float] = []
    read_image(tmp_path / "a.exr", LIMIT, progress=seen.append)
    assert len(seen) == 9 and seen[-1] == 1.0 and seen == sorted(seen)

    def cancel(frac: float) -> None:
        if frac > 0.3:
            raise Cancelled("evaluation cancelled")

    with pytest.raises(Cancelled):
        read_image(tmp_path / "a.exr", LIMIT, progress=cancel)


def test_the_memory_check_counts_the_result_and_a_band_per_decoder(tmp_path, small_bands):
    from nodeibl.errors import InputError

    write_exr(tmp_path / "a.exr", pixels(3), ["R", "G", "B"])
    result = 61 * 40 * 3 * 4
    from nodeibl.io import images

    band = images.EXR_DECODERS * 7 * 40 * 3 * 4  # a band in flight per decoder thread
    # a whole-image decode held 6 floats a pixel (every channel + the result): refused at 1.5x the result
    assert read_image(tmp_path / "a.exr", result + band)[0].shape == (61, 40, 3)
    with pytest.raises(InputError, match="more than the"):
        read_image(tmp_path / "a.exr", result + band - 4)
    write_exr(tmp_path / "t.exr", pixels(3), ["R", "G", "B"], tile=16)  # tiled: one call, every channel twice
    with pytest.raises(InputError, match="more than the"):
        read_image(tmp_path / "t.exr", result + band)


def test_a_file_cut_short_is_one_clear_error_from_the_decoder_threads(tmp_path, small_bands):
    # two decoders read alternate bands: the one that meets the missing data reports it, the other
    # stops, and the caller gets one InputError naming the file (no hang, no partial image)
    from nodeibl.errors import InputError

    write_exr(tmp_path / "a.exr", pixels(3), ["R", "G", "B"])
    data = (tmp_path / "a.exr").read_bytes()
    (tmp_path / "cut.exr").write_bytes(data[: len(data) * 2 // 3])
    with pytest.raises(InputError, match="cut.exr"):
        read_image(tmp_path / "cut.exr", LIMIT)
    assert images.EXR_DECODERS >= 2


def test_bands_prefaulted_before_decoding_give_the_same_pixels(tmp_path, monkeypatch):
    # bands of 128 rows x 700 px span whole pages: each is mapped in one call (pages.prefault)
    # just before its decode writes it, which changes no pixel
    px = pixels(3, h=300, w=700)
    write_exr(tmp_path / "big.exr", px, ["R", "G", "B"])
    calls = []

    def recording(a):
        calls.append((a.shape, real(a)))
        return calls[-1][1]

    real = images.prefault
    monkeypatch.setattr(images, "prefault", recording)
    got = read_image(tmp_path / "big.exr", LIMIT)[0]
    assert np.array_equal(got, px)
    assert sorted(s for s, _ in calls) == sorted([(128, 700, 3), (128, 700, 3), (44, 700, 3)])
    assert all(ok for _, ok in calls) or not real(np.empty(1 << 20, np.uint8))  # kernel < 5.14: none

"""KTX2 container: fixed header bytes of the spec, an independent parser, mip order/padding, round trips."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from nodeibl.algo import cubemap
from nodeibl.datatypes import Cube, Image
from nodeibl.errors import InputError
from nodeibl.io import ktx2
from nodeibl.io.images import read_image
from nodeibl.writers import write_value

SPEC_IDENTIFIER = bytes([0xAB, 0x4B, 0x54, 0x58, 0x20, 0x32, 0x30, 0xBB, 0x0D, 0x0A, 0x1A, 0x0A])


def parse(data: bytes) -> dict:
    """A minimal KTX2 parser written from the spec text, independent of nodeibl.io.ktx2."""
    assert data[:12] == SPEC_IDENTIFIER
    names = ("vkFormat", "typeSize", "pixelWidth", "pixelHeight", "pixelDepth", "layerCount", "faceCount",
             "levelCount", "supercompressionScheme")
    h = dict(zip(names, struct.unpack("<9I", data[12:48]), strict=True))
    h["dfdByteOffset"], h["dfdByteLength"], h["kvdByteOffset"], h["kvdByteLength"] = struct.unpack("<4I", data[48:64])
    h["sgdByteOffset"], h["sgdByteLength"] = struct.unpack("<2Q", data[64:80])
    h["levels"] = [struct.unpack("<3Q", data[80 + 24 * i:104 + 24 * i]) for i in range(max(1, h["levelCount"]))]
    (total,) = struct.unpack("<I", data[h["dfdByteOffset"]:h["dfdByteOffset"] + 4])
    h["dfdTotalSize"] = total
    h["dfd"] = data[h["dfdByteOffset"] + 4:h["dfdByteOffset"] + total]
    kv, pos, end = {}, h["kvdByteOffset"], h["kvdByteOffset"] + h["kvdByteLength"]
    while pos < end:
        (n,) = struct.unpack("<I", data[pos:pos + 4])
        key, _, value = data[pos + 4:pos + 4 + n].partition(b"\0")
        kv[key.decode()] = value
        pos += 4 + n + (4 - n % 4) % 4
    assert pos == end
    h["kv"] = kv
    return h


def smooth_cube(n: int) -> np.ndarray:
    """Texel values that identify face and direction: RGB = direction * 10 + face, A = 1."""
    d = cubemap.face_directions(n)
    faces = np.arange(6, dtype=np.float32)[:, None, None, None]
    return np.concatenate([d * 10 + faces, np.ones(d.shape[:3] + (1,), np.float32)], axis=3).astype(np.float32)


def chain(n: int, levels: int, scale: float = 1.0) -> list[np.ndarray]:
    return [smooth_cube(n >> p) * np.float32(scale) for p in range(levels)]


def test_header_bytes_and_dfd_rgba16f():
    levels = chain(16, 5)
    data = ktx2.encode(levels)
    h = parse(data)
    assert data[:12] == SPEC_IDENTIFIER
    assert (h["vkFormat"], h["typeSize"]) == (97, 2)
    assert (h["pixelWidth"], h["pixelHeight"], h["pixelDepth"], h["layerCount"]) == (16, 16, 0, 0)
    assert (h["faceCount"], h["levelCount"], h["supercompressionScheme"]) == (6, 5, 0)
    assert (h["sgdByteOffset"], h["sgdByteLength"]) == (0, 0)
    assert h["dfdByteOffset"] == 80 + 24 * 5 and h["dfdByteLength"] == h["dfdTotalSize"] == 92
    assert h["kvdByteOffset"] == h["dfdByteOffset"] + h["dfdByteLength"]
    dfd = h["dfd"]
    assert struct.unpack("<I", dfd[0:4])[0] == 0  # vendor 0 Khronos, descriptor type 0
    assert struct.unpack("<HH", dfd[4:8]) == (2, 88)  # version 2, block size 24 + 4 * 16
    assert tuple(dfd[8:12]) == (1, 1, 1, 0)  # RGBSDA, BT709, LINEAR, straight alpha
    assert tuple(dfd[16:20]) == (8, 0, 0, 0)  # 8 bytes per texel
    for i, channel in enumerate((0, 1, 2, 15)):
        s = dfd[24 + 16 * i:40 + 16 * i]
        bit_offset, bit_len, ctype = struct.unpack("<HBB", s[:4])
        assert (bit_offset, bit_len + 1) == (16 * i, 16)
        assert ctype == channel | 0xC0  # float, signed
        assert struct.unpack("<II", s[8:16]) == (0xBF800000, 0x3F800000)
    assert h["kv"]["KTXwriter"].startswith(b"nodeibl ") and h["kv"]["KTXwriter"].endswith(b"\0")
    assert list(h["kv"]) == sorted(h["kv"])


def test_levels_smallest_first_aligned_and_full_length():
    levels = chain(32, 6)
    data = ktx2.encode(levels)
    h = parse(data)
    offs = [o for o, _, _ in h["levels"]]
    assert offs == sorted(offs, reverse=True)  # level 0 (largest) is stored last
    assert offs[-1] >= h["kvdByteOffset"] + h["kvdByteLength"]
    for p, (off, length, ulen) in enumerate(h["levels"]):
        n = 32 >> p
        assert length == ulen == 6 * n * n * 8
        assert off % 8 == 0  # lcm(texel block size 8, 4)
    assert offs[0] + h["levels"][0][1] == len(data)
    # consecutive levels are separated by at most the padding
    for p in range(5, 0, -1):
        gap = offs[p - 1] - (offs[p] + h["levels"][p][1])
        assert 0 <= gap < 8
        assert data[offs[p] + h["levels"][p][1]:offs[p - 1]] == b"\0" * gap


def test_level0_faces_equal_the_cube_texels_in_gl_order():
    levels = chain(8, 4)
    h = parse(data := ktx2.encode(levels))
    for p, (off, length, _) in enumerate(h["levels"]):
        n = 8 >> p
        got = np.frombuffer(data, "<f2", count=length // 2, offset=off).reshape(6, n, n, 4)
        np.testing.assert_array_equal(got, levels[p].astype(np.float16))
    # the face of each texel is encoded in its value: +X, -X, +Y, -Y, +Z, -Z order, row 0 = GL t near 0
    off, length, _ = h["levels"][0]
    top = np.frombuffer(data, "<f2", count=length // 2, offset=off).reshape(6, 8, 8, 4).astype(np.float32)
    face = np.round(top[..., 0] - 10 * cubemap.face_directions(8)[..., 0])
    assert (face == np.arange(6)[:, None, None]).all()
    assert top[0, 0, 0, 1] - 0 > 0  # +X row 0 looks toward +Y (GL: t = -ry)
    assert top[0, -1, 0, 1] < 0


def test_rgba32f_where_half_would_overflow():
    levels = chain(4, 3, scale=1e4)  # up to ~1e5 > 65504
    h = parse(ktx2.encode(levels))
    assert (h["vkFormat"], h["typeSize"]) == (109, 4)
    assert tuple(h["dfd"][16:20]) == (16, 0, 0, 0)
    assert all(off % 16 == 0 for off, _, _ in h["levels"])
    assert parse(ktx2.encode(chain(4, 3)))["vkFormat"] == 97


def test_round_trip_exact_with_mips_and_roughness(tmp_path):
    faces = smooth_cube(16)
    mips = tuple(smooth_cube(16 >> p) for p in range(1, 5))
    half_exact = [a.astype(np.float16).astype(np.float32) for a in (faces, *mips)]
    cube = Cube(half_exact[0], mips=tuple(half_exact[1:]), roughness=(0, 0.25, 0.5, 0.75, 1.0))
    path = write_value(cube, tmp_path / "spec.ktx2")
    back = ktx2.read_cube(path)
    assert back.roughness == cube.roughness
    for a, b in zip(back.levels, cube.levels, strict=True):
        np.testing.assert_array_equal(a, b)
    big = Cube(faces * 1e5)  # float32 file: exact for any float32
    np.testing.assert_array_equal(ktx2.read_cube(write_value(big, tmp_path / "big.ktx2")).faces, big.faces)


def test_rgb_and_grey_cubes_get_alpha_one():
    rgb = smooth_cube(4)[..., :3]
    tex = ktx2.decode(ktx2.encode([rgb]))
    np.testing.assert_array_equal(tex.levels[0][..., 3], 1.0)
    grey = ktx2.decode(ktx2.encode([rgb[..., :1]])).levels[0]
    np.testing.assert_allclose(grey[..., 1], rgb[..., 0], rtol=1e-3, atol=1e-3)


def test_hdrload_reads_a_cube_as_strip_and_crosstocube_rebuilds_it(tmp_path):
    from nodeibl.algo import layouts

    faces = smooth_cube(8).astype(np.float16).astype(np.float32)
    write_value(Cube(faces), tmp_path / "c.ktx2")
    pixels, meta = read_image(tmp_path / "c.ktx2", 2**30)
    assert pixels.shape == (8, 48, 4) and meta["layout"] == "strip"
    rebuilt, _ = layouts.image_to_cube(pixels, "strip", 0, "auto")
    np.testing.assert_array_equal(rebuilt, faces)


def test_image_2d_ktx2(tmp_path):
    img = np.linspace(0, 2, 4 * 6 * 3, dtype=np.float32).reshape(4, 6, 3)
    path = write_value(Image(img), tmp_path / "i.ktx2")
    h = parse(path.read_bytes())
    assert (h["faceCount"], h["levelCount"], h["pixelWidth"], h["pixelHeight"]) == (1, 1, 6, 4)
    back, _ = read_image(path, 2**30)
    np.testing.assert_allclose(back[..., :3], img, atol=1e-3)


@pytest.mark.parametrize("damage, message", [
    (lambda d: b"KTX 11" + d[6:], "bad identifier"),
    (lambda d: d[:12] + struct.pack("<I", 37) + d[16:], "vkFormat 37"),
    (lambda d: d[:44] + struct.pack("<I", 2) + d[48:], "supercompression"),
    (lambda d: d[:-10], "truncated"),
    (lambda d: d[:100], "truncated"),
])
def test_bad_files_give_one_line_errors(tmp_path, damage, message):
    data = ktx2.encode(chain(8, 4))
    path = tmp_path / "bad.ktx2"
    path.write_bytes(damage(data))
    with pytest.raises(InputError, match=message) as exc:
        ktx2.read(path)
    assert str(path) in str(exc.value) and "\n" not in str(exc.value)


def test_writer_rejects_a_wrong_mip_size(tmp_path):
    with pytest.raises(InputError, match="mip level 1"):
        ktx2.encode([smooth_cube(8), smooth_cube(2)])


def test_threejs_orientation_is_the_x_mirror_three_undoes(tmp_path):
    """three.js samples a CubeTexture at (-x, y, z): the mirrored file must then show our cube."""
    n = 8
    faces = smooth_cube(n)
    mirrored = ktx2.mirror_x(faces)
    dirs = cubemap.face_directions(n).reshape(-1, 3)
    flipped = dirs * np.array([-1.0, 1.0, 1.0], np.float32)
    three_sees = cubemap.sample_cube(mirrored, flipped, "nearest")
    np.testing.assert_array_equal(three_sees, cubemap.sample_cube(faces, dirs, "nearest"))
    np.testing.assert_array_equal(ktx2.mirror_x(mirrored), faces)
    half = faces.astype(np.float16).astype(np.float32)
    path = ktx2.write_cube(tmp_path / "t.ktx2", Cube(half), orientation="threejs")
    h = parse(data := path.read_bytes())
    off, length, _ = h["levels"][0]
    stored = np.frombuffer(data, "<f2", count=length // 2, offset=off).reshape(6, n, n, 4)
    np.testing.assert_array_equal(stored, ktx2.mirror_x(half))
    np.testing.assert_array_equal(ktx2.read_cube(path).faces, half)  # the reader undoes it
    with pytest.raises(InputError, match="orientation"):
        ktx2.write_cube(tmp_path / "u.ktx2", Cube(half), orientation="dx")


def test_graph_hdrload_ktx2_then_crosstocube_is_the_cube(tmp_path):
    from nodeibl.graph import Graph
    from nodeibl.scheduler import Engine

    faces = smooth_cube(8).astype(np.float16).astype(np.float32)
    write_value(Cube(faces), tmp_path / "c.ktx2")
    g = Graph(tmp_path)
    g.add_node("HDRLoad", "load", {"path": "c.ktx2"})
    g.add_node("CrossToCube", "cube")
    g.connect("load", "image", "cube", "image")
    cube = Engine().evaluate(g, "cube").output("cube", "cube")
    np.testing.assert_array_equal(cube.faces, faces)


def test_damaged_files_never_crash():
    """Truncations and byte flips anywhere give an InputError or a valid texture, nothing else."""
    data = ktx2.encode(chain(4, 3))
    rng = np.random.default_rng(7)
    for cut in range(0, len(data), 7):
        with pytest.raises(InputError):
            ktx2.decode(data[:cut])
    for _ in range(300):
        bad = bytearray(data)
        for i in rng.integers(0, 200, size=3):
            bad[i] = int(rng.integers(0, 256))
        try:
            tex = ktx2.decode(bytes(bad))
        except InputError:
            continue
        assert tex.levels[0].dtype == np.float32

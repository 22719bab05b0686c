"""Issue 12, point 4: resource limits that hold (estimates before allocating, bounded reads and
working sizes)."""

from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest

from nodeibl.datatypes import Cube, Image
from nodeibl.errors import InputError
from nodeibl.graph import Graph
from nodeibl.io.hdr import read_hdr
from nodeibl.io.images import read_image, write_image
from nodeibl.scheduler import Engine


def _refused(ev, nid):
    assert not ev.ok
    err = ev.reports[nid].error
    assert "GiB at its peak" in err and "memory limit" in err, err
    return err


def test_constant_beyond_the_limit_is_refused_before_allocating():
    g = Graph()
    g.add_node("Constant", "c", {"width": 16384, "height": 16384})
    tracemalloc.start()
    ev = Engine(memory_limit=2**30).evaluate(g, "c")
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert "3.00 GiB" in _refused(ev, "c") and peak < 50 * 2**20


def test_cube_conversions_beyond_the_limit_are_refused():
    g = Graph()
    g.add_node("Constant", "c", {"width": 16, "height": 8})
    g.add_node("CrossToCube", "x", {"size": 8192})
    g.add_node("CubeToImage", "i", {"width": 16384})
    g.add_node("CrossToCube", "small", {"size": 8})
    g.connect("c", "image", "x", "image")
    g.connect("c", "image", "small", "image")
    g.connect("small", "cube", "i", "cube")
    eng = Engine(memory_limit=2**30)
    _refused(eng.evaluate(g, "x"), "x")
    _refused(eng.evaluate(g, "i"), "i")
    assert eng.evaluate(g, "small").ok  # small ones still run


def _exr_channels(path, n: int, w: int = 64, h: int = 32):
    import OpenImageIO as oiio

    spec = oiio.ImageSpec(w, h, n, oiio.FLOAT)
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), spec)
    out.write_image(np.ones((h, w, n), np.float32))
    out.close()


def test_many_channel_exr_is_estimated_with_its_real_channel_count(tmp_path):
    _exr_channels(tmp_path / "deep.exr", 64)
    limit = 64 * 32 * 4 * 16  # plenty for 4 channels, not for 64
    with pytest.raises(InputError, match="more than the"):
        read_image(tmp_path / "deep.exr", limit)
    _exr_channels(tmp_path / "rgba.exr", 4)
    assert read_image(tmp_path / "rgba.exr", limit)[0].shape == (32, 64, 4)


def _rgbe_file(path, px, xyze: bool = False):
    """A Radiance file; as `32-bit_rle_xyze` only the numpy fallback decoder reads it."""
    write_image(path, px)
    data = path.read_bytes()
    if xyze:
        data = data.replace(b"32-bit_rle_rgbe", b"32-bit_rle_xyze", 1)
    path.write_bytes(data)


def test_fallback_decoder_does_not_read_trailing_bytes(tmp_path):
    px = np.full((4, 16, 3), 0.5, np.float32)
    p = tmp_path / "t.hdr"
    _rgbe_file(p, px, xyze=True)
    with open(p, "r+b") as fh:
        fh.truncate(p.stat().st_size + 256 * 2**20)  # 256 MiB of trailing (sparse) zero bytes
    tracemalloc.start()
    img, _ = read_hdr(p, 2**30)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    from nodeibl.io.hdr import _xyz_to_rgb

    np.testing.assert_allclose(img, _xyz_to_rgb(px), rtol=1e-2)
    assert peak < 16 * 2**20


def test_rle_width_marker_mismatch_is_an_error_not_flat_data(tmp_path):
    from nodeibl.io.hdr import decode_pixels, read_header

    px = np.full((2, 16, 3), 0.5, np.float32)
    p = tmp_path / "m.hdr"
    _rgbe_file(p, px)
    data = bytearray(p.read_bytes())
    hdr = read_header(p)
    assert data[hdr.data_offset:hdr.data_offset + 4] == bytes([2, 2, 0, 16])
    data[hdr.data_offset + 3] = 17  # the marker claims 17 pixels, the header 16
    with pytest.raises(InputError, match="declares width 17"):
        decode_pixels(p, bytes(data), hdr)


def test_tall_thin_probe_has_a_bounded_working_size():
    from nodeibl.algo import irradiance

    img = np.full((8192, 4, 3), 2.0, np.float32)
    tracemalloc.start()
    dirs, power = irradiance.latlong_source(img, 64)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 64 * 2**20  # was a 16384x8192 up-sample (1.5 GiB)
    np.testing.assert_allclose(power.sum(axis=0), 4 * math.pi * 2.0, rtol=1e-3)


def test_tall_thin_probe_through_diffuse_convolve_and_median_cut_is_bounded():
    g = Graph()
    g.add_node("Constant", "c", {"width": 4, "height": 8192, "color": [1.0, 1.0, 1.0]})
    g.add_node("DiffuseConvolve", "d", {"method": "exact", "size": 4})
    g.add_node("MedianCut", "m", {"count": 8})
    g.connect("c", "image", "d", "image")
    g.connect("c", "image", "m", "image")
    tracemalloc.start()
    ev = Engine(memory_limit=2**29).evaluate(g, ["d", "m"])
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert ev.ok and peak < 256 * 2**20  # was a 16384x8192 working copy (11.9 GB RSS in the report)
    np.testing.assert_allclose(ev.output("d", "irradiance").faces, 1.0, rtol=2e-2)
    np.testing.assert_allclose(ev.output("m", "lights").colors.sum(axis=0), 4 * math.pi, rtol=1e-3)


@pytest.mark.parametrize("node, layout, shape", [
    ("CrossToCube", "latlong", (128, 256, 3)), ("CrossToCube", "angular", (128, 128, 3)),
    ("CrossToCube", "vertical_cross", (256, 192, 3)), ("CubeToImage", "latlong", (6, 64, 64, 3)),
    ("CubeToImage", "vertical_cross", (6, 64, 64, 3)), ("CubeToImage", "angular", (6, 64, 64, 3)),
])
def test_peak_estimates_are_not_below_what_the_nodes_allocate(node, layout, shape):
    _measure(node, layout, shape)


@pytest.mark.parametrize("src, size, levels", [(128, 256, 2), (256, 128, 2), (128, 128, 1)])
def test_specular_peak_estimate_covers_its_allocations(src, size, levels):
    _measure("SpecularConvolve", None, (6, src, src, 3), {"size": size, "levels": levels, "samples": 2})


@pytest.mark.parametrize("method, size", [("sh9", 96), ("exact", 16)])
def test_diffuse_peak_estimate_covers_its_allocations(method, size):
    _measure("DiffuseConvolve", None, (128, 256, 3), {"method": method, "size": size}, "image")


def test_specular_at_its_documented_maximum_is_refused_up_front():
    g = Graph()
    g.add_node("Constant", "c", {"width": 64, "height": 32})
    g.add_node("CrossToCube", "x", {"size": 16})
    g.add_node("SpecularConvolve", "s", {"size": 2048, "levels": 12, "samples": 4096})
    g.connect("c", "image", "x", "image")
    g.connect("x", "cube", "s", "cube")
    _refused(Engine(memory_limit=2 * 2**30).evaluate(g, "s"), "s")


def _measure(node, layout, shape, extra=None, port=None):
    """Measured with tracemalloc (numpy reports its buffers): the estimate must cover the real peak
    (else the limit does not hold) and not be absurdly above it (else it refuses real work)."""
    from pathlib import Path

    from nodeibl import registry
    from nodeibl.context import CancelToken, ComputeContext

    rng = np.random.default_rng(1)
    data = rng.random(shape, dtype=np.float32)
    if port == "image":
        inputs = {"image": Image(data), "cube": None}
    else:
        inputs = {"image": Image(data)} if node == "CrossToCube" else {"cube": Cube(data)}
    if extra is None:
        params = {"layout": layout, "filter": "auto", **({"size": 0} if node == "CrossToCube" else {"width": 0})}
    else:
        params = {**registry.get(node).defaults(), **extra}
    cls = registry.get(node)
    estimate = cls.peak_bytes(params, inputs)
    tracemalloc.start()
    cls().compute(ComputeContext("n", node, Path("."), CancelToken()), inputs, params)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak <= 1.1 * estimate <= 8 * peak, (peak, estimate)


# ------------------------------------------------------------------------------ OBJ (point 8)


def _obj(tmp_path, text):
    p = tmp_path / "m.obj"
    p.write_text(text)
    return p


def test_obj_23_digit_index_names_its_line(tmp_path):
    from nodeibl.algo.obj import load_obj

    p = _obj(tmp_path, "v 0 0 0\nv 1 0 0\nv 0 1 0\n\nf 1 2 12345678901234567890123\n")
    with pytest.raises(InputError, match=r"m.obj:5: face index 12345678901234567890123?.*out of range"):
        load_obj(p)


def test_obj_fifo_is_refused(tmp_path):
    import os

    from nodeibl.algo.obj import load_obj

    os.mkfifo(tmp_path / "pipe.obj")
    with pytest.raises(InputError, match="FIFO"):
        load_obj(tmp_path / "pipe.obj")


def test_large_non_convex_polygon_triangulates_exactly(tmp_path):
    """A 2000-point star: n-2 triangles, every one wound like the polygon, areas summing to its area."""
    from nodeibl.algo.obj import ear_clip

    n = 2000
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = np.where(np.arange(n) % 2 == 0, 1.0, 0.4)
    pts = np.stack([r * np.cos(t), r * np.sin(t), np.zeros(n)], -1)
    tris = np.array(ear_clip(pts))
    assert tris.shape == (n - 2, 3)
    a, b, c = pts[tris[:, 0]], pts[tris[:, 1]], pts[tris[:, 2]]
    signed = np.cross(b - a, c - a)[:, 2] / 2
    assert np.all(signed > 0)  # the polygon is counter-clockwise; so is every triangle
    x, y = pts[:, 0], pts[:, 1]
    area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    assert abs(signed.sum() - area) < 1e-9 * n


def test_temp_file_of_a_killed_writer_is_removed_by_the_next_write(tmp_path):
    import signal
    import subprocess
    import sys

    code = ("import time, sys; from nodeibl.io.atomic import atomic_path\n"
            "with atomic_path(sys.argv[1]) as tmp:\n"
            "    tmp.write_bytes(b'partial'); print(tmp, flush=True); time.sleep(60)\n")
    proc = subprocess.Popen([sys.executable, "-c", code, str(tmp_path / "out.png")], stdout=subprocess.PIPE, text=True)
    left = proc.stdout.readline().strip()
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    from pathlib import Path

    assert Path(left).exists() and Path(left).parent == tmp_path
    from nodeibl.io.atomic import atomic_write_bytes

    atomic_write_bytes(tmp_path / "out.png", b"done")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.png"]


def test_render_beyond_the_limit_is_refused_before_gl_allocates():
    g = Graph()
    g.add_node("RenderToFBO", "r", {"width": 8192, "height": 8192, "samples": 8, "format": "rgba32f"})
    err = _refused(Engine(memory_limit=2**30).evaluate(g, "r"), "r")
    assert "GiB" in err
    g2 = Graph()
    g2.add_node("RenderToFBO", "r", {"width": 8, "height": 8, "samples": 0})
    assert Engine(memory_limit=2**30).evaluate(g2, "r").ok


def test_render_estimate_counts_the_shadow_atlas():
    from nodeibl import registry
    from nodeibl.datatypes import Lights, Mesh, Object

    cls = registry.get("RenderToFBO")
    params = {**cls.defaults(), "width": 8, "height": 8, "shadow_lights": 256, "shadow_size": 4096}
    mesh = Mesh(np.zeros((3, 3)), np.tile([0.0, 0.0, 1.0], (3, 1)), np.zeros((3, 2)), np.array([[0, 1, 2]]))
    lights = Lights(np.tile([0.0, 1.0, 0.0], (300, 1)), np.ones((300, 3)))
    obj = Object(mesh, "pbr")
    with_atlas = cls.peak_bytes(params, {"objects": [obj], "lights": lights, "background": None})
    without = cls.peak_bytes(params, {"objects": [], "lights": lights, "background": None})
    assert with_atlas - without == (16 * 4096) ** 2 * 4  # 256 tiles of 4096^2 depth32f

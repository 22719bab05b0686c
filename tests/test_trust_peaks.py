"""Issue 12 follow-up: per-node peak-memory estimates (`peak_bytes`) for the tone, lens, display,
compositing, median-cut, merge and mesh nodes, calibrated with tracemalloc (numpy reports its
buffers): the estimate covers the real peak (else the limit does not hold) and is not absurdly above
it (else it refuses real work); a node over the limit is refused up front with the estimate."""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from nodeibl import registry
from nodeibl.context import CancelToken, ComputeContext
from nodeibl.datatypes import Cube, Image
from nodeibl.errors import InputError
from nodeibl.graph import Graph
from nodeibl.scheduler import Engine

RNG = np.random.default_rng(7)


def _img(h, w, c=3, scale=4.0, meta=None):
    return Image(RNG.random((h, w, c), dtype=np.float32) * scale, meta or {})


def _peak(node, inputs, extra, base=Path(".")):
    cls = registry.get(node)
    params = {**cls.defaults(), **extra}
    estimate = cls.peak_bytes(params, inputs)
    ctx = lambda: ComputeContext("n", node, base, CancelToken())  # noqa: E731
    cls().compute(ctx(), inputs, params)  # warm: GL context, lazy imports, OCIO config
    tracemalloc.start()
    cls().compute(ctx(), inputs, params)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak, estimate


def _check(node, inputs, extra=None, base=Path(".")):
    peak, estimate = _peak(node, inputs, extra or {}, base)
    assert peak <= 1.1 * estimate <= 8 * peak, (node, extra, peak, estimate)


TONE = [("SCurve", {}), ("SCurve", {"adapt": True}), ("Retinex", {}), ("Bloom", {}),
        ("Bloom", {"method": "seed"}), ("Exposure", {})]


@pytest.mark.parametrize("backend", ["numpy", "gpu"])
@pytest.mark.parametrize("node, extra", TONE)
@pytest.mark.parametrize("shape", [(48, 96, 3), (128, 256, 4)])
def test_tone_node_estimates(node, extra, backend, shape):
    _check(node, {"image": _img(*shape)}, {**extra, "backend": backend})


@pytest.mark.parametrize("shape", [(48, 96, 3), (128, 256, 4)])
def test_lens_and_display_estimates(shape):
    h, w, _c = shape
    depth = Image(3.0 + RNG.random((h, w, 1), dtype=np.float32) * 5, {"camera": {"fov": 45.0}})
    _check("DepthOfField", {"image": _img(*shape), "depth": depth}, {"max_radius": 8})
    _check("Glare", {"image": _img(*shape)}, {"length": 60.0, "streaks": 6})
    _check("DisplayTransform", {"image": _img(*shape)})


@pytest.mark.parametrize("columns, sizes", [(0, [(48, 96)] * 3), (2, [(128, 64), (16, 200), (64, 64), (8, 8)])])
def test_contact_sheet_estimate_follows_the_real_layout(columns, sizes):
    _check("ContactSheet", {"images": [_img(h, w) for h, w in sizes]}, {"columns": columns, "labels": "a,b,c"})


@pytest.mark.parametrize("source, extra", [
    ("image", {"count": 32}), ("image", {"count": 32, "method": "variance", "overlay_width": 64}),
    ("cube", {"count": 16}), ("tall", {"count": 8}),
])
def test_median_cut_estimate(source, extra):
    if source == "cube":
        inputs = {"image": None, "cube": Cube(RNG.random((6, 64, 64, 3), dtype=np.float32))}
    elif source == "tall":
        inputs = {"image": _img(2048, 8), "cube": None}
    else:
        inputs = {"image": _img(256, 512), "cube": None}
    _check("MedianCut", inputs, extra)


@pytest.mark.parametrize("response, n", [("debevec", 3), ("robertson", 2), ("srgb", 4)])
def test_merge_exposures_estimate(response, n):
    brackets = [Image(np.clip(RNG.random((64, 128, 3), dtype=np.float32) * k, 0, 1), {"colorspace": "linear"})
                for k in np.linspace(0.5, 2.0, n)]
    times = ",".join(str(0.01 * 2**i) for i in range(n))
    _check("MergeExposures", {"images": brackets}, {"exposure_times": times, "response": response})


@pytest.mark.parametrize("shape, sub", [("sphere", 48), ("torus", 48), ("teapot", 12), ("cube", 16)])
def test_mesh_estimate(shape, sub):
    _check("Mesh", {}, {"shape": shape, "subdivisions": sub})


def test_obj_estimate_and_refusal(tmp_path):
    from nodeibl.nodes.mesh import obj_peak_bytes

    n = 4000
    pts = RNG.random((n, 3))
    text = "".join(f"v {a:.6f} {b:.6f} {c:.6f}\n" for a, b, c in pts)
    text += "".join(f"f {i + 1} {i + 2} {i + 3} {i + 4}\n" for i in range(n - 4))
    p = tmp_path / "m.obj"
    p.write_text(text)
    cls = registry.get("Mesh")
    params = {**cls.defaults(), "shape": "obj", "path": "m.obj"}
    ctx = ComputeContext("m", "Mesh", tmp_path, CancelToken())
    tracemalloc.start()
    cls().compute(ctx, {}, params)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    estimate = obj_peak_bytes(p.stat().st_size)
    assert peak <= 1.1 * estimate <= 8 * peak, (peak, estimate)
    small = ComputeContext("m", "Mesh", tmp_path, CancelToken(), memory_limit=estimate // 2)
    with pytest.raises(InputError, match=r"would need about .* GiB at its peak \(estimate\), more than the"):
        cls().compute(small, {}, params)


@pytest.mark.parametrize("node, params", [
    ("Mesh", {"shape": "teapot", "subdivisions": 256}),  # ~1.6 GB: refused before building
    ("Mesh", {"shape": "sphere", "subdivisions": 256}),
])
def test_generated_mesh_over_the_limit_is_refused_up_front(node, params):
    g = Graph()
    g.add_node(node, "n", params)
    ev = Engine(memory_limit=32 * 2**20).evaluate(g, "n")
    rep = ev.reports["n"]
    assert rep.status == "error" and "at its peak (estimate)" in rep.error and "0.03 GiB memory limit" in rep.error


def test_tone_chain_over_the_limit_is_refused_with_estimate_and_limit():
    g = Graph()
    g.add_node("Constant", "c", {"width": 1024, "height": 512})
    g.add_node("Retinex", "r", {"backend": "numpy"})
    g.connect("c", "image", "r", "image")
    ev = Engine(memory_limit=48 * 2**20).evaluate(g, "r")
    rep = ev.reports["r"]
    assert ev.reports["c"].status == "computed"
    assert rep.status == "error" and "would need about 0.06 GiB" in rep.error and "0.05 GiB memory limit" in rep.error


def test_depth_of_field_estimate_counts_the_padding_of_a_wide_radius():
    h, w = 64, 80
    depth = Image(np.full((h, w, 1), 0.08, np.float32) + RNG.random((h, w, 1), dtype=np.float32) * 0.2,
                  {"camera": {"fov": 45.0}})
    # f/0.5, focused at 3.5 m, everything within 0.3 m: the nearest discs hit the 24 px cap, so the
    # copies are padded by 24 on each side
    _check("DepthOfField", {"image": _img(h, w), "depth": depth}, {"max_radius": 24, "f_stop": 0.5})


def test_disc_area_table_is_built_in_blocks_with_the_same_sums():
    from nodeibl.algo import dof

    radius = 20
    r, area = dof._disc_areas(radius)
    dy, dx = np.mgrid[-radius - 1:radius + 2, -radius - 1:radius + 2]
    dist = np.sqrt(dx * dx + dy * dy).ravel()
    whole = np.clip(r[:, None] - dist[None, :] + 0.5, 0.0, 1.0).sum(axis=1)  # the one-table version
    assert np.array_equal(area, whole)
    tracemalloc.start()
    dof._disc_areas(64)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 40 * 2**20  # was 1.1 GB

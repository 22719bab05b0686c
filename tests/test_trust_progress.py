"""Issue 12 follow-up: long nodes report progress inside their loops and stop on cancellation there
(ComputeContext.progress is also the cancellation point). One test per node changed: the reports
rise to near the end, and a cancel requested at an early report stops the node at the next one."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from nodeibl import registry
from nodeibl.context import CancelToken, ComputeContext
from nodeibl.datatypes import Cube, Image
from nodeibl.errors import Cancelled

RNG = np.random.default_rng(5)


def _run(node, inputs, extra, base=Path("."), cancel_at=None):
    """(progress fractions seen, outputs or None when cancelled)."""
    token = CancelToken()
    seen: list[float] = []

    def report(fraction: float, _message: str) -> None:
        seen.append(fraction)
        if cancel_at is not None and len(seen) >= cancel_at:
            token.cancel()

    cls = registry.get(node)
    ctx = ComputeContext("n", node, base, token, report)
    params = {**cls.defaults(), **extra}
    try:
        return seen, cls().compute(ctx, inputs, params)
    except Cancelled:
        return seen, None


def _check(node, inputs, extra, base=Path("."), least=3, cancel_at=2):
    seen, outs = _run(node, inputs, extra, base)
    assert outs is not None and len(seen) >= least, seen
    assert all(b >= a for a, b in zip(seen, seen[1:], strict=False)) and seen[-1] >= 0.85, seen
    stopped, none = _run(node, inputs, extra, base, cancel_at=cancel_at)
    assert none is None and len(stopped) == cancel_at < len(seen)  # stopped at the very next report
    return outs


def test_glare_reports_each_ray_and_stops_between_rays():
    _check("Glare", {"image": Image(RNG.random((32, 48, 3), dtype=np.float32) * 4)},
           {"streaks": 6, "backend": "numpy"}, least=6)  # the numpy loop; the GL pass is one draw per ray


def test_merge_exposures_reports_the_response_and_each_bracket():
    brackets = [Image(np.clip(RNG.random((24, 32, 3), dtype=np.float32) * k, 0, 1), {"colorspace": "linear"})
                for k in (0.5, 1.0, 2.0, 4.0)]
    outs = _check("MergeExposures", {"images": brackets}, {"exposure_times": "1/60,1/30,1/15,1/8"}, least=5)
    assert np.isfinite(outs["image"].pixels).all()


def test_display_transform_reports_chunks_and_matches_the_unchunked_result():
    from nodeibl.algo import ocio

    img = Image(RNG.random((384, 1024, 3), dtype=np.float32))  # three OCIO chunks
    outs = _check("DisplayTransform", {"image": img}, {}, least=4)
    sel = ocio.resolve("", "", "", "", ocio.DEFAULT_COLORSPACE)
    whole = img.pixels.copy()
    ocio.processor(sel).getDefaultCPUProcessor().applyRGB(whole.reshape(-1, 3))
    np.testing.assert_array_equal(outs["image"].pixels, whole)


def test_obj_mesh_reports_while_parsing_and_stops_mid_file(tmp_path, monkeypatch):
    from nodeibl.algo import obj

    monkeypatch.setattr(obj, "PROGRESS_LINES", 100)
    n = 600
    text = "".join(f"v {i} {i % 7} {i % 3}\n" for i in range(n))
    text += "".join(f"f {i + 1} {i + 2} {i + 3}\n" for i in range(n - 2))
    (tmp_path / "m.obj").write_text(text)
    outs = _check("Mesh", {}, {"shape": "obj", "path": "m.obj"}, base=tmp_path, least=8, cancel_at=3)
    assert len(outs["mesh"].indices) == n - 2


def test_hdr_fallback_decoder_reports_scanline_bands_and_stops(tmp_path):
    from nodeibl.io.images import write_image

    p = tmp_path / "x.hdr"
    write_image(p, RNG.random((256, 64, 3), dtype=np.float32))
    p.write_bytes(p.read_bytes().replace(b"32-bit_rle_rgbe", b"32-bit_rle_xyze", 1))  # numpy decoder only
    outs = _check("HDRLoad", {}, {"path": "x.hdr"}, base=tmp_path, least=4)
    assert outs["image"].pixels.shape == (256, 64, 3)


def test_exact_diffuse_convolve_reports_output_blocks():
    cube = Cube(RNG.random((6, 32, 32, 3), dtype=np.float32))
    _check("DiffuseConvolve", {"cube": cube, "image": None}, {"method": "exact", "size": 32}, least=4, cancel_at=3)


@pytest.mark.parametrize("workers", [1, 2])
def test_ocio_apply_progress_covers_every_chunk(monkeypatch, workers):
    from nodeibl.algo import ocio

    monkeypatch.setattr(ocio.os, "cpu_count", lambda: workers)
    sel = ocio.resolve("", "", "", "", ocio.DEFAULT_COLORSPACE)
    seen: list[float] = []
    rgb = RNG.random((3 * ocio.CHUNK // 1024, 1024, 3), dtype=np.float32)
    out = ocio.apply(sel, rgb, progress=seen.append)
    assert seen == [k / 3 for k in range(1, 4)]
    np.testing.assert_array_equal(out, ocio.apply(sel, rgb))


def test_depth_of_field_reports_each_row_of_taps():
    h, w = 48, 64
    depth = Image(np.full((h, w, 1), 0.3, np.float32) + RNG.random((h, w, 1), dtype=np.float32) * 9,
                  {"camera": {"fov": 45.0}})  # near pixels: discs of up to ~10 px, capped at 4
    img = Image(RNG.random((h, w, 3), dtype=np.float32))
    _check("DepthOfField", {"image": img, "depth": depth}, {"max_radius": 4, "f_stop": 0.5, "backend": "numpy"},
           least=5)


def test_teapot_reports_its_stages_and_stops_between_them():
    outs = _check("Mesh", {}, {"shape": "teapot", "subdivisions": 6}, least=5, cancel_at=3)
    assert len(outs["mesh"].indices) > 32 * 6 * 6

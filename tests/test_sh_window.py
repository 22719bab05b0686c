"""DiffuseConvolve `window = auto`: cmgen's sinc^4 SH windowing removes negative irradiance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nodeibl.algo import cubemap, sh
from nodeibl.testing import run_node


def test_sinc_window_values():
    assert sh.sinc_window(0, 2.0) == 1.0
    assert sh.sinc_window(2, 2.0) == 0.0 and sh.sinc_window(3, 2.5) == 0.0
    x = math.pi / 13.0
    assert sh.sinc_window(1, 13.0) == pytest.approx((math.sin(x) / x) ** 4)
    c = np.ones((9, 3))
    w = sh.windowed(c, 13.0)
    assert np.all(w[0] == 1) and np.allclose(w[1:4], sh.sinc_window(1, 13.0))
    assert np.allclose(w[4:], sh.sinc_window(2, 13.0))


def test_auto_window_removes_negative_irradiance(probes_dir):
    img = run_node("HDRLoad", path=str(probes_dir / "ennis.hdr"))[0]["image"]
    raw, _ = run_node("DiffuseConvolve", {"image": img}, method="sh9")
    out, ctx = run_node("DiffuseConvolve", {"image": img}, method="sh9", window="auto")
    assert raw["irradiance"].faces.min() < 0  # ennis rings below zero unwindowed
    assert ctx.stats["sh_negative"] is False and out["irradiance"].faces.min() >= 0.0
    assert 1.0 < ctx.stats["sh_window_cutoff"] < 13.0  # needed more than the mild default window
    assert np.array_equal(out["sh"].coefficients, raw["sh"].coefficients)  # the sh output is unwindowed
    # the mean (band 0) is untouched: the windowed irradiance keeps the probe's average
    w = cubemap.texel_solid_angles(32)[None]
    mean = lambda f: float((f[..., 1] * w).sum() / (6 * w.sum()))  # noqa: E731
    assert mean(out["irradiance"].faces) == pytest.approx(mean(raw["irradiance"].faces), rel=1e-3)


def test_auto_window_is_mild_where_nothing_is_negative(probes_dir):
    img = run_node("HDRLoad", path=str(probes_dir / "uffizi.hdr"))[0]["image"]
    _, ctx = run_node("DiffuseConvolve", {"image": img}, method="sh9", window="auto")
    assert ctx.stats["sh_window_cutoff"] == 13.0
    assert ctx.stats["sh9_rel_rms_vs_exact"] > ctx.stats["sh9_rel_rms_vs_exact_unwindowed"]  # the blur it costs

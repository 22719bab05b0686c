"""Compare: the numbers on images whose errors are known exactly."""

from __future__ import annotations

import numpy as np
import pytest

from nodeibl.algo import compare as cmp
from nodeibl.datatypes import Image
from nodeibl.errors import InputError
from nodeibl.testing import run_node


def images(w=12, h=9):
    ref = np.ones((h, w, 4), np.float32)
    ref[..., :3] = [0.5, 1.0, 2.0]
    test = ref.copy()
    test[:, : w // 2, :3] *= 1.2  # left half 20 % brighter
    test[:, w // 2:, :3] *= 0.9  # right half 10 % darker
    return test, ref


def test_stats_are_exact():
    test, ref = images()
    out, ctx = run_node("Compare", {"image": Image(test), "reference": Image(ref)}, grid=2)
    s = ctx.stats
    assert s["pixels"] == 12 * 9
    assert s["mean"] == pytest.approx((0.2 - 0.1) / 2, abs=1e-6)
    assert s["rms"] == pytest.approx(np.sqrt((0.04 + 0.01) / 2), abs=1e-6)
    assert s["luminance_ratio"] == pytest.approx(1.05, abs=1e-6)
    assert s["max_abs"] == pytest.approx(0.2, abs=1e-6)
    left = [r for r in s["regions"] if r["region"][0] == 0]
    assert len(s["regions"]) == 4 and all(r["mean"] == pytest.approx(0.2, abs=1e-6) for r in left)
    img = out["image"].pixels
    assert img.shape == (9, 12, 3)
    assert np.allclose(img[0, 0], cmp.POSITIVE)  # +20 % saturates at scale 0.1: red
    assert np.allclose(img[0, -1], cmp.NEGATIVE)  # -10 %: fully blue


def test_heat_map_midpoint_and_outside():
    err = np.array([[0.0, 0.05, -0.05, np.nan]])
    m = cmp.heat_map(err, 0.1)
    assert np.allclose(m[0, 0], 1.0)
    assert np.allclose(m[0, 1], (cmp.NEUTRAL + cmp.POSITIVE) / 2)
    assert np.allclose(m[0, 2], (cmp.NEUTRAL + cmp.NEGATIVE) / 2)
    assert np.allclose(m[0, 3], cmp.OUTSIDE)


def test_partial_coverage_is_left_out():
    test, ref = images()
    ref[0, :, 3] = 0.5  # a half-covered (silhouette) row
    test[1, :, 3] = 0.0
    test[2, 0, :3] = np.nan
    _, ctx = run_node("Compare", {"image": Image(test), "reference": Image(ref)})
    assert ctx.stats["pixels"] == 12 * 7 - 1
    rgb_only = run_node("Compare", {"image": Image(test[..., :3]), "reference": Image(ref[..., :3])})[1]
    assert rgb_only.stats["pixels"] == 12 * 9 - 1  # no alpha: every finite pixel


def test_flip_option():
    test, ref = images()
    out, ctx = run_node("Compare", {"image": Image(ref), "reference": Image(ref)}, map="flip")
    assert ctx.stats["flip_mean"] == pytest.approx(0.0, abs=1e-6)
    _, ctx2 = run_node("Compare", {"image": Image(test), "reference": Image(ref)}, map="flip")
    assert ctx2.stats["flip_mean"] > 0.01
    assert out["image"].pixels.shape == (9, 12, 3)


def test_bad_input_is_named():
    test, ref = images()
    with pytest.raises(InputError, match="reference: size"):
        run_node("Compare", {"image": Image(test), "reference": Image(ref[:4])})
    with pytest.raises(InputError, match="reference"):
        run_node("Compare", {"image": Image(test)})
    _, ctx = run_node("Compare", {"image": Image(test), "reference": Image(np.zeros_like(ref))})
    assert ctx.stats["pixels"] == 0 and ctx.messages

"""Box mips by halving equal `pyramid.reduce_cube` (to float32 rounding) and keep a constant map."""

from __future__ import annotations

import numpy as np
import pytest

from nodeibl.algo import box_mips, pyramid


@pytest.mark.parametrize("n", [2, 8, 64])
def test_halve_cube_is_reduce_cube(n):
    src = np.random.default_rng(n).random((6, n, n, 3)).astype(np.float32) * 100.0
    a = box_mips.halve_cube(src)
    b = pyramid.reduce_cube(src, n // 2)
    assert a.shape == b.shape and a.dtype == np.float32
    assert np.abs(a / b - 1.0).max() < 2e-6
    const = np.full((6, n, n, 1), 0.7, np.float32)
    assert np.allclose(box_mips.halve_cube(const), 0.7, rtol=1e-6)


@pytest.mark.parametrize(("n", "size"), [(64, 16), (64, 8), (64, 1), (48, 12), (48, 16), (64, 64), (32, 64)])
def test_reduce_pow2_is_reduce_cube(n, size):
    src = np.random.default_rng(size).random((6, n, n, 3)).astype(np.float32) * 10.0 + 0.01
    a = box_mips.reduce_pow2(src, size)
    b = pyramid.reduce_cube(src, size)
    assert a.shape == b.shape and a.dtype == np.float32
    assert np.abs(a / b - 1.0).max() < 4e-6
    # energy (sum L dw) is the source's
    from nodeibl.algo import cubemap

    e_a = (a * cubemap.texel_solid_angles(a.shape[1])[..., None]).sum()
    e_s = (src * cubemap.texel_solid_angles(n)[..., None]).sum()
    assert e_a == pytest.approx(e_s, rel=1e-5)

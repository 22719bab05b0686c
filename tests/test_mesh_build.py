"""The teapot's faster build is the old one bit for bit: `patch_sum` against np.einsum and
`unique_rows` against np.unique(axis=0), then the whole mesh with the old calls swapped back in."""

from __future__ import annotations

import numpy as np
import pytest

from nodeibl.algo import mesh as meshalgo
from nodeibl.algo import shapes, teapot


def _einsum(wa, wb, cp):
    return np.einsum("ai,bj,pijk->pabk", wa, wb, cp)


def _np_unique_rows(keys):
    _, first, inv = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    return first, inv.reshape(-1)


@pytest.mark.parametrize("shape", [(1, 1, 1), (5, 7, 9), (32, 17, 17), (3, 65, 2)])
def test_patch_sum_is_einsum_bit_for_bit(shape) -> None:
    rng = np.random.default_rng(sum(shape))
    p, a, b = shape
    cp = rng.normal(size=(p, 4, 4, 3)) * 10.0 ** rng.integers(-3, 4, size=(p, 4, 4, 3))
    wa, wb = rng.normal(size=(a, 4)), rng.normal(size=(b, 4))
    got = teapot.patch_sum(wa, wb, cp)
    assert got.shape == (p, a, b, 3) and got.flags.c_contiguous
    assert np.array_equal(got, _einsum(wa, wb, cp))
    g = np.linspace(0.0, 1.0, a)  # the teapot's own weights and control points
    bern, dbern = teapot._bernstein(g)
    real = teapot.control_points()
    assert np.array_equal(teapot.patch_sum(dbern, bern, real), _einsum(dbern, bern, real))


@pytest.mark.parametrize("n,k,span", [(0, 3, 4), (1, 1, 4), (2000, 1, 50), (2000, 4, 3), (5000, 6, 2)])
def test_unique_rows_is_numpy_unique(n, k, span) -> None:
    rng = np.random.default_rng(n + k)
    keys = rng.integers(-span, span, size=(n, k)).astype(np.int64)
    first, inv = meshalgo.unique_rows(keys)
    want_first, want_inv = _np_unique_rows(keys)
    assert np.array_equal(first, want_first) and np.array_equal(inv, want_inv)
    if n:
        assert np.array_equal(keys[first][inv], keys)  # every row maps back to its own value


@pytest.mark.parametrize("subdivisions", [1, 3, 16, 40])
def test_the_teapot_is_the_einsum_and_np_unique_build(monkeypatch, subdivisions) -> None:
    fast = shapes.make("teapot", subdivisions)
    monkeypatch.setattr(teapot, "patch_sum", _einsum)
    monkeypatch.setattr(teapot, "unique_rows", _np_unique_rows)
    monkeypatch.setattr(meshalgo, "unique_rows", _np_unique_rows)  # weld_normals'
    old = shapes.make("teapot", subdivisions)
    for name in ("positions", "normals", "uvs", "indices"):
        a, b = getattr(fast, name), getattr(old, name)
        assert a.dtype == b.dtype and np.array_equal(a, b), name
    assert fast.meta == old.meta
    if subdivisions == 16:
        assert len(fast.positions) == 8548 and len(fast.indices) == 16256  # the chain's teapot

"""SpecularConvolve's GPU chain texture: the raw glTexImage2D upload holds the same texels as the
compute-shader store into `build_mipmaps`' allocation (the fallback), so every prefiltered level
is bit-identical; grey and two-channel levels keep their old RGB expansion."""

from __future__ import annotations

import moderngl
import numpy as np
import pytest

from nodeibl.algo import specular, specular_gl
from nodeibl.gl import texture_cube_levels


@pytest.fixture(scope="module")
def ctx(gl):
    """conftest's headless context (the suite needs GL: no skip)."""
    return gl


def _stored(ctx, chain) -> specular_gl.ChainTexture:
    env = specular_gl.ChainTexture.__new__(specular_gl.ChainTexture)
    env.ctx, env.size = ctx, chain[0].shape[1]
    env.tex = specular_gl.ChainTexture._stored(ctx, [specular_gl._rgb(c) for c in chain])
    env.tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
    return env


@pytest.mark.parametrize("channels", [3, 1, 2, 4])
def test_direct_upload_equals_the_store_pass(ctx, channels):
    rng = np.random.default_rng(channels)
    chain = specular.source_chain(rng.random((6, 16, 16, channels)).astype(np.float32) * 4.0)
    assert texture_cube_levels([specular_gl._rgb(c) for c in chain]) is not None  # the fast path runs here
    with specular_gl.ChainTexture(ctx, chain) as new, _stored(ctx, chain) as old:
        for r in (0.25, 0.6, 1.0):
            a = specular_gl.prefilter_level_gl(new, 4, r, 32)
            b = specular_gl.prefilter_level_gl(old, 4, r, 32)
            assert np.array_equal(a, b)
            ref = specular.prefilter_level([specular_gl._rgb(c) for c in chain], 4, r, 32)
            assert np.abs(a - ref).max() < 1e-4 * np.abs(ref).max()


def test_rgb_expansion():
    grey = np.full((6, 2, 2, 1), 3.0, np.float32)
    assert np.all(specular_gl._rgb(grey) == 3.0)
    two = np.ones((6, 2, 2, 2), np.float32)
    assert np.all(specular_gl._rgb(two)[..., 2] == 0.0) and np.all(specular_gl._rgb(two)[..., :2] == 1.0)



def test_chain_texture_falls_back_without_raw_gl(ctx, monkeypatch):
    import nodeibl.gl

    chain = specular.source_chain(np.random.default_rng(7).random((6, 8, 8, 3)).astype(np.float32))
    with specular_gl.ChainTexture(ctx, chain) as fast:
        a = specular_gl.prefilter_level_gl(fast, 4, 0.5, 16)
    monkeypatch.setattr(nodeibl.gl, "texture_cube_levels", lambda levels: None)
    with specular_gl.ChainTexture(ctx, chain) as slow:
        b = specular_gl.prefilter_level_gl(slow, 4, 0.5, 16)
    assert np.array_equal(a, b)


@pytest.mark.parametrize("samples", [16, 300, 2048])
def test_uniform_block_samples_equal_the_storage_buffer(ctx, monkeypatch, samples):
    """The sample table read from a uniform block (the fast path) sums exactly what the storage-buffer
    variant sums, and both stay within the sampler's precision of numpy's `prefilter_level`."""
    rng = np.random.default_rng(7)
    faces = (rng.random((6, 16, 16, 3)) ** 3 * 5).astype(np.float32)
    chain = specular.source_chain(faces)
    table, _ = specular_gl.sample_table(samples, 0.45, 16)
    assert specular_gl._block_samples(ctx, len(table)) >= len(table)  # the block path is the one taken
    with specular_gl.ChainTexture(ctx, chain) as env:
        fast = specular_gl.prefilter_level_gl(env, 8, 0.45, samples)
        monkeypatch.setattr(specular_gl, "_block_samples", lambda c, n: 0)
        slow = specular_gl.prefilter_level_gl(env, 8, 0.45, samples)
    np.testing.assert_array_equal(fast, slow)
    ref = specular.prefilter_level(chain, 8, 0.45, samples)
    assert float(np.abs(fast - ref).max() / np.abs(ref).max()) < 2e-3

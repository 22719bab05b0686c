"""The fast paths of env_lights.py against the straightforward ones they replaced (issue 10): the same
lights, the same residual, the same prefiltered level, bit for bit."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from nodeibl.algo import env_lights as el
from nodeibl.algo import specular
from nodeibl.algo.cubemap import face_directions, texel_solid_angles

sys.path.insert(0, str(Path(__file__).parent))
from test_env_lights import sun_env  # noqa: E402


def extract_reference(faces, count, threshold, radius, min_share):
    """The greedy clustering as first written: an argmax over the free texels and a dot product with
    every texel over the threshold per light (env_lights.extract's definition)."""
    f = np.asarray(faces[..., :3], np.float64)
    n = f.shape[1]
    d = face_directions(n).reshape(-1, 3)
    dw = texel_solid_angles(n).reshape(-1)
    rgb = f.reshape(-1, 3)
    y = rgb @ el.LUMINANCE
    mean = float((y * dw).sum() / dw.sum())
    t = threshold * mean
    over = y > t
    if mean <= 0 or not over.any():
        return np.zeros((0, 3)), np.zeros((0, 3)), faces
    scale = np.where(over, t / np.maximum(y, 1e-30), 1.0)
    excess = rgb * (1.0 - scale)[:, None]
    idx = np.nonzero(over)[0]
    ex_y = (excess[idx] @ el.LUMINANCE) * dw[idx]
    free = np.ones(len(idx), bool)
    cos_r = math.cos(math.radians(radius))
    dirs, energies, taken = [], [], np.zeros(len(idx), bool)
    floor = min_share * mean * 4.0 * math.pi
    for _ in range(count):
        if not free.any():
            break
        seed = idx[np.argmax(np.where(free, ex_y, -1.0))]
        member = free & (d[idx] @ d[seed] >= cos_r)
        w = ex_y[member]
        free &= ~member
        if w.sum() < floor:
            continue
        c = (d[idx[member]] * w[:, None]).sum(axis=0)
        dirs.append(c / max(float(np.linalg.norm(c)), 1e-30))
        energies.append((excess[idx[member]] * dw[idx[member], None]).sum(axis=0))
        taken |= member
    if not dirs:
        return np.zeros((0, 3)), np.zeros((0, 3)), faces
    residual = rgb.copy()
    residual[idx[taken]] -= excess[idx[taken]]
    out = np.asarray(faces, np.float32).copy()
    out[..., :3] = residual.reshape(f.shape)
    return np.array(dirs), np.array(energies), out


def _envs():
    rng = np.random.default_rng(7)
    sky = sun_env(64).faces.copy()
    d = face_directions(64)
    for k, axis in enumerate(([1.0, 0.2, 0.1], [-0.4, 0.3, 0.8], [0.1, -0.9, 0.3])):  # three more suns
        a = np.asarray(axis) / np.linalg.norm(axis)
        sky += (50.0 / (k + 1) * np.exp((d @ a - 1.0) / 0.004))[..., None].astype(np.float32)
    speckle = (rng.random((6, 32, 32, 4)) ** 8 * 50).astype(np.float32)  # RGBA, many small peaks
    ties = np.round(rng.random((6, 16, 16, 3)) * 4).astype(np.float32)  # equal excesses: argmax's tie order
    return [sky, speckle, ties]


@pytest.mark.parametrize("kw", [dict(count=64, threshold=el.THRESHOLD_OWN, radius=el.RADIUS,
                                     min_share=el.MIN_SHARE_OWN),
                                dict(count=16, threshold=el.THRESHOLD, radius=el.RADIUS_ACCURATE,
                                     min_share=el.MIN_SHARE),
                                dict(count=64, threshold=0.5, radius=12.0, min_share=0.0),
                                dict(count=3, threshold=1.0, radius=8.0, min_share=0.0)])
def test_extract_is_the_reference_clustering(kw):
    found = 0
    for faces in _envs():
        want = extract_reference(faces, **kw)
        got = el.extract(faces, **kw)
        assert len(got[0]) == len(want[0])
        for g, w in zip(got, want, strict=True):
            assert g.dtype == w.dtype and np.array_equal(g, w)
        found += len(want[0])
    assert found > 0


def test_extract_without_lights_returns_the_input():
    flat = np.full((6, 8, 8, 3), 2.0, np.float32)
    d, e, same = el.extract(flat, 16)
    assert len(d) == 0 and same is flat
    dark = np.zeros((6, 8, 8, 3), np.float32)
    assert el.extract(dark, 16)[2] is dark


def test_first_read_level_is_what_trilinear_reads():
    table = np.array([[0, 0, 1, 2.7], [0, 0, 1, 5.1]], np.float32)
    assert el.first_read_level(table, 9) == 2
    assert el.first_read_level(table, 2) == 1  # clamped to the chain's last level
    assert el.first_read_level(table - [0, 0, 0, 4], 9) == 0  # lods under 0 read level 0
    assert el.first_read_level(np.zeros((0, 4), np.float32), 9) == 0


@pytest.mark.parametrize("roughness,size", [(0.3, 32), (0.55, 16), (0.1, 64), (0.9, 8)])
def test_residual_gl_prefilter_skipping_unread_mips_is_exact(roughness, size):
    """`_prefilter` uploads only the mips its samples read: the level equals the full chain's, bit for
    bit (the same texels, the same trilinear weights)."""
    from nodeibl.algo.specular_gl import ChainTexture, prefilter_level_gl
    from nodeibl.gl import gl_context

    ctx = gl_context()
    _, _, residual = el.extract(_envs()[0], 64, el.THRESHOLD_OWN, min_share=el.MIN_SHARE_OWN)
    chain = specular.source_chain(residual[..., :3])
    with ChainTexture(ctx, chain) as env:
        want = prefilter_level_gl(env, size, roughness, el.RESIDUAL_SAMPLES)
    got = el._prefilter(chain, size, roughness, ctx)
    assert got.shape == (6, size, size, 3)
    assert np.array_equal(got, want)


@pytest.mark.parametrize("layout", ["fortran", "float64", "float16"])
def test_extract_is_the_reference_on_other_layouts_and_dtypes(layout):
    """The residual is written into a C-ordered float32 copy of the input: any layout or dtype in, the
    reference's numbers out."""
    faces = _envs()[0]
    x = {"fortran": np.asfortranarray(faces), "float64": faces.astype(np.float64),
         "float16": faces.astype(np.float16)}[layout]
    want = extract_reference(x, 64, el.THRESHOLD_OWN, el.RADIUS, el.MIN_SHARE_OWN)
    got = el.extract(x, 64, el.THRESHOLD_OWN, el.RADIUS, el.MIN_SHARE_OWN)
    assert len(want[0]) > 0
    for g, w in zip(got, want, strict=True):
        assert g.dtype == w.dtype and np.array_equal(g, w)

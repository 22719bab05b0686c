"""pbr `quality = accurate` (per-pixel filtered importance sampling): GL against the numpy reference,
a white furnace, and against the path tracer's GGX conductor."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from nodeibl.algo import material as mat
from nodeibl.algo import render_gl as rg
from nodeibl.algo import render_ref as rr
from nodeibl.datatypes import Cube
from nodeibl.errors import InputError

sys.path.insert(0, str(Path(__file__).parent))
from test_render import CAM, ENV, SIZE, obj, rel_rms, settings, smooth_env, uniform_cube  # noqa: E402


@pytest.mark.parametrize("roughness,metallic", [(0.3, 1.0), (0.6, 1.0), (0.5, 0.0)])
def test_gl_matches_reference(roughness, metallic):
    o = obj("pbr", roughness=roughness, metallic=metallic, quality="accurate", albedo=[0.9, 0.7, 0.5])
    gl = rg.render_scene([o], ENV, None, settings())
    ref = rr.render_reference([rr.Sphere((0, 0, 0), 1.0, o)], CAM, SIZE, SIZE, background=ENV)
    on = ref[..., 3] == 1
    assert rel_rms(gl[on][:, :3], ref[on][:, :3]) < 0.01


def test_accurate_samples_reach_gl_and_reference_alike():
    """A small sample count gives a different picture, the same on both backends; bad counts are refused."""
    o = obj("pbr", roughness=0.3, metallic=1.0, quality="accurate", accurate_samples=8)
    gl = rg.render_scene([o], ENV, None, settings())
    ref = rr.render_reference([rr.Sphere((0, 0, 0), 1.0, o)], CAM, SIZE, SIZE, background=ENV)
    full = rg.render_scene([obj("pbr", roughness=0.3, metallic=1.0, quality="accurate")], ENV, None, settings())
    on = ref[..., 3] == 1
    assert rel_rms(gl[on][:, :3], ref[on][:, :3]) < 0.01
    assert rel_rms(gl[on][:, :3], full[on][:, :3]) > 0.01
    for bad in (0, mat.MAX_FIS_SAMPLES + 1, 2.5):
        with pytest.raises(InputError, match="accurate_samples"):
            rg.render_scene([obj("pbr", quality="accurate", accurate_samples=bad)], ENV, None, settings())


def test_box_chain_and_fis_source():
    odd = Cube(smooth_env(12).faces)
    f = mat.fis_source(odd)
    assert f.shape[1] == 16  # resampled up to a power of two
    chain = mat.box_chain(f)
    assert [c.shape[1] for c in chain] == [16, 8, 4, 2, 1]
    assert np.allclose(chain[1][2, 0, 0], f[2, :2, :2].mean(axis=(0, 1)), rtol=1e-6)


def test_white_furnace_head_on():
    """A white metal in a uniform unit environment reflects the lobe's directional albedo: at normal
    incidence and roughness 0.3 that is the DFG table's scale + bias (~1), so the centre is ~1."""
    env = uniform_cube(1.0, 16)
    n = np.array([[0.0, 0.0, 1.0]])
    out = mat.fis_specular(mat.box_chain(mat.fis_source(env)), n, n, np.ones(3), 0.3, samples=256)
    lut = mat.brdf_lut()
    expect = float(mat.sample_2d(lut, np.array([1.0]), np.array([0.3]))[0].sum())
    assert np.allclose(out, expect, rtol=0.01)


def test_closer_to_the_path_tracer_than_the_split_sum():
    pytest.importorskip("mitsuba")
    from nodeibl.algo import compare as cmp
    from nodeibl.algo import pathtrace as pt

    size = 24
    stats = {}
    truth = None
    for q in ("accurate", "realtime"):
        o = obj("pbr", roughness=0.6, metallic=1.0, quality=q)
        if truth is None:
            truth = pt.path_trace([o], ENV, ENV, pt.TraceSettings(size, size, CAM, spp=256))[0]
        big = rg.render_scene([o], ENV, None, settings(width=4 * size, height=4 * size))
        stats[q] = cmp.compare(big.reshape(size, 4, size, 4, 4).mean(axis=(1, 3)), truth)[1]
    assert abs(stats["accurate"]["luminance_ratio"] - 1) < 0.03
    assert stats["accurate"]["rms"] < stats["realtime"]["rms"]

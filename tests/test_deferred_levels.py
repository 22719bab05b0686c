"""Deferred chain levels: SpecularConvolve's GGX levels computed by their first reader, the same arrays
an eager prefilter gives, and realtime pbr with environment lights never computing them."""

from __future__ import annotations

import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from nodeibl.algo import env_lights as el
from nodeibl.algo import material as mat
from nodeibl.algo import render_gl as rg
from nodeibl.algo import specular, specular_gl
from nodeibl.datatypes import Cube, Object, decode, encode, value_nbytes
from nodeibl.deferred import DeferredLevels
from nodeibl.testing import run_node

sys.path.insert(0, str(Path(__file__).parent))
from test_env_lights import sun_env  # noqa: E402
from test_render import IRR, SPHERE, settings  # noqa: E402

SHAPES = [(6, 4, 4, 3), (6, 2, 2, 3), (6, 1, 1, 3)]


def counting() -> tuple[DeferredLevels, list[list[int]]]:
    calls: list[list[int]] = []

    def compute(idx: list[int]) -> list[np.ndarray]:
        calls.append(list(idx))
        return [np.full(SHAPES[k], float(k + 1), np.float32) for k in idx]

    return DeferredLevels(SHAPES, compute), calls


def test_deferred_levels_compute_only_what_is_read_once():
    lv, calls = counting()
    assert len(lv) == 3 and bool(lv) and lv.computed == 0
    assert lv.nbytes == 4 * (288 + 72 + 18)
    assert calls == []  # len, truth and size compute nothing
    assert float(lv[1][0, 0, 0, 0]) == 2.0 and float(lv[-1].max()) == 3.0
    assert calls == [[1], [2]] and lv.computed == 2
    assert [float(a.max()) for a in lv] == [1.0, 2.0, 3.0]
    assert calls == [[1], [2], [0]]  # iterating asks only for the missing one
    assert lv[0] is lv[0] and len(calls) == 3
    assert [a.shape for a in lv[0:2]] == SHAPES[:2]
    with pytest.raises(IndexError):
        lv[3]


def test_deferred_levels_one_computation_for_concurrent_readers():
    gate = threading.Event()
    calls = []

    def compute(idx):
        calls.append(idx)
        gate.wait(5)
        return [np.zeros(SHAPES[k], np.float32) for k in idx]

    lv = DeferredLevels(SHAPES, compute)
    got = []
    threads = [threading.Thread(target=lambda: got.append(tuple(lv))) for _ in range(4)]
    for t in threads:
        t.start()
    gate.set()
    for t in threads:
        t.join()
    assert len(calls) == 1 and len(got) == 4 and all(g[0] is got[0][0] for g in got)


def test_deferred_levels_refuse_a_wrong_shape():
    lv = DeferredLevels(SHAPES, lambda idx: [np.zeros((6, 3, 3, 3), np.float32) for _ in idx])
    with pytest.raises(RuntimeError, match="shape"):
        lv[0]


def test_cube_with_deferred_mips_reads_sizes_without_computing():
    lv, calls = counting()
    faces = np.zeros((6, 8, 8, 3), np.float32)
    cube = Cube(faces, mips=lv, roughness=(0.0, 0.25, 0.5, 1.0))
    assert cube.level_count == 4 and [cube.level_size(i) for i in range(4)] == [8, 4, 2, 1]
    assert value_nbytes(cube) == value_nbytes(Cube(faces, mips=tuple(np.zeros(s, np.float32) for s in SHAPES),
                                                   roughness=cube.roughness))
    assert calls == []
    assert float(cube.level(2).max()) == 2.0 and calls == [[1]]
    arrays: dict = {}
    back = decode(encode(cube, arrays), arrays)  # a cache entry holds the levels themselves
    assert isinstance(back.mips, tuple) and [float(m.max()) for m in back.mips] == [1.0, 2.0, 3.0]
    eager = Cube(faces, mips=tuple(back.mips), roughness=cube.roughness)
    assert eager.level_size(3) == 1 and eager.level(1) is eager.mips[0]


def test_specular_convolve_levels_are_the_eager_gpu_levels():
    """The node's deferred levels are prefilter_gl's arrays, bit for bit, and close to numpy's reference."""
    env = sun_env(32)
    out, ctx = run_node("SpecularConvolve", {"cube": env}, size=16, levels=4, samples=32)
    pre = out["prefiltered"]
    assert isinstance(pre.mips, DeferredLevels) and pre.mips.computed == 0
    assert ctx.stats["sizes"] == [16, 8, 4, 2] and ctx.stats["backend"] == "gpu"
    chain, rough = specular_gl.prefilter_gl(env.faces, 16, 4, 32)
    assert tuple(pre.roughness) == tuple(rough)
    np.testing.assert_array_equal(pre.faces, chain[0])
    for got, want in zip(pre.mips, chain[1:], strict=True):
        np.testing.assert_array_equal(got, want)
    ref, _ = specular.prefilter(env.faces, 16, 4, 32)
    for got, want in zip(pre.levels, ref, strict=True):
        assert float(np.abs(got - want).max() / np.abs(want).max()) < 2e-3


def test_realtime_pbr_with_lights_never_computes_the_levels():
    """Realtime pbr with environment lights reads its residual's own level: the chain's filtered levels
    stay uncomputed, and the frame is the one an eagerly computed chain gives."""
    env = sun_env(32)
    out, _ = run_node("SpecularConvolve", {"cube": env}, size=32, levels=4, samples=32)
    pre = out["prefiltered"]
    material = {**mat.DEFAULTS, "metallic": 1.0, "roughness": 0.45}
    el._RESIDUAL_CACHE.clear()
    lazy = rg.render_scene([Object(SPHERE, "pbr", material, specular=env, diffuse=IRR, prefiltered=pre)],
                           env, None, settings())
    assert pre.mips.computed == 0
    el._RESIDUAL_CACHE.clear()
    eager_pre = Cube(pre.faces, mips=tuple(pre.mips), roughness=pre.roughness)
    eager = rg.render_scene([Object(SPHERE, "pbr", material, specular=env, diffuse=IRR, prefiltered=eager_pre)],
                            env, None, settings())
    np.testing.assert_array_equal(lazy, eager)
    # without lights the chain's two levels around the roughness are read, only those
    el._RESIDUAL_CACHE.clear()
    out, _ = run_node("SpecularConvolve", {"cube": env}, size=32, levels=4, samples=32)
    pre = out["prefiltered"]
    rg.render_scene([Object(SPHERE, "pbr", {**material, "env_lights": 0}, specular=env, diffuse=IRR,
                            prefiltered=pre)], env, None, settings())
    assert pre.mips.computed == 2

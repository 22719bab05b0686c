"""GGX prefiltered chain and the split-sum DFG table, against brute-force numpy integrals."""

from __future__ import annotations

import math

import numpy as np
import OpenImageIO as oiio
import pytest

from nodeibl.algo import cubemap, irradiance, specular
from nodeibl.datatypes import Cube
from nodeibl.testing import run_node
from tests.conftest import PROBES


def probe_cube(name: str = "pisa", size: int = 32) -> np.ndarray:
    img = oiio.ImageBuf(str(PROBES / f"{name}.hdr")).get_pixels(oiio.FLOAT)[:, :, :3]
    return cubemap.latlong_to_cube(img, size, "auto")


def test_hammersley_is_stratified():
    u = specular.hammersley(64)
    assert u.shape == (64, 2) and u.min() >= 0 and u.max() < 1
    assert np.allclose(np.sort(u[:, 1]), np.arange(64) / 64)  # radical inverse: a permutation of i/64


@pytest.mark.parametrize("alpha", [0.1, 0.5, 1.0])
def test_ggx_d_is_normalised(alpha):
    th = (np.arange(20000) + 0.5) * (0.5 * math.pi / 20000)
    integral = np.sum(specular.ggx_d(np.cos(th), alpha) * np.cos(th) * np.sin(th)) * (0.5 * math.pi / 20000)
    assert 2 * math.pi * integral == pytest.approx(1.0, rel=1e-4)


def test_tangent_frames_are_orthonormal():
    n = cubemap.face_directions(4).reshape(-1, 3)
    n = np.concatenate([n, [[0, 0, -1.0], [0, 0, 1.0]]])
    t, b = specular.tangent_frames(n)
    for a, c in ((t, b), (t, n), (b, n)):
        assert np.abs(np.sum(a * c, axis=1)).max() < 1e-12
    assert np.allclose(np.linalg.norm(t, axis=1), 1) and np.allclose(np.linalg.norm(b, axis=1), 1)


def test_level_roughness_is_linear():
    assert specular.level_roughness(5) == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert specular.level_roughness(1) == [0.0]


def test_roughness_zero_is_the_source():
    src = probe_cube(size=16)
    chain, rough = specular.prefilter(src, 16, 5, 8)
    assert rough[0] == 0.0
    assert np.array_equal(chain[0], src)
    assert [c.shape[1] for c in chain] == [16, 8, 4, 2, 1]
    # the sampler path at roughness 0 is a plain lookup of the source too
    assert np.allclose(specular.prefilter_level(specular.source_chain(src), 16, 0.0, 8), src, rtol=1e-5)


def test_uniform_map_stays_uniform_at_every_level():
    src = np.full((6, 16, 16, 3), [0.5, 1.0, 4.0], np.float32)
    chain, _ = specular.prefilter(src, 16, 5, 32)
    for level in chain:
        assert np.allclose(level, [0.5, 1.0, 4.0], rtol=1e-5)


@pytest.mark.parametrize("roughness", [0.4, 0.7, 1.0])
def test_prefilter_matches_brute_force(roughness):
    src = probe_cube("pisa", 32)
    est = specular.prefilter_level(specular.source_chain(src), 4, roughness, 256)
    ref = specular.prefilter_reference(src, cubemap.face_directions(4), roughness).reshape(est.shape)
    err = irradiance.relative_rms(est, ref, cubemap.texel_solid_angles(4))
    print(f"roughness {roughness}: GGX prefilter vs brute force relative RMS {err:.4f}")
    assert err < 0.03


def test_lut_matches_numpy_integration():
    lut = specular.dfg_lut(16)
    centres = (np.arange(16) + 0.5) / 16
    for r in (5, 9, 15):  # roughness 0.34, 0.59, 0.97 (a plain grid cannot resolve sharper lobes)
        for v in (1, 7, 14):
            scale, bias = specular.dfg_reference(centres[v], centres[r], 768, 768)
            assert lut[r, v, 0] == pytest.approx(scale, abs=0.02)
            assert lut[r, v, 1] == pytest.approx(bias, abs=0.005)
    assert np.all(lut.sum(axis=2) <= 1.0 + 1e-3) and np.all(lut >= 0)  # energy: F <= 1 never adds light


def test_lut_smooth_limit():
    # near-mirror, facing: the split-sum is ~ (1, 0) (Smith G ~ 1, Fresnel off at v.h = 1)
    lut = specular.dfg_lut(32)
    assert lut[0, 31, 0] == pytest.approx(1.0, abs=0.02) and lut[0, 31, 1] < 0.01


def test_specular_convolve_node():
    cube = Cube(probe_cube("grace", 16))
    out, ctx = run_node("SpecularConvolve", {"cube": cube}, size=16, levels=5, samples=16)
    pre = out["prefiltered"]
    assert pre.roughness == (0.0, 0.25, 0.5, 0.75, 1.0)
    assert [m.shape for m in pre.mips] == [(6, 8, 8, 3), (6, 4, 4, 3), (6, 2, 2, 3), (6, 1, 1, 3)]
    assert np.array_equal(pre.faces, cube.faces)
    lut = out["brdf_lut"]
    assert lut.pixels.shape == (64, 64, 2)
    assert ctx.stats["sizes"] == [16, 8, 4, 2, 1]
    assert 0 <= ctx.stats["ggx_rel_rms_vs_bruteforce"] < 0.5


def test_specular_convolve_clamps_levels():
    cube = Cube(np.ones((6, 8, 8, 3), np.float32))
    out, ctx = run_node("SpecularConvolve", {"cube": cube}, size=8, levels=9, samples=4)
    assert len(out["prefiltered"].levels) == 4
    assert any("levels" in m for m in ctx.messages)


def test_lut_never_gains_energy():
    from nodeibl.algo.specular import dfg_lut

    lut = dfg_lut(32, 256)
    assert lut.sum(axis=-1).max() <= 1.0 + 1e-6 and lut.min() >= 0.0


def test_level_roughness_filament_mapping():
    """Filament's perceptualRoughnessToLod lod = r (2 - r) (levels - 1) lands on level i for r_i."""
    for levels in (2, 5, 9):
        rough = specular.level_roughness(levels, "filament")
        lod = [(levels - 1) * r * (2 - r) for r in rough]
        assert lod == pytest.approx(list(range(levels)), abs=1e-9)
        assert rough[0] == 0.0 and rough[-1] == 1.0
        assert all(a < b for a, b in zip(rough, rough[1:], strict=False))
    assert specular.level_roughness(5, "filament")[1] == pytest.approx(1 - math.sqrt(0.75))
    assert specular.level_roughness(1, "filament") == [0.0]
    with pytest.raises(ValueError, match="level mapping"):
        specular.level_roughness(4, "log")


@pytest.mark.parametrize("backend", ["numpy", "gpu"])
def test_specular_convolve_filament_levels(backend):
    cube = Cube(probe_cube("grace", 16))
    out, ctx = run_node("SpecularConvolve", {"cube": cube}, size=16, levels=5, samples=16, level_mapping="filament",
                        backend=backend)
    pre = out["prefiltered"]
    want = [1 - math.sqrt(1 - i / 4) for i in range(5)]
    assert pre.roughness == pytest.approx(want)
    assert pre.meta["level_mapping"] == "filament" and ctx.stats["level_mapping"] == "filament"
    # each level is the GGX lobe of its own roughness (not the linear one)
    chain = specular.source_chain(cube.faces)
    n2 = specular.level_samples(16, 2)  # level 2 takes 4x level 1's samples
    ref = specular.prefilter_level(chain, 4, want[2], n2)
    lin = specular.prefilter_level(chain, 4, 0.5, n2)
    assert np.abs(pre.mips[1] - ref).max() < 1e-4 * np.abs(ref).max()
    assert np.abs(pre.mips[1] - lin).max() > 1e-2 * np.abs(ref).max()


def _window_cube(size: int = 32) -> np.ndarray:
    """A dark room (0.05) with one bright window (20, 6x6 texels on +X): the case where the chain
    used to come out up to 2x too bright in dark directions next to the window."""
    src = np.full((6, size, size, 3), 0.05, np.float32)
    src[0, 10:16, 12:18] = 20.0
    return src


def test_level_samples_schedule():
    assert [specular.level_samples(64, i) for i in range(1, 6)] == [64, 256, 1024, 2048, 2048]
    assert specular.level_samples(8192, 3) == 8192  # never fewer than asked for
    with pytest.raises(ValueError):
        specular.level_samples(64, 0)


def test_chain_matches_brute_force_next_to_a_bright_window():
    """Every level against the brute-force GGX integral at its own texel centres: relative error in
    the dark half of the directions, and the level's energy (solid-angle integral). With one sample
    count for all levels (the old chain) levels 2-4 miss these bounds (dark max 0.23-0.40, energy
    -1.8 % to -13 %)."""
    src = _window_cube()
    levels, rough = specular.prefilter(src, 32, 5, 64)
    for i in range(1, 5):
        s = levels[i].shape[1]
        ref = specular.prefilter_reference(src, cubemap.face_directions(s), rough[i]).reshape(levels[i].shape)
        rel = levels[i][..., 0] / ref[..., 0] - 1.0
        dark = ref[..., 0] < np.median(ref[..., 0])
        w = cubemap.texel_solid_angles(s)[..., None]
        energy = float((levels[i] * w).sum() / (ref * w).sum()) - 1.0
        worst = float(np.abs(rel[dark]).max()) if dark.any() else 0.0
        print(f"level {i} ({s}^2, r {rough[i]:.2f}): dark max rel {worst:.3f}, energy {energy:+.4f}")
        assert worst < 0.15, (i, worst)
        assert abs(energy) < 0.015, (i, energy)

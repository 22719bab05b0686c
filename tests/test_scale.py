"""Big-probe behaviour at CI sizes: the GPU specular pass vs numpy, MedianCut's display-size overlay,
diagnostics only when asked, intermediates released in `run`, `--cache-memory` sizes."""

from __future__ import annotations

import json

import numpy as np
import OpenImageIO as oiio
import pytest

from nodeibl.algo import cubemap, pyramid, specular, specular_gl
from nodeibl.cli import main, memory_size
from nodeibl.context import CancelToken, ComputeContext
from nodeibl.datatypes import Cube, Image
from nodeibl.registry import get
from nodeibl.scheduler import Engine
from nodeibl.testing import coerce_params, run_node
from tests.conftest import PROBES
from tests.test_scheduler import chain


def _probe(name: str = "pisa") -> np.ndarray:
    return np.ascontiguousarray(oiio.ImageBuf(str(PROBES / f"{name}.hdr")).get_pixels(oiio.FLOAT)[:, :, :3])


def _compute(type_name: str, inputs: dict, diagnostics: bool, **params):
    ctx = ComputeContext("t", type_name, PROBES, CancelToken(), diagnostics=diagnostics)
    full = {p.name: inputs.get(p.name) for p in get(type_name).inputs}
    return get(type_name)().compute(ctx, full, coerce_params(type_name, params)), ctx


# ------------------------------------------------------------------------------------ GPU specular


@pytest.mark.parametrize("roughness", [0.25, 0.6, 1.0])
def test_gpu_prefilter_level_matches_numpy(roughness: float) -> None:
    from nodeibl.gl import gl_context

    faces = cubemap.latlong_to_cube(_probe("grace"), 32)
    chain = specular.source_chain(faces)
    env = specular_gl.ChainTexture(gl_context(), chain)
    try:
        got = specular_gl.prefilter_level_gl(env, 8, roughness, 48)
    finally:
        env.release()
    ref = specular.prefilter_level(chain, 8, roughness, 48)
    assert got.shape == ref.shape == (6, 8, 8, 3)
    rel = np.sqrt(np.mean((got - ref) ** 2) / np.mean(ref ** 2))
    assert rel < 1e-4  # same samples, same mips: only the sampler's arithmetic differs


def test_gpu_chain_skips_unread_mips_and_matches_numpy() -> None:
    faces = cubemap.latlong_to_cube(_probe("pisa"), 128)
    gl, rough = specular_gl.prefilter_gl(faces, 32, 6, 32)
    ref, rough_np = specular.prefilter(faces, 32, 6, 32)
    assert rough == rough_np == specular.level_roughness(6)  # the level -> roughness map is unchanged
    for a, b in zip(gl, ref, strict=True):
        assert a.shape == b.shape
        assert np.sqrt(np.mean((a - b) ** 2) / np.mean(b ** 2)) < 1e-4
    table, _ = specular_gl.sample_table(32, rough[1], 128)
    assert table[:, 3].min() >= 1.0  # so the texture starts at a smaller mip than the source


def test_specular_node_backends_agree() -> None:
    cube = Cube(cubemap.latlong_to_cube(_probe("uffizi"), 32))
    gpu, ctx = run_node("SpecularConvolve", {"cube": cube}, size=16, levels=5, samples=24)
    cpu, ctx2 = run_node("SpecularConvolve", {"cube": cube}, size=16, levels=5, samples=24, backend="numpy")
    assert ctx.stats["backend"] == "gpu" and ctx2.stats["backend"] == "numpy"
    for a, b in zip(gpu["prefiltered"].mips, cpu["prefiltered"].mips, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-3, atol=1e-5)


# ------------------------------------------------------------------------------------ MedianCut


def test_mediancut_overlay_at_display_size_and_same_lights() -> None:
    img = _probe("grace")
    full, _ = run_node("MedianCut", {"image": Image(img)}, count=16)
    small, ctx = run_node("MedianCut", {"image": Image(img)}, count=16, overlay_width=64)
    over = small["overlay"].pixels
    assert over.shape == (32, 64, 3) and ctx.stats["overlay_size"] == [64, 32]
    assert full["overlay"].pixels.shape == (128, 256, 3)  # below overlay_width: full size as before
    np.testing.assert_array_equal(small["lights"].directions, full["lights"].directions)
    # away from the drawn borders and markers the overlay is the probe's 4x4 solid-angle block mean
    ref = pyramid.reduce_latlong(img, 4)
    same = np.all(np.isclose(over, ref, rtol=1e-5), axis=-1)
    assert same.mean() > 0.5
    green = (over[..., 1] > 0) & (over[..., 0] == 0) & (over[..., 2] == 0)
    assert green[:, 0].all()  # the first region's left border is drawn at the reduced scale


def test_mediancut_overlay_of_an_awkward_size() -> None:
    img = np.random.default_rng(3).random((131, 262, 3)).astype(np.float32)  # prime height
    out, ctx = run_node("MedianCut", {"image": Image(img)}, count=4, overlay_width=64)
    over = out["overlay"].pixels
    assert over.shape == (32, 64, 3) and ctx.stats["overlay_size"] == [64, 32]
    assert np.isfinite(over).all()


def test_diagnostics_only_when_asked() -> None:
    img = Image(_probe("pisa"))
    out_on, on = _compute("MedianCut", {"image": img}, True, count=8, method="variance")
    out_off, off = _compute("MedianCut", {"image": img}, False, count=8, method="variance")
    assert 0 < on.stats["irradiance_rel_rms_vs_exact"] < 0.1
    assert on.stats["energy_ratio"] == pytest.approx([1, 1, 1], rel=1e-6)
    assert "irradiance_rel_rms_vs_exact" not in off.stats and off.stats["lights"] == 8
    np.testing.assert_array_equal(out_on["lights"].colors, out_off["lights"].colors)
    cube = Cube(cubemap.latlong_to_cube(img.pixels, 256, "bilinear"))
    _, d_on = _compute("DiffuseConvolve", {"cube": cube}, True)
    _, d_off = _compute("DiffuseConvolve", {"cube": cube}, False)
    assert 0 < d_on.stats["sh9_rel_rms_vs_exact"] < 0.1 and "sh9_rel_rms_vs_exact" not in d_off.stats
    _, h_off = _compute("HDRLoad", {}, False, path="pisa.hdr")
    assert h_off.stats == {"width": 256, "height": 128, "channels": 3, "colorspace": "linear"}


def test_diffuse_sh_from_the_128_mip_matches_the_full_cube() -> None:
    from nodeibl.algo import sh

    faces = cubemap.latlong_to_cube(_probe("grace"), 256, "bilinear")
    out, _ = run_node("DiffuseConvolve", {"cube": Cube(faces)})
    full = sh.project_cube(faces)
    assert np.abs(out["sh"].coefficients - full).max() < 1e-3 * np.abs(full).max()


# ------------------------------------------------------------------------------------ engine, CLI


def test_run_releases_values_nobody_reads_any_more(monkeypatch) -> None:
    seen: list[set[str]] = []
    real = Engine._run

    def spy(self, graph, node, key, values, *rest):
        seen.append(set(values))
        return real(self, graph, node, key, values, *rest)

    monkeypatch.setattr(Engine, "_run", spy)
    ev = Engine(memory_bytes=0).evaluate(chain(5))
    assert ev.ok and np.all(ev.output("n4").pixels == 5.0)
    assert seen == [set(), {"n0"}, {"n1"}, {"n2"}, {"n3"}]  # only the live input at each step


def test_memory_size_parsing() -> None:
    assert memory_size("512M") == 512 * 2**20 and memory_size("2G") == 2**31
    assert memory_size("1048576B") == 2**20 and memory_size("1.5GiB") == 3 * 2**29
    assert memory_size("2") == 2**31  # a plain number is GiB, as before
    from nodeibl.cli import UsageError

    for bad in ("x", "-1", "5Q", "", "nan"):
        with pytest.raises(UsageError, match="bad size"):
            memory_size(bad)
    with pytest.raises(UsageError, match="more than any machine"):
        memory_size("9" * 400)


def test_cli_run_report_has_diagnostics_and_plain_run_skips_them(tmp_path, capsys) -> None:
    g = tmp_path / "g.json"
    load = {"id": "load", "type": "HDRLoad", "params": {"path": str(PROBES / "pisa.hdr")}}
    g.write_text(json.dumps({"format": "nodeibl-graph", "version": 1, "output": "load", "edges": [], "nodes": [load]}))
    rep = tmp_path / "r.json"
    assert main(["run", str(g), "--report", str(rep), "--cache-memory", "64M"]) == 0
    assert "mean_luminance" in json.loads(rep.read_text())["nodes"]["load"]["stats"]
    assert main(["run", str(g), "--cache-memory", "lots"]) == 2
    assert "bad size" in capsys.readouterr().err


def test_gui_takes_a_cache_bound() -> None:
    from nodeibl.cli import _parser

    def bound(argv: list[str]) -> int:
        return memory_size(_parser().parse_args(argv).cache_memory, "--cache-memory")

    assert bound(["gui", "--cache-memory", "64M"]) == 64 * 2**20
    assert bound(["gui"]) == 2**31
    assert bound(["run", "g.json"]) == 0


@pytest.mark.parametrize("node,params", [("CrossToCube", {"layout": "latlong", "size": 16, "filter": "area"}),
                                         ("MedianCut", {"count": 64})])
def test_long_passes_report_progress_and_cancel(node: str, params: dict, monkeypatch) -> None:
    from nodeibl.errors import Cancelled

    monkeypatch.setattr(pyramid, "_SPLAT_BAND", 256 * 8)  # 8 rows a band: many progress calls
    img = Image(_probe("ennis"))
    seen: list[float] = []
    ctx = ComputeContext("t", node, PROBES, CancelToken(), lambda f, m: seen.append(f))
    full = {p.name: None for p in get(node).inputs}
    full["image"] = img
    get(node)().compute(ctx, full, coerce_params(node, params))
    assert len(seen) >= 6 and seen == sorted(seen) and 0 < seen[-1] <= 1
    token = CancelToken()
    ctx = ComputeContext("t", node, PROBES, token, lambda f, m: token.cancel())
    with pytest.raises(Cancelled):
        get(node)().compute(ctx, full, coerce_params(node, params))


def test_gpu_dfg_table_matches_numpy() -> None:
    got = specular_gl.dfg_lut_gl(16, 256)
    ref = specular.dfg_lut(16, 256)
    assert got.shape == ref.shape == (16, 16, 2)
    np.testing.assert_allclose(got, ref, atol=1e-4)
    assert (got.sum(axis=-1) <= 1 + 1e-6).all()

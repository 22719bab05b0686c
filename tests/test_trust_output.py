"""Issue 12, points 2-3: EXR fidelity at any finite magnitude, strict JSON, non-finite pixels."""

from __future__ import annotations

import json

import numpy as np
import pytest

from nodeibl.graph import Graph
from nodeibl.io.images import read_image, write_image
from nodeibl.scheduler import Engine

LIMIT = 2**30


def _exr_type(path) -> str:
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    fmt = str(inp.spec().format)
    inp.close()
    return fmt


def test_exr_keeps_values_above_the_half_range(tmp_path):
    px = np.array([[[1e5, 65504.0, 3e6]]], np.float32)
    write_image(tmp_path / "sun.exr", px)
    back, _ = read_image(tmp_path / "sun.exr", LIMIT)
    assert np.all(np.isfinite(back))
    np.testing.assert_allclose(back, px, rtol=1e-3)
    assert _exr_type(tmp_path / "sun.exr") == "float"


@pytest.mark.parametrize("value", [1e-30, 1e-7, 3.3e-5, 0.1234567, 1.0, 7.77e3, 1e20, 3e38])
def test_exr_round_trips_within_1e3_relative_at_any_magnitude(tmp_path, value):
    px = np.full((2, 3, 3), value, np.float32)
    px[0, 0] = [0.5, 0.25, 1.0]
    write_image(tmp_path / "v.exr", px)
    back, _ = read_image(tmp_path / "v.exr", LIMIT)
    np.testing.assert_allclose(back, px, rtol=1e-3)


def test_exr_stays_half_when_half_is_exact_enough(tmp_path):
    from nodeibl.io.images import half_is_exact_enough

    px = np.linspace(0.5, 60000.0, 2 * 4 * 3, dtype=np.float32).reshape(2, 4, 3)
    write_image(tmp_path / "h.exr", px)
    assert _exr_type(tmp_path / "h.exr") == "half"
    back, _ = read_image(tmp_path / "h.exr", LIMIT)
    np.testing.assert_allclose(back, px, rtol=1e-3)
    assert half_is_exact_enough(px) and not half_is_exact_enough(px * 2)


def test_save_precision_param_forces_a_sample_type(tmp_path):
    g = Graph(tmp_path)
    g.add_node("Constant", "c", {"color": [1e5, 1.0, 0.5], "width": 4, "height": 2})
    g.add_node("Save", "s", {"path": "f.exr", "precision": "float"})
    g.add_node("Save", "h", {"path": "h.exr", "precision": "half"})
    g.connect("c", "image", "s", "image")
    g.connect("c", "image", "h", "image")
    eng = Engine()
    assert eng.evaluate(g, ["s", "h"]).ok
    assert _exr_type(tmp_path / "f.exr") == "float"
    assert _exr_type(tmp_path / "h.exr") == "half"
    back, _ = read_image(tmp_path / "h.exr", LIMIT)
    assert np.all(np.isfinite(back)) and back[0, 0, 0] == 65504.0  # forced half clamps, never +Inf
    with pytest.raises(Exception, match="precision"):
        g.set_param("s", "precision", "double")


def test_cli_output_exr_of_bright_constant_round_trips(tmp_path):
    from nodeibl.cli import main

    g = Graph(tmp_path)
    g.add_node("Constant", "c", {"color": [2e5, 1.0, 0.5], "width": 4, "height": 2})
    g.output = "c"
    g.save(tmp_path / "g.json")
    assert main(["run", str(tmp_path / "g.json"), "-o", str(tmp_path / "o.exr")]) == 0
    back, _ = read_image(tmp_path / "o.exr", LIMIT)
    np.testing.assert_allclose(back[0, 0], [2e5, 1.0, 0.5], rtol=1e-3)


def _strict_loads(text: str):
    def bad(name):
        raise ValueError(f"non-strict JSON constant {name}")

    return json.loads(text, parse_constant=bad)


def _raw_exr(path, px: np.ndarray) -> None:
    """An EXR holding exactly `px` (float32, NaN/Inf included), bypassing our writer's clean-up."""
    import OpenImageIO as oiio

    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(px.shape[1], px.shape[0], px.shape[2], oiio.FLOAT))
    out.write_image(np.ascontiguousarray(px, np.float32))
    out.close()


@pytest.fixture
def bad_probe(tmp_path):
    px = np.full((16, 32, 3), 0.5, np.float32)
    px[2, 3] = [np.inf, 1.0, 2.0]
    px[4, 5, 1] = np.nan
    px[6, 7, 2] = -np.inf
    px[8, 9] = [10.0, 20.0, 30.0]
    _raw_exr(tmp_path / "bad.exr", px)
    return tmp_path / "bad.exr"


def _load(path, policy):
    g = Graph(path.parent)
    params = {"path": path.name} if policy is None else {"path": path.name, "nonfinite": policy}
    g.add_node("HDRLoad", "load", params)
    g.add_node("DiffuseConvolve", "diff", {"size": 4})
    g.connect("load", "image", "diff", "image")
    return g


def test_hdrload_repairs_nonfinite_by_default_and_warns(bad_probe):
    ev = Engine().evaluate(_load(bad_probe, None), ["load", "diff"])
    assert ev.ok
    px = ev.output("load").pixels
    assert np.all(np.isfinite(px))
    assert px[2, 3].tolist() == [10.0, 1.0, 2.0]  # +Inf -> the largest finite value of its channel
    assert px[4, 5, 1] == 0.0 and px[6, 7, 2] == 0.0
    rep = ev.reports["load"]
    assert rep.stats["nonfinite"] == {"nan": 1, "posinf": 1, "neginf": 1}
    assert any("repaired" in m for m in rep.messages)
    coeffs = ev.output("diff", "sh").coefficients
    irr = ev.output("diff", "irradiance").faces
    assert np.all(np.isfinite(coeffs)) and np.all(np.isfinite(irr)) and irr.min() > 0  # nothing black


def test_hdrload_nonfinite_error_and_keep(bad_probe):
    ev = Engine().evaluate(_load(bad_probe, "error"), "load")
    assert not ev.ok and "1 NaN, 1 +Inf, 1 -Inf non-finite samples" in ev.reports["load"].error
    ev = Engine().evaluate(_load(bad_probe, "keep"), "load")
    px = ev.output("load").pixels
    assert np.isposinf(px[2, 3, 0]) and np.isnan(px[4, 5, 1])
    assert any("kept" in m for m in ev.reports["load"].messages)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # `keep` lets NaN through on purpose
def test_sh_lights_and_report_json_are_strict(tmp_path, bad_probe):
    from nodeibl.cli import main
    from nodeibl.datatypes import SH
    from nodeibl.errors import InputError
    from nodeibl.writers import write_value

    g = _load(bad_probe, "keep")
    g.add_node("MedianCut", "mc", {"count": 4})
    g.connect("load", "image", "mc", "image")
    g.output = "diff.sh"
    g.save(tmp_path / "g.json")
    rc = main(["run", str(tmp_path / "g.json"), "-o", str(tmp_path / "sh.json"), "--report", str(tmp_path / "r.json")])
    assert rc == 1 and not (tmp_path / "sh.json").exists()  # refused: never `NaN` in a .json
    _strict_loads((tmp_path / "r.json").read_text())
    with pytest.raises(InputError, match="non-finite"):
        write_value(SH(np.full((9, 3), np.nan, np.float32)), tmp_path / "x.json")
    g2 = _load(bad_probe, None)
    g2.output = "diff.sh"
    g2.save(tmp_path / "g2.json")
    assert main(["run", str(tmp_path / "g2.json"), "-o", str(tmp_path / "sh.json"),
                 "--report", str(tmp_path / "r.json")]) == 0
    _strict_loads((tmp_path / "sh.json").read_text())
    _strict_loads((tmp_path / "r.json").read_text())


def test_report_with_nonfinite_stats_is_strict_json():
    from nodeibl.io.jsonio import report_dumps

    text = report_dumps({"a": float("nan"), "b": [1.0, float("inf")], "c": {"d": -float("inf")}})
    assert _strict_loads(text) == {"a": None, "b": [1.0, None], "c": {"d": None}}


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_every_node_output_is_finite_for_finite_extreme_inputs(tmp_path):
    """A probe holding 1e30 and 3e38 (finite) pixels: no node may answer with Inf or NaN."""
    import dataclasses

    px = np.full((64, 128, 3), 0.5, np.float32)
    px[20, 30] = [3e38, 1e30, 1e30]
    px[50, 10] = [1e30, 0.0, 0.0]
    _raw_exr(tmp_path / "x.exr", px)
    odd = np.full((101, 67, 3), 0.5, np.float32)  # the reported bloom case: 67x101 holding 1e30
    odd[40, 30] = 1e30
    _raw_exr(tmp_path / "odd.exr", odd)
    g = Graph(tmp_path)
    g.add_node("HDRLoad", "l", {"path": "x.exr"})
    g.add_node("HDRLoad", "odd", {"path": "odd.exr"})
    g.add_node("Bloom", "bloom_odd", {})
    g.connect("odd", "image", "bloom_odd", "image")
    g.add_node("CrossToCube", "cube", {"layout": "latlong", "size": 16})
    g.connect("l", "image", "cube", "image")
    ids = []
    for t in ("Bloom", "SCurve", "Retinex", "Exposure", "DiffuseConvolve", "MedianCut"):
        g.add_node(t, t.lower(), {})
        g.connect("l", "image", t.lower(), "image")
        ids.append(t.lower())
    g.add_node("Bloom", "bloom_seed", {"method": "seed", "backend": "numpy"})
    g.connect("l", "image", "bloom_seed", "image")
    g.add_node("SpecularConvolve", "spec", {"size": 8, "levels": 2, "samples": 8})
    g.connect("cube", "cube", "spec", "cube")
    ev = Engine().evaluate(g, [*ids, "bloom_seed", "bloom_odd", "spec", "cube"])
    assert ev.ok, [r.error for r in ev.reports.values() if r.error]
    for nid, outs in ev.values.items():
        for port, value in outs.items():
            for f in dataclasses.fields(value):
                arr = getattr(value, f.name)
                if isinstance(arr, np.ndarray):
                    assert np.isfinite(arr).all(), f"{nid}.{port}.{f.name}"


def test_nan_in_alpha_only_is_found_and_repaired(tmp_path):
    px = np.ones((4, 8, 4), np.float32)
    px[1, 2, 3] = np.nan
    _raw_exr(tmp_path / "a.exr", px)
    g = Graph(tmp_path)
    g.add_node("HDRLoad", "load", {"path": "a.exr"})
    ev = Engine().evaluate(g, "load")
    out = ev.output("load").pixels
    assert out.shape[2] == 4 and np.all(np.isfinite(out)) and out[1, 2, 3] == 0.0
    assert ev.reports["load"].stats["nonfinite"] == {"nan": 1}

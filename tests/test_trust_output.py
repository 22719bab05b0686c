"""Issue 12, points 2-3: EXR fidelity at any finite magnitude, strict JSON, non-finite pixels."""

from __future__ import annotations

import json

import numpy as np
import pytest

from nodeibl.graph import Graph
from nodeibl.io.images import half_is_exact_enough, read_image, write_image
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

"""Every example graph in graphs/ loads, validates and renders finite, non-trivial images from a fresh clone."""

from __future__ import annotations

import numpy as np
import pytest

from nodeibl.datatypes import Image
from nodeibl.graph import Graph
from nodeibl.scheduler import Engine
from tests.conftest import REPO

GRAPHS = sorted((REPO / "graphs").glob("*.json"))
ENGINE = Engine()  # shared, as in the editor: the probes' cubes and irradiance are computed once


def test_there_are_example_graphs():
    names = {g.stem for g in GRAPHS}
    assert {"teapot", "shadows", "median_cut", "probe_to_irradiance", "fig20_tonemapping"} <= names


@pytest.mark.parametrize("path", GRAPHS, ids=[g.stem for g in GRAPHS])
def test_example_graph_runs(path):
    graph = Graph.load(path)
    assert graph.problems(require_inputs=True) == []
    result = ENGINE.evaluate(graph)
    assert result.ok, result.errors()
    nid, port = graph.output_ref()
    value = result.output(nid, port)
    assert isinstance(value, Image)
    rgb = value.rgb
    assert np.isfinite(rgb).all()
    assert rgb.std() > 0.01 and rgb.mean() > 0.02  # an actual picture: not black, not flat


def test_shadows_darken_the_ground_under_the_teapot():
    graph = Graph.load(REPO / "graphs" / "shadows.json")
    graph.set_param("render", "width", 160)
    graph.set_param("render", "height", 120)
    lit = ENGINE.evaluate(graph, "render").output("render").pixels
    graph.set_param("render", "shadow_lights", 0)
    unshadowed = ENGINE.evaluate(graph, "render").output("render").pixels
    # the ground just below the teapot's base is darker with shadows than without
    below = (slice(80, 92), slice(60, 100))
    assert lit[below][..., :3].mean() < 0.9 * unshadowed[below][..., :3].mean()
    # the top of the picture (background far away) is unchanged
    assert np.allclose(lit[:10, :, :3], unshadowed[:10, :, :3], atol=1e-3)

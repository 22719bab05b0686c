"""Mute on a node with nothing to pass through (no input of its output's type connected, e.g. a
render or a loader): it passes nothing; multi and optional inputs downstream go without it, and a
required input errors with a message naming the muted node. Nothing else is affected."""

from __future__ import annotations

import numpy as np

from nodeibl.graph import Graph
from nodeibl.scheduler import Engine
from tests._engine_nodes import REGISTRY


def sheet() -> Graph:
    g = Graph(registry=REGISTRY)
    for i, v in enumerate([1.0, 2.0, 4.0]):
        g.add_node("TestSource", f"s{i}", {"value": v})
    g.add_node("TestSum", "sum")
    for i in range(3):
        g.connect(f"s{i}", "image", "sum", "images")
    g.add_node("TestAdd", "add")
    g.connect("s1", "image", "add", "a")
    g.connect("s2", "image", "add", "b")
    return g


def test_muted_source_passes_nothing_and_a_multi_input_goes_without_it():
    g = sheet()
    g.nodes["s1"].mute = True
    ev = Engine().evaluate(g, ["sum", "add", "s0"])
    assert ev.reports["s1"].status == "computed"  # muting is not an error of the muted node
    assert ev.reports["sum"].status == "computed"
    assert np.all(ev.output("sum").pixels == 5.0)  # 1 + 4: s1 contributes nothing
    assert np.all(ev.output("s0").pixels == 1.0)
    # a required input fed by it errors, naming the muted node
    rep = ev.reports["add"]
    assert rep.status == "error"
    assert "upstream node 's1' is muted and passes nothing" in rep.error and "input 'a'" in rep.error


def test_an_optional_input_goes_without_a_muted_source():
    g = sheet()
    g.nodes["s2"].mute = True
    ev = Engine().evaluate(g, ["add"])
    assert ev.reports["add"].status == "computed"
    assert np.all(ev.output("add").pixels == 2.0)  # b (from the muted s2) is None


def test_mute_chain_and_disk_cache_of_an_empty_result(tmp_path):
    g = sheet()
    g.add_node("TestAdd", "pass")
    g.connect("s1", "image", "pass", "a")
    g.connect("pass", "image", "sum", "images")
    g.nodes["s1"].mute = True
    g.nodes["pass"].mute = True  # muted with a muted (empty) upstream: passes nothing too
    eng = Engine(cache_dir=str(tmp_path))
    ev = eng.evaluate(g, ["sum"])
    assert np.all(ev.output("sum").pixels == 5.0)
    ev2 = Engine(cache_dir=str(tmp_path)).evaluate(g, ["sum"])
    assert ev2.reports["sum"].status == "cached" and np.all(ev2.output("sum").pixels == 5.0)

"""The engine's public steps: Engine.plan, one param coercion, check() before compute(), the first
declared output, injectable registries, Graph.apply_overrides / resolve_target, run_node's engine path."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest

from nodeibl import cli, registry
from nodeibl.datatypes import Cube, Image
from nodeibl.errors import GraphError, InputError, NodeiblError, UsageError
from nodeibl.graph import Graph
from nodeibl.params import Float
from nodeibl.registry import BUILTINS, Input, NodeType, Output, coerce_param
from nodeibl.scheduler import ERROR, Engine
from nodeibl.testing import run_node
from tests._engine_nodes import CALLS, REGISTRY


class TwoOutputs(NodeType):
    type_name = "ApiTwoOutputs"
    outputs = (Output("first", "image"), Output("second", "image"))

    def compute(self, ctx, inputs, params):
        # returned in the other order: "the first output" must still be `first`
        return {"second": Image(np.full((1, 1, 3), 2.0, np.float32)),
                "first": Image(np.full((1, 1, 3), 1.0, np.float32))}


class Checked(NodeType):
    type_name = "ApiChecked"
    inputs = (Input("a", "image", optional=True), Input("b", "image", optional=True))
    outputs = (Output("image", "image"),)
    params = (Float("gain", 1.0, "multiplier", min=0.0, max=4.0),)
    runs: list[set[str]] = []

    def check(self, params, connected):
        return [] if len({"a", "b"} & connected) == 1 else ["connect exactly one of 'a' or 'b'"]

    def compute(self, ctx, inputs, params):
        Checked.runs.append({k for k, v in inputs.items() if v is not None})
        src = inputs["a"] if inputs["a"] is not None else inputs["b"]
        return {"image": Image(src.pixels * np.float32(params["gain"]))}


class WrongType(NodeType):
    type_name = "ApiWrongType"
    outputs = (Output("image", "image"),)

    def compute(self, ctx, inputs, params):
        return {"image": Cube(np.zeros((6, 1, 1, 3), np.float32))}  # a cube from an image output


API = REGISTRY.extended(TwoOutputs, Checked, WrongType)


def chain() -> Graph:
    g = Graph(registry=API)
    g.add_node("TestSource", "s", {"value": 1.0})
    g.add_node("TestAdd", "a", {"offset": 1.0})
    g.add_node("TestAdd", "b", {"offset": 2.0})
    g.add_node("TestSource", "unrelated")
    g.connect("s", "image", "a", "a")
    g.connect("a", "image", "b", "a")
    return g


def test_plan_orders_keys_and_edges_only_what_the_targets_need():
    g = chain()
    plan = Engine().plan(g, "b")
    assert plan.order == ["s", "a", "b"] and plan.targets == ["b"]
    assert [str(e) for e in plan.incoming["b"]] == ["a.image -> b.a"] and plan.incoming["s"] == []
    assert plan.classes["a"] is REGISTRY.get("TestAdd")
    ev = Engine().evaluate(g, "b")
    assert {nid: r.key for nid, r in ev.reports.items()} == plan.keys  # evaluate runs this very plan
    g.set_param("a", "offset", 5.0)
    again = Engine().plan(g, "b")
    assert again.keys["s"] == plan.keys["s"] and again.keys["a"] != plan.keys["a"] != again.keys["b"]
    with pytest.raises(GraphError, match="no such node"):
        Engine().plan(g, "ghost")


def test_one_coercion_routine_behind_every_entry_point(tmp_path):
    cls = API.get("ApiChecked")
    value, problem = coerce_param(cls, "gain", 9.0, "here")
    assert value is None and str(problem) == "here: 9 is above the maximum 4"
    assert coerce_param(cls, "gain", "2.5", "x", parse=True) == (2.5, None)
    _, unknown = coerce_param(cls, "gian", 1.0, "x")
    assert "unknown parameter" in unknown.message and "has no param 'gian'" in unknown.message
    # the same refusal from the loader, Graph.set_param, --set and run_node
    doc = {"format": "nodeibl-graph", "version": 1,
           "nodes": [{"id": "s", "type": "TestSource"}, {"id": "c", "type": "ApiChecked", "params": {"gain": 9.0}}],
           "edges": [{"from": "s.image", "to": "c.a"}]}
    with pytest.raises(GraphError, match="above the maximum 4"):
        Graph.from_json(doc, registry=API)
    doc["nodes"][1]["params"] = {}
    g = Graph.from_json(doc, registry=API)
    with pytest.raises(GraphError, match="above the maximum 4"):
        g.set_param("c", "gain", 9.0)
    with pytest.raises(GraphError, match=r"--set c\.gain: 9 is above the maximum 4"):
        g.apply_overrides(["c.gain=9"])
    with pytest.raises(UsageError, match="ID.PARAM=VALUE"):
        g.apply_overrides(["gain=9"])
    with pytest.raises(GraphError, match="above the maximum 4"):
        run_node("ApiChecked", {"a": Image(np.ones((1, 1, 3), np.float32))}, catalogue=API, gain=9.0)


def test_engine_runs_check_before_compute_on_what_arrived():
    Checked.runs.clear()
    g = Graph(registry=API)
    g.add_node("TestSource", "s1")
    g.add_node("TestSource", "s2")
    g.add_node("ApiChecked", "c")
    g.connect("s1", "image", "c", "a")
    g.connect("s2", "image", "c", "b")
    rep = Engine().evaluate(g, "c").reports["c"]
    assert rep.status == ERROR and "connect exactly one of 'a' or 'b'" in rep.error
    assert isinstance(rep.exception, InputError) and Checked.runs == []  # compute never ran
    # a muted upstream with nothing to pass through leaves `b` unconnected: now exactly one arrives
    g.nodes["s2"].mute = True
    ev = Engine().evaluate(g, "c")
    assert ev.ok and Checked.runs == [{"a"}]


def test_first_output_is_the_first_declared_one():
    g = Graph(registry=API)
    g.add_node("ApiTwoOutputs", "t")
    ev = Engine().evaluate(g, "t")
    assert float(ev.output("t").pixels[0, 0, 0]) == 1.0
    assert float(ev.output("t", "second").pixels[0, 0, 0]) == 2.0
    assert API.get("ApiTwoOutputs").first_output(ev.values["t"]) is ev.values["t"]["first"]
    g.output = "t"
    assert g.resolve_target() == ("t", None) and g.resolve_target("t.second") == ("t", "second")
    with pytest.raises(GraphError, match=r"has no output 'third' \(has: first, second\)"):
        g.resolve_target("t.third")


def test_graphs_and_engines_look_types_up_in_their_registry():
    assert BUILTINS.get("TestSource") is None and BUILTINS.get("ApiChecked") is None  # no test leaks
    with pytest.raises(GraphError, match="unknown node type 'TestSource'"):
        Graph().add_node("TestSource")
    g = chain()
    assert g.nodes["s"].cls is REGISTRY.get("TestSource") and g.copy().nodes["s"].cls is g.nodes["s"].cls
    with pytest.raises(GraphError, match="unknown node type 'TestSource'"):
        Engine(registry=BUILTINS).plan(g, "b")  # an engine given a catalogue resolves through it
    assert Engine(registry=API).evaluate(g, "b").ok


def test_registering_into_redirects_register():
    class Plugin(NodeType):
        type_name = "ApiPlugin"
        outputs = (Output("image", "image"),)

        def compute(self, ctx, inputs, params):
            return {"image": Image(np.zeros((1, 1, 3), np.float32))}

    child = BUILTINS.extended()
    with registry.registering_into(child):
        registry.register(Plugin)
    assert child.get("ApiPlugin") is Plugin and BUILTINS.get("ApiPlugin") is None


def test_run_node_goes_through_the_engine_path():
    with pytest.raises(NodeiblError, match="output 'image' should be image, got cube"):
        run_node("ApiWrongType", catalogue=API)
    with pytest.raises(InputError, match=r"node 'test' \(ApiChecked\): connect exactly one"):
        run_node("ApiChecked", {}, catalogue=API)
    img = Image(np.full((2, 2, 3), 3.0, np.float32))
    out, _ = run_node("ApiChecked", {"b": img}, catalogue=API, gain=2.0)
    assert float(out["image"].pixels.max()) == 6.0
    out, _ = run_node("TestAdd", {"a": img}, catalogue=API, mute=True, offset=1.0)
    assert float(out["image"].pixels.max()) == 3.0  # muted: passed through, offset not added
    out, ctx = run_node("TestAdd", {"a": img}, catalogue=API, offset=1.0)
    assert float(out["image"].pixels.max()) == 4.0 and ctx.stats["mean"] == 4.0
    assert CALLS["test"] >= 1


def test_nodes_json_shows_cacheable_and_uses_gl(capsys):
    assert cli.main(["nodes", "--json"]) == 0
    by_type: dict[str, Any] = {d["type"]: d for d in json.loads(capsys.readouterr().out)}
    assert by_type["Save"]["cacheable"] is False and by_type["RenderToFBO"]["uses_gl"] is True
    assert by_type["Constant"]["cacheable"] is True and by_type["Constant"]["uses_gl"] is False

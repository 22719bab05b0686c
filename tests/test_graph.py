"""Graph model and JSON format: round trip, every load-time validation error, versions, migration."""

from __future__ import annotations

import copy
import json

import pytest

from nodeibl import graph as graph_mod
from nodeibl.errors import GraphError
from nodeibl.graph import Graph
from nodeibl.params import Float
from nodeibl.registry import NodeType, Output
from tests._engine_nodes import REGISTRY


def doc(nodes=None, edges=None, **extra):
    d = {"format": "nodeibl-graph", "version": 1,
         "nodes": nodes if nodes is not None else [
             {"id": "src", "type": "TestSource", "params": {"value": 2.0}, "ui": {"pos": [0, 0]}},
             {"id": "add", "type": "TestAdd", "params": {"offset": 1.0}}],
         "edges": edges if edges is not None else [{"from": "src.image", "to": "add.a"}],
         "output": "add"}
    d.update(extra)
    return d


def problems_of(d) -> list[str]:
    with pytest.raises(GraphError) as info:
        Graph.from_json(d, registry=REGISTRY)
    return [str(p) for p in info.value.problems]


def test_round_trip_is_identical():
    d = doc()
    g = Graph.from_json(d, registry=REGISTRY)
    assert g.to_json() == d
    again = Graph.from_json(json.loads(g.dumps()), registry=REGISTRY)
    assert again.to_json() == d


def test_unknown_keys_survive_resave():
    d = doc(comment="kept", studio={"shot": 12})
    d["nodes"][0]["label"] = "my source"
    d["edges"][0]["color"] = "#ff0000"
    out = Graph.from_json(d, registry=REGISTRY).to_json()
    assert out["comment"] == "kept" and out["studio"] == {"shot": 12}
    assert out["nodes"][0]["label"] == "my source"
    assert out["edges"][0]["color"] == "#ff0000"


def test_unknown_node_type_named():
    d = doc()
    d["nodes"][1]["type"] = "Blur9000"
    (msg,) = problems_of(d)
    assert "node 'add'" in msg and "unknown node type 'Blur9000'" in msg


def test_unknown_param_and_out_of_range_both_reported():
    d = doc()
    d["nodes"][1]["params"] = {"offset": "big", "colour": 1}
    msgs = problems_of(d)
    assert any("param 'offset'" in m and "expected a number" in m for m in msgs)
    assert any("param 'colour'" in m and "unknown parameter" in m for m in msgs)


def test_out_of_range_value():
    reg = REGISTRY.extended(type("TestRanged", (NodeType,), {
        "type_name": "TestRanged", "outputs": (Output("image", "image"),),
        "params": (Float("gain", 1.0, "gain", min=0.0, max=4.0),),
        "compute": lambda self, ctx, i, p: {}}))
    d = doc(nodes=[{"id": "r", "type": "TestRanged", "params": {"gain": 9.0}}], edges=[])
    d.pop("output")
    with pytest.raises(GraphError) as info:
        Graph.from_json(d, registry=reg)
    (msg,) = [str(p) for p in info.value.problems]
    assert "node 'r' (TestRanged) param 'gain'" in msg and "above the maximum 4" in msg


def test_type_mismatched_edge_named():
    d = doc(nodes=[{"id": "sh", "type": "TestSH"}, {"id": "add", "type": "TestAdd"}],
            edges=[{"from": "sh.sh", "to": "add.a"}])
    (msg,) = problems_of(d)
    assert "edge 'sh.sh' -> 'add.a'" in msg and "cannot connect sh output 'sh.sh' to image input 'add.a'" in msg


def test_dangling_edge_and_bad_ports():
    d = doc(edges=[{"from": "ghost.image", "to": "add.a"}, {"from": "src.nope", "to": "add.b"},
                   {"from": "src.image", "to": "add.zzz"}, {"from": "src", "to": "add.a"}])
    msgs = problems_of(d)
    assert any("dangling: no node 'ghost'" in m for m in msgs)
    assert any("has no output 'nope'" in m for m in msgs)
    assert any("has no input 'zzz'" in m for m in msgs)
    assert any("must be 'node.port'" in m for m in msgs)


def test_single_input_with_two_edges_refused():
    d = doc(nodes=[{"id": "s1", "type": "TestSource"}, {"id": "s2", "type": "TestSource"},
                   {"id": "add", "type": "TestAdd"}],
            edges=[{"from": "s1.image", "to": "add.a"}, {"from": "s2.image", "to": "add.a"}])
    (msg,) = problems_of(d)
    assert "input 'add.a' takes one edge" in msg


def test_cycle_named():
    d = doc(nodes=[{"id": "a", "type": "TestAdd"}, {"id": "b", "type": "TestAdd"}],
            edges=[{"from": "a.image", "to": "b.a"}, {"from": "b.image", "to": "a.a"}], output="b")
    (msg,) = problems_of(d)
    assert "cycle" in msg and "a" in msg and "b" in msg


def test_duplicate_and_invalid_ids():
    d = doc(nodes=[{"id": "x", "type": "TestSource"}, {"id": "x", "type": "TestSource"},
                   {"id": "has.dot", "type": "TestSource"}], edges=[])
    d.pop("output")
    msgs = problems_of(d)
    assert any("node 'x'" in m and "used twice" in m for m in msgs)
    assert any("invalid node id 'has.dot'" in m for m in msgs)


def test_output_must_exist():
    msgs = problems_of(doc(output="nowhere"))
    assert any("output" in m and "no node 'nowhere'" in m for m in msgs)


def test_newer_version_refused_clearly():
    msgs = problems_of(doc(version=99))
    assert msgs == ["version: the file is format version 99; this nodeibl reads up to version 1 — upgrade nodeibl"]


def test_wrong_format_and_garbage():
    assert "expected \"nodeibl-graph\"" in problems_of(doc(format="other"))[0]
    assert "JSON object" in problems_of([1, 2])[0]


def test_older_format_version_is_migrated(monkeypatch):
    def v0_to_v1(d):
        d = copy.deepcopy(d)
        d["edges"] = [{"from": a, "to": b} for a, b in d.pop("links")]
        return d

    monkeypatch.setitem(graph_mod.MIGRATIONS, 0, v0_to_v1)
    old = doc(version=0)
    old["links"] = [["src.image", "add.a"]]
    old.pop("edges")
    g = Graph.from_json(old, registry=REGISTRY)
    assert g.to_json()["version"] == 1
    assert [str(e) for e in g.edges] == ["src.image -> add.a"]


def test_node_type_version_migration_and_refusal():
    @REGISTRY.register
    class TestVersioned(NodeType):
        type_name = "TestVersioned"
        version = 2
        outputs = (Output("image", "image"),)
        params = (Float("gain", 1.0, "renamed from 'amount' in version 2"),)

        @classmethod
        def migrate(cls, params, from_version):
            if from_version < 2 and "amount" in params:
                params["gain"] = params.pop("amount")
            return params

        def compute(self, ctx, inputs, params):
            return {}

    d = doc(nodes=[{"id": "v", "type": "TestVersioned", "params": {"amount": 3.0}}], edges=[])
    d.pop("output")
    g = Graph.from_json(d, registry=REGISTRY)
    assert g.nodes["v"].params == {"gain": 3.0}
    assert g.to_json()["nodes"][0]["version"] == 2
    d["nodes"][0]["version"] = 5
    (msg,) = problems_of(d)
    assert "implementation version 5" in msg and "upgrade" in msg


def test_editing_api_validates():
    g = Graph(registry=REGISTRY)
    g.add_node("TestSource", "s")
    g.add_node("TestAdd", "a")
    g.add_node("TestSH", "h")
    g.connect("s", "image", "a", "a")
    assert "cannot connect sh output" in g.can_connect("h", "sh", "a", "b")
    assert "cycle" in g.can_connect("a", "image", "a", "b")
    with pytest.raises(GraphError, match="param 'offset'"):
        g.set_param("a", "offset", "x")
    g.add_node("TestSource", "s2")
    _, replaced = g.connect("s2", "image", "a", "a")
    assert [str(e) for e in replaced] == ["s.image -> a.a"]
    assert len(g.edges_into("a", "a")) == 1
    removed = g.remove_node("s2")
    assert len(removed) == 1 and not g.edges
    assert g.unique_id("s") == "s1"


def test_save_is_atomic_and_rebases_relative_paths(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b" / "deep").mkdir(parents=True)
    (tmp_path / "a" / "probe.hdr").write_bytes(b"x")
    d = doc(nodes=[{"id": "s", "type": "TestSource", "params": {"path": "probe.hdr"}}], edges=[])
    d.pop("output")
    src = tmp_path / "a" / "g.json"
    src.write_text(json.dumps(d))
    g = Graph.load(src, registry=REGISTRY)
    g.save(tmp_path / "b" / "deep" / "g.json")
    saved = json.loads((tmp_path / "b" / "deep" / "g.json").read_text())
    assert saved["nodes"][0]["params"]["path"] == "../../a/probe.hdr"
    assert (g.base_dir / g.nodes["s"].params["path"]).resolve() == (tmp_path / "a" / "probe.hdr").resolve()
    assert not [p for p in (tmp_path / "b" / "deep").iterdir() if p.name.startswith(".")]


def test_load_reports_json_syntax_position(tmp_path):
    p = tmp_path / "bad.json"
    p.write_text('{"format": "nodeibl-graph",\n "version": 1,,}')
    with pytest.raises(GraphError) as info:
        Graph.load(p, registry=REGISTRY)
    assert "bad.json:2:" in str(info.value) and "invalid JSON" in str(info.value)


def test_subgraph_json_for_clipboard():
    g = Graph.from_json(doc(), registry=REGISTRY)
    clip = g.subgraph_json(["add"])
    assert [n["id"] for n in clip["nodes"]] == ["add"] and clip["edges"] == []


def test_register_refuses_a_node_type_without_compute():
    with pytest.raises(TypeError, match="does not define compute"):
        REGISTRY.extended().register(type("TestNoCompute", (NodeType,), {"type_name": "TestNoCompute"}))


def test_extended_registry_keeps_test_types_out_of_the_builtins():
    from nodeibl import registry as reg

    class OnlyHere(NodeType):
        type_name = "OnlyHereForThisTest"
        outputs = (Output("image", "image"),)

        def compute(self, ctx, inputs, params):
            return {}

    child = reg.BUILTINS.extended(OnlyHere)
    assert child.get("OnlyHereForThisTest") is OnlyHere
    assert child.get("SCurve") is reg.get("SCurve")  # the built-ins stay visible
    assert reg.get("OnlyHereForThisTest") is None and "OnlyHereForThisTest" not in reg.catalogue()
    assert list(child.catalogue()) == sorted(child.catalogue()) and "OnlyHereForThisTest" in child.catalogue()
    with pytest.raises(ValueError, match="registered twice"):
        child.extended().register(type("Clash", (OnlyHere,), {}))

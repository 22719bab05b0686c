"""The run's graph walks (nodeibl/dag.py) agree with networkx on every graph, and a run no longer
imports networkx."""

from __future__ import annotations

import random
import subprocess
import sys
from pathlib import Path

import networkx as nx
import pytest

from nodeibl import dag
from nodeibl.graph import Graph
from nodeibl.scheduler import Engine

GRAPHS = sorted((Path(__file__).resolve().parents[1] / "graphs").glob("*.json"))


def _random(seed: int, cyclic: bool) -> tuple[list[str], list[tuple[str, str]]]:
    rng = random.Random(seed)
    nodes = [f"n{k}" for k in rng.sample(range(40), rng.randint(1, 25))]
    edges = []
    for _ in range(rng.randint(0, 60)):
        a, b = rng.sample(range(len(nodes)), 2) if len(nodes) > 1 else (0, 0)
        if not cyclic and a > b:
            a, b = b, a
        if a != b or cyclic:
            edges.append((nodes[a], nodes[b]))
    if rng.random() < 0.3:  # an edge to a node not listed, twice: added once, at the end
        edges += [(nodes[0], "extra"), (nodes[0], "extra")]
    return nodes, edges


@pytest.mark.parametrize("seed", range(60))
def test_walks_match_networkx(seed) -> None:
    nodes, edges = _random(seed, cyclic=seed % 3 == 0)
    g = nx.DiGraph()
    g.add_nodes_from(nodes)
    g.add_edges_from(edges)
    d = dag.Dag(nodes, edges)
    assert list(d.succ) == list(g.nodes)
    try:
        want = list(nx.topological_sort(g))
    except nx.NetworkXUnfeasible:
        want = None
    if want is None:
        with pytest.raises(dag.CycleError):
            dag.topological_order(d)
        assert dag.has_cycle(d)
    else:
        assert dag.topological_order(d) == want and not dag.has_cycle(d)
    for n in g.nodes:
        assert dag.ancestors(d, n) == nx.ancestors(g, n)
        for m in list(g.nodes)[:8]:
            assert dag.has_path(d, n, m) == nx.has_path(g, n, m), (n, m)


@pytest.mark.parametrize("path", GRAPHS, ids=lambda p: p.name)
def test_plans_keep_networkx_order(path) -> None:
    graph = Graph.load(path)
    target = graph.output_ref()[0]
    dg = graph.digraph()
    needed = nx.ancestors(dg, target) | {target}
    assert Engine(memory_bytes=0).plan(graph, target).order == [n for n in nx.topological_sort(dg) if n in needed]


def test_a_cycle_is_still_named(tmp_path) -> None:
    g = Graph()
    for nid in ("a", "b", "c"):
        g.add_node("Exposure", nid)
    g.connect("a", "image", "b", "image")
    g.connect("b", "image", "c", "image")
    assert g.can_connect("c", "image", "a", "image") is not None  # would close a -> b -> c -> a
    assert g.can_connect("a", "image", "c", "image") is None
    g.edges.append(type(g.edges[0])("c", "image", "a", "image"))  # forced in, as a hand-edited file could
    msgs = [p.message for p in g.problems()]
    assert any("cycle: a -> b -> c -> a" in m for m in msgs), msgs


def test_a_run_does_not_import_networkx(tmp_path) -> None:
    g = Graph()
    g.add_node("Constant", "c", {"width": 4, "height": 2})
    g.add_node("Exposure", "e")
    g.connect("c", "image", "e", "image")
    g.output = "e"
    path = tmp_path / "g.json"
    g.save(path)
    code = ("import sys\nfrom nodeibl.cli import main\n"
            f"rc = main(['run', {str(path)!r}, '-o', {str(tmp_path / 'o.exr')!r}])\n"
            "print(rc, 'networkx' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=tmp_path)
    assert out.stdout.strip() == "0 False"

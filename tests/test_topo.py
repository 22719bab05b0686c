"""nodeibl.topo against networkx: the same order, ancestors and cycle verdicts (the scheduler's run
order, and with it every timings table and report, must not change)."""

from __future__ import annotations

import random

import networkx as nx
import pytest

from nodeibl import topo


def _random_graph(rng: random.Random, n: int, m: int, acyclic: bool) -> tuple[list[str], list[tuple[str, str]]]:
    nodes = [f"n{i}" for i in rng.sample(range(n), n)]  # insertion order is not the index order
    edges = []
    for _ in range(m):
        a, b = rng.sample(range(n), 2)
        if acyclic and a > b:
            a, b = b, a
        edges.append((f"n{a}", f"n{b}"))
    if edges and rng.random() < 0.5:
        edges.append(edges[0])  # a duplicate pair (a DiGraph keeps one)
    return nodes, edges


@pytest.mark.parametrize("seed", range(40))
def test_order_ancestors_and_cycles_match_networkx(seed):
    rng = random.Random(seed)
    nodes, edges = _random_graph(rng, rng.randint(2, 25), rng.randint(0, 40), acyclic=seed % 4 != 0)
    g = nx.DiGraph()
    g.add_nodes_from(nodes)
    g.add_edges_from(edges)
    acyclic = nx.is_directed_acyclic_graph(g)
    assert topo.has_cycle(nodes, edges) is not acyclic
    if acyclic:
        assert topo.topological_order(nodes, edges) == list(nx.topological_sort(g))
    else:
        with pytest.raises(topo.CycleError):
            topo.topological_order(nodes, edges)
    for v in nodes:
        assert topo.ancestors(edges, v) == nx.ancestors(g, v)


def test_an_edge_to_an_unlisted_node_is_a_node():
    assert topo.topological_order(["a"], [("a", "b")]) == ["a", "b"]

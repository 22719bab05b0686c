"""Topological order and ancestors of a node graph in plain Python.

Why not networkx here: importing it costs ~0.16 s per process, more than a small graph's whole
compute, and `nodeibl run` needs only these two walks. The order is networkx's own
(`topological_sort` = its `topological_generations` flattened: generations in node insertion
order, children in edge insertion order), so runs, timings tables and reports list nodes exactly
as before. The editor and the cycle *message* (`Graph.problems`) still use networkx.
"""

from __future__ import annotations

from collections.abc import Iterable


class CycleError(ValueError):
    """The graph has a cycle (no topological order exists)."""


def _successors(nodes: Iterable[str], edges: Iterable[tuple[str, str]]) -> dict[str, list[str]]:
    succ: dict[str, list[str]] = {n: [] for n in nodes}
    seen: set[tuple[str, str]] = set()
    for a, b in edges:
        for n in (a, b):  # networkx adds an edge's unknown ends as nodes, after the known ones
            succ.setdefault(n, [])
        if (a, b) not in seen:  # a DiGraph keeps one edge per pair, at its first insertion
            seen.add((a, b))
            succ[a].append(b)
    return succ


def topological_order(nodes: Iterable[str], edges: Iterable[tuple[str, str]]) -> list[str]:
    """Every node, each after all its predecessors, in `networkx.topological_sort`'s order; raises
    CycleError when there is none."""
    succ = _successors(nodes, edges)
    indegree = dict.fromkeys(succ, 0)
    for children in succ.values():
        for c in children:
            indegree[c] += 1
    generation = [n for n, d in indegree.items() if d == 0]
    order: list[str] = []
    while generation:
        order.extend(generation)
        nxt = []
        for n in generation:
            for c in succ[n]:
                indegree[c] -= 1
                if indegree[c] == 0:
                    nxt.append(c)
        generation = nxt
    if len(order) != len(succ):
        raise CycleError("the graph has a cycle")
    return order


def has_cycle(nodes: Iterable[str], edges: Iterable[tuple[str, str]]) -> bool:
    try:
        topological_order(nodes, edges)
    except CycleError:
        return True
    return False


def ancestors(edges: Iterable[tuple[str, str]], node: str) -> set[str]:
    """Every node with a path to `node`, never `node` itself (as `networkx.ancestors`)."""
    pred: dict[str, list[str]] = {}
    for a, b in edges:
        pred.setdefault(b, []).append(a)
    seen = {node}
    stack = list(pred.get(node, ()))
    while stack:
        n = stack.pop()
        if n not in seen:
            seen.add(n)
            stack.extend(pred.get(n, ()))
    seen.discard(node)
    return seen

"""The few dependency-graph walks a run needs (order, ancestors, reachability), without networkx.

Why: importing networkx takes ~0.16 s (its algorithms package and backend entry points), a sixth of a
tiny run and ~6 % of the 8K chain, and `run` needs only these walks. networkx stays the library of
the editor's auto-layout and of `Graph.digraph()`; the order here is exactly
`networkx.topological_sort` on that digraph (tested against it), so schedules do not change.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable


class CycleError(ValueError):
    """The graph has a cycle, so it has no topological order."""


class Dag:
    """Nodes in insertion order and, per node, its distinct successors in the order their first edge
    was added: the same adjacency `networkx.DiGraph` keeps (an edge to an unknown node adds it)."""

    def __init__(self, nodes: Iterable[str] = (), edges: Iterable[tuple[str, str]] = ()) -> None:
        self.succ: dict[str, dict[str, None]] = {}
        self.pred: dict[str, dict[str, None]] = {}
        for n in nodes:
            self.add_node(n)
        for a, b in edges:
            self.add_node(a)
            self.add_node(b)
            self.succ[a][b] = None
            self.pred[b][a] = None

    def add_node(self, n: str) -> None:
        if n not in self.succ:
            self.succ[n] = {}
            self.pred[n] = {}

    def __contains__(self, n: object) -> bool:
        return n in self.succ


def topological_order(dag: Dag) -> list[str]:
    """Every node after all its predecessors, generation by generation as networkx's
    `topological_sort` yields them; raises CycleError if there is none."""
    indegree = {n: len(p) for n, p in dag.pred.items() if p}
    ready = [n for n, p in dag.pred.items() if not p]
    order: list[str] = []
    while ready:
        generation, ready = ready, []
        for n in generation:
            for child in dag.succ[n]:
                indegree[child] -= 1
                if indegree[child] == 0:
                    ready.append(child)
                    del indegree[child]
        order.extend(generation)
    if indegree:
        raise CycleError("the graph has a cycle")
    return order


def has_cycle(dag: Dag) -> bool:
    try:
        topological_order(dag)
    except CycleError:
        return True
    return False


def ancestors(dag: Dag, node: str) -> set[str]:
    """The nodes from which `node` can be reached, `node` itself left out (as networkx.ancestors)."""
    seen: set[str] = set()
    todo = deque([node])
    while todo:
        for p in dag.pred[todo.popleft()]:
            if p not in seen and p != node:
                seen.add(p)
                todo.append(p)
    return seen


def has_path(dag: Dag, src: str, dst: str) -> bool:
    """Whether `dst` can be reached from `src` (a node reaches itself)."""
    if src == dst:
        return src in dag
    seen = {src}
    todo = deque([src])
    while todo:
        for c in dag.succ[todo.popleft()]:
            if c == dst:
                return True
            if c not in seen:
                seen.add(c)
                todo.append(c)
    return False

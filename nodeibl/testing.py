"""Helpers for tests and scripts: run one node type through the real engine path.

`run_node` builds a one-node graph (plus one private source node per given input value) in a child
catalogue of the built-ins and evaluates it with `Engine(diagnostics=True)`, so what a node test sees
is what a graph run does: params coerced by the loader's routine, `check()` before `compute()`, the
output type checks and the memory-peak refusal. A failure raises the node's own exception class with
the engine's one-line message (which names the node and its type).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from . import registry
from .context import CancelToken, ComputeContext
from .errors import GraphError, Problem
from .registry import NodeType, Output, Registry


def coerce_params(type_name: str, params: dict[str, Any]) -> dict[str, Any]:
    """Defaults overlaid with `params`, each validated by its spec (errors name node type and param)."""
    cls = _node_type(registry.BUILTINS, type_name)
    values, problems = registry.coerce_params(cls, params, type_name)
    if problems:
        raise GraphError(problems[0])
    return {**cls.defaults(), **values}


def _node_type(catalogue: Registry, type_name: str) -> type[NodeType]:
    cls = catalogue.get(type_name)
    if cls is None:
        raise GraphError(Problem(type_name, "unknown node type"))
    return cls


def _attributed(exc: BaseException | None, message: str) -> BaseException:
    """The node's exception, of its own class, with the engine's message (which names the node)."""
    if exc is None:
        return GraphError(Problem("", message))
    try:
        return type(exc)(message)
    except Exception:  # noqa: BLE001 - a class that cannot take one message: raise it as it was
        return exc


def _source(name: str, port_type: str, value: Any) -> type[NodeType]:
    """A private node type whose only output is `value` (typed as the input it feeds)."""

    def compute(self: NodeType, ctx: Any, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        return {"value": value}

    return type(name, (NodeType,), {"type_name": name, "category": "Test", "cacheable": False,
                                    "outputs": (Output("value", port_type),), "compute": compute})


def run_node(type_name: str, inputs: dict[str, Any] | None = None, base_dir: str | Path = ".",
             mute: bool = False, catalogue: Registry | None = None,
             **params: Any) -> tuple[dict[str, Any], ComputeContext]:
    """Compute one node: returns (outputs by port name, a context holding its stats and messages).

    Inputs not given (or given as None) are unconnected: optional ones arrive as None (multi
    inputs: an empty list), a required one fails as in a graph. A multi input takes a list, one
    source node per item. `mute` bypasses the node as the editor's mute does; `catalogue` is where
    `type_name` is looked up (default: the built-ins).
    """
    from .graph import Graph
    from .scheduler import ERROR, Engine

    parent = catalogue if catalogue is not None else registry.BUILTINS
    cls = _node_type(parent, type_name)
    given = dict(inputs or {})
    unknown = sorted(set(given) - {p.name for p in cls.inputs})
    if unknown:
        raise GraphError(Problem(type_name, f"unknown input(s) {unknown}"))
    child = parent.extended()
    graph = Graph(base_dir, child)
    edges: list[tuple[str, str]] = []
    for port in cls.inputs:
        value = given.get(port.name)
        if value is None:
            continue
        items = list(value) if port.multi and isinstance(value, (list, tuple)) else [value]
        for j, item in enumerate(items):
            name = f"Given_{port.name}_{j}"
            child.register(_source(name, port.type, item))
            graph.add_node(name, name)
            edges.append((name, port.name))
    node = graph.add_node(type_name, "test", params)
    node.mute = mute
    for src, port_name in edges:
        graph.connect(src, "value", "test", port_name)
    result = Engine(memory_bytes=0, diagnostics=True).evaluate(graph, "test")
    for nid, report in result.reports.items():
        if report.status == ERROR:
            raise _attributed(report.exception, report.error or f"node '{nid}' failed")
    report = result.reports["test"]
    ctx = ComputeContext("test", type_name, graph.base_dir, CancelToken())
    ctx.stats, ctx.messages = report.stats, report.messages
    return result.values["test"], ctx

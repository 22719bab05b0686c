"""Helpers for tests and scripts: run one node type directly, without a graph."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from . import registry
from .context import CancelToken, ComputeContext
from .errors import GraphError, Problem


def coerce_params(type_name: str, params: dict[str, Any]) -> dict[str, Any]:
    """Defaults overlaid with `params`, each validated by its spec (errors name node type and param)."""
    cls = registry.get(type_name)
    if cls is None:
        raise GraphError(Problem(type_name, "unknown node type"))
    values = cls.defaults()
    for name, value in params.items():
        spec = cls.param(name)
        if spec is None:
            raise GraphError(Problem(f"{type_name}.{name}", "unknown parameter"))
        values[name] = spec.coerce(value)
    return values


def run_node(type_name: str, inputs: dict[str, Any] | None = None, base_dir: str | Path = ".",
             **params: Any) -> tuple[dict[str, Any], ComputeContext]:
    """Compute one node: returns (outputs by port name, the context with its stats and messages).

    Unconnected optional inputs are None (multi inputs: an empty list), as in a graph evaluation.
    """
    cls = registry.get(type_name)
    if cls is None:
        raise GraphError(Problem(type_name, "unknown node type"))
    values = coerce_params(type_name, params)
    given = dict(inputs or {})
    full: dict[str, Any] = {}
    for port in cls.inputs:
        if port.name in given:
            v = given.pop(port.name)
            full[port.name] = list(v) if port.multi and isinstance(v, (list, tuple)) else (
                [v] if port.multi else v)
        else:
            full[port.name] = [] if port.multi else None
    if given:
        raise GraphError(Problem(type_name, f"unknown input(s) {sorted(given)}"))
    ctx = ComputeContext("test", type_name, Path(base_dir), CancelToken())
    out = cls().compute(ctx, full, values)
    return out, ctx

"""Architecture rules a newcomer can rely on: no import circles (function-level imports included),
and no module in `nodeibl/`, `nodes/`, `ui/` over 600 lines."""

from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx
import pytest

from tests.conftest import REPO

#: source folder -> the package it installs as (pyproject's package-dir)
PACKAGES = {"nodeibl": "nodeibl", "nodes": "nodeibl.nodes", "ui": "nodeibl.ui"}
MAX_LINES = 600


def source_modules() -> dict[str, Path]:
    """Dotted module name -> file, for every module of the three source folders."""
    out: dict[str, Path] = {}
    for folder, package in PACKAGES.items():
        for path in sorted((REPO / folder).rglob("*.py")):
            parts = list(path.relative_to(REPO / folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join([package, *parts])] = path
    return out


def import_graph(modules: dict[str, Path]) -> nx.DiGraph:
    """module -> module it imports, from every `import` / `from ... import` anywhere in its AST
    (function bodies too); `from pkg import name` counts as importing `pkg.name` when that is a module."""
    g = nx.DiGraph()
    g.add_nodes_from(modules)
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")
                    base = base[: len(base) - (node.level - 1)]
                    mod = ".".join(base + ([node.module] if node.module else []))
                else:
                    mod = node.module or ""
                targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in modules else mod for a in node.names]
            for t in targets:
                if t in modules and t != name:
                    g.add_edge(name, t)
    return g


def test_the_import_graph_is_read_from_the_real_tree():
    g = import_graph(source_modules())
    assert g.has_edge("nodeibl.cli", "nodeibl.graph")  # a top-level import
    assert g.has_edge("nodeibl.cli", "nodeibl.batch")  # a function-level one
    assert g.has_edge("nodeibl.nodes.io", "nodeibl.registry")  # nodes/ installs as nodeibl.nodes
    assert g.has_edge("nodeibl.graph", "nodeibl.io.jsonio")  # a relative one into a subpackage


def _circles() -> list[list[str]]:
    g = import_graph(source_modules())
    return sorted(sorted(c) for c in nx.strongly_connected_components(g) if len(c) > 1)


def test_no_import_circles():
    assert _circles() == [], f"import circles: {_circles()}"


def test_the_circle_check_can_fail(tmp_path):
    pkg = tmp_path / "nodeibl"
    pkg.mkdir()
    (pkg / "a.py").write_text("def f():\n    from . import b\n")
    (pkg / "b.py").write_text("from nodeibl.a import f\n")
    g = import_graph({"nodeibl.a": pkg / "a.py", "nodeibl.b": pkg / "b.py"})
    assert [sorted(c) for c in nx.strongly_connected_components(g) if len(c) > 1] == [["nodeibl.a", "nodeibl.b"]]


def _sizes() -> list:
    params = []
    for folder in PACKAGES:
        for path in sorted((REPO / folder).rglob("*.py")):
            rel = path.relative_to(REPO).as_posix()
            params.append(pytest.param(rel, id=rel))
    return params


@pytest.mark.parametrize("rel", _sizes())
def test_module_size(rel):
    lines = len((REPO / rel).read_text(encoding="utf-8").splitlines())
    assert lines <= MAX_LINES, f"{rel} has {lines} lines (at most {MAX_LINES}): split it by concern"

"""Layout rules of the source tree (issue 11): small modules, no import circles.

Imports are read from the source (every `import`, also those inside functions: a lazy import is
still a circle), not executed. Type-only references are written without importing.
"""

from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx

REPO = Path(__file__).resolve().parent.parent
PACKAGES = {"nodeibl": "nodeibl", "nodeibl.algo": "nodeibl/algo", "nodeibl.io": "nodeibl/io",
            "nodeibl.nodes": "nodes", "nodeibl.ui": "ui"}
MAX_LINES = 600
# still over the limit, split by their own issues' branches: render_gl (issue 13), batch (engine part)
LONG_FOR_NOW = {"nodeibl/algo/render_gl.py", "nodeibl/batch.py"}
# the engine part of issue 11 removes this one (batch imports cli's helpers)
CIRCLES_FOR_NOW = {frozenset({"nodeibl.batch", "nodeibl.cli"})}


def _modules() -> dict[str, Path]:
    mods = {}
    for pkg, folder in PACKAGES.items():
        for f in sorted((REPO / folder).glob("*.py")):
            mods[pkg if f.stem == "__init__" else f"{pkg}.{f.stem}"] = f
    return mods


def import_graph() -> nx.DiGraph:
    """Module -> module it imports, for the package's own modules."""
    mods = _modules()
    g = nx.DiGraph()
    g.add_nodes_from(mods)
    for name, f in mods.items():
        pkg = name if f.stem == "__init__" else name.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parts = pkg.split(".")[: len(pkg.split(".")) - (node.level - 1)]
                    base = ".".join(parts + ([node.module] if node.module else []))
                targets = [base] + [f"{base}.{a.name}" for a in node.names]
            else:
                continue
            g.add_edges_from((name, t) for t in targets if t in mods and t != name)
    return g


def test_the_import_graph_sees_known_edges() -> None:
    g = import_graph()  # the reader itself: relative, absolute and in-function imports are found
    assert g.has_edge("nodeibl.algo.cubemap", "nodeibl.algo.cube_sample")  # from .cube_sample import
    assert g.has_edge("nodeibl.algo.cubemap", "nodeibl.algo.pyramid")  # inside latlong_to_cube
    assert g.has_edge("nodeibl.ui.scene", "nodeibl.ui.items")


def test_no_import_circles() -> None:
    circles = [c for c in nx.simple_cycles(import_graph()) if frozenset(c) not in CIRCLES_FOR_NOW]
    assert not circles, "import circles: " + "; ".join(" -> ".join(c) for c in circles)


def test_no_module_over_600_lines() -> None:
    long = {str(f.relative_to(REPO)): n for f in _modules().values()
            if (n := len(f.read_text(encoding="utf-8").splitlines())) > MAX_LINES}
    assert set(long) <= LONG_FOR_NOW, f"modules over {MAX_LINES} lines: {long}"

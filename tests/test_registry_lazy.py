"""The built-in catalogue imports a node family only when a graph names one of its types."""

from __future__ import annotations

import json
import subprocess
import sys

from nodeibl import registry
from nodeibl.registry import Registry


def test_index_names_every_builtin_and_its_module():
    index = registry.builtin_index()
    cat = registry.catalogue()
    assert set(index) == set(cat)
    for name, cls in cat.items():
        assert cls.__module__ == f"nodeibl.nodes.{index[name]}", name


def test_a_graph_imports_only_the_families_it_uses(tmp_path):
    code = (
        "import json, sys\n"
        "from nodeibl.graph import Graph\n"
        "g = Graph.from_json({'format': 'nodeibl-graph', 'version': 1, 'nodes': ["
        "{'id': 'a', 'type': 'SpecularConvolve', 'params': {}}], 'edges': []})\n"
        "print(json.dumps(sorted(m for m in sys.modules if m.startswith('nodeibl.nodes.'))))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=tmp_path)
    assert json.loads(out.stdout) == ["nodeibl.nodes.convolve"]


def test_a_type_the_index_misses_is_found_by_loading_everything():
    calls: list[str] = []
    loaded: list[bool] = []
    reg = Registry(loader=lambda: loaded.append(True), finder=calls.append)
    assert reg.get("Nope") is None
    assert calls == ["Nope"] and loaded == [True]
    assert reg.get("Again") is None and loaded == [True]  # the full load runs once


def test_code_fingerprint_does_not_import_the_families():
    code = ("import sys\nfrom nodeibl.cache import code_fingerprint\ncode_fingerprint()\n"
            "print(sum(m.startswith('nodeibl.nodes.') for m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "0"

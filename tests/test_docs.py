"""The generated docs stay current: docs/nodes.md is what `nodeibl nodes --markdown` prints."""

from __future__ import annotations

import subprocess
import sys

from tests.conftest import REPO


def test_node_reference_is_current():
    # a fresh process: the test suite registers test-only node types in this one
    out = subprocess.run([sys.executable, "-m", "nodeibl", "nodes", "--markdown"], capture_output=True,
                         text=True, timeout=120, check=True).stdout
    current = (REPO / "docs" / "nodes.md").read_text(encoding="utf-8")
    assert out == current, "docs/nodes.md is stale: run `nodeibl nodes --markdown > docs/nodes.md`"


def test_readme_quick_start_has_exactly_the_two_commands():
    text = (REPO / "README.md").read_text(encoding="utf-8")
    block = text.split("## Quick start", 1)[1].split("```sh", 1)[1].split("```", 1)[0]
    commands = [line for line in block.strip().splitlines() if line.strip()]
    assert commands == ['pip install -e ".[dev]" && nodeibl run graphs/teapot.json -o render.png', "python -m pytest"]
    assert (REPO / "graphs" / "teapot.json").exists()

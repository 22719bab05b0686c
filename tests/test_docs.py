"""The generated docs stay current: docs/nodes.md is what `nodeibl nodes --markdown` prints."""

from __future__ import annotations

from nodeibl.cli import catalogue_markdown
from nodeibl.registry import BUILTINS
from tests.conftest import REPO


def test_node_reference_is_current():
    # in this process: test node types live in fixture registries, never in BUILTINS
    out = catalogue_markdown(BUILTINS.catalogue())
    current = (REPO / "docs" / "nodes.md").read_text(encoding="utf-8")
    assert out == current, "docs/nodes.md is stale: run `nodeibl nodes --markdown > docs/nodes.md`"


def test_readme_quick_start_has_exactly_the_two_commands():
    text = (REPO / "README.md").read_text(encoding="utf-8")
    block = text.split("## Quick start", 1)[1].split("```sh", 1)[1].split("```", 1)[0]
    commands = [line for line in block.strip().splitlines() if line.strip()]
    assert commands == ['pip install -e ".[dev]" && nodeibl run graphs/teapot.json -o render.png', "python -m pytest"]
    assert (REPO / "graphs" / "teapot.json").exists()

"""Issue 12: property tests -- no generated graph file or command line makes nodeibl raise anything
but its own errors (the loader) or return anything but an exit code (the CLI)."""

from __future__ import annotations

import json
import os
import shutil

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from nodeibl.cli import main
from nodeibl.errors import GraphError
from nodeibl.graph import Graph
from tests.conftest import PROBES

SETTINGS = settings(max_examples=int(os.environ.get("NODEIBL_PROPERTY_EXAMPLES", "100")), deadline=None,
                    suppress_health_check=list(HealthCheck))

numbers = st.one_of(st.integers(min_value=-(10**320), max_value=10**320), st.floats(allow_nan=True),
                    st.sampled_from([0, 1, -1, 2**53, 2**63, 1e400, 0.5]))
scalars = st.one_of(st.none(), st.booleans(), numbers, st.text(max_size=12))
json_values = st.recursive(scalars, lambda kids: st.one_of(st.lists(kids, max_size=4),
                                                           st.dictionaries(st.text(max_size=6), kids, max_size=4)),
                           max_leaves=20)
TYPES = ["HDRLoad", "Save", "Constant", "Exposure", "CrossToCube", "MedianCut", "Nope", "", 3]
PARAMS = ["path", "width", "height", "color", "intensity", "exposure", "size", "count", "layout", "x"]
node = st.fixed_dictionaries(
    {"id": st.one_of(st.sampled_from(["a", "b", "c", "a\n", "1", "a.b", ""]), json_values),
     "type": st.sampled_from(TYPES)},
    optional={"params": st.one_of(st.dictionaries(st.sampled_from(PARAMS), json_values, max_size=3), json_values),
              "version": st.one_of(st.integers(-2, 3), st.booleans(), json_values),
              "mute": st.one_of(st.booleans(), json_values), "ui": json_values})
edge = st.fixed_dictionaries({"from": st.one_of(st.sampled_from(["a.image", "b.image", "a", "a.cube"]), json_values),
                              "to": st.one_of(st.sampled_from(["b.image", "c.image", "c.cube", "b"]), json_values)})
graph_doc = st.fixed_dictionaries(
    {"format": st.sampled_from(["nodeibl-graph", "nodeibl-graph", "other"]),
     "version": st.one_of(st.just(1), json_values)},
    optional={"nodes": st.one_of(st.lists(node, max_size=4), json_values),
              "edges": st.one_of(st.lists(edge, max_size=3), json_values),
              "output": st.one_of(st.sampled_from(["a", "b.image", "c"]), json_values)})


def _encode(doc) -> bytes:
    """JSON text, allowing the NaN/Infinity/huge numbers strict parsers refuse (the loader must too)."""
    try:
        return json.dumps(doc).encode()
    except (ValueError, OverflowError):
        return b"{}"


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("prop")
    shutil.copy(PROBES / "grace.hdr", d / "p.hdr")
    return d


@SETTINGS
@given(doc=graph_doc, mangle=st.sampled_from(["none", "truncate", "utf16", "bytes", "deep"]),
       junk=st.binary(max_size=40))
def test_graph_loader_raises_only_graph_errors(folder, doc, mangle, junk):
    data = _encode(doc)
    if mangle == "truncate":
        data = data[: len(data) // 2]
    elif mangle == "utf16":
        data = data.decode().encode("utf-16")
    elif mangle == "bytes":
        data = junk + data
    elif mangle == "deep":
        data = b"[" * 3000 + data + b"]" * 3000
    p = folder / "g.json"
    p.write_bytes(data)
    try:
        g = Graph.load(p)
    except GraphError as exc:
        assert str(exc) and "Traceback" not in str(exc)
        return
    g.dumps()  # a loaded graph always writes back as strict JSON
    json.loads(g.dumps(), parse_constant=lambda c: pytest.fail(f"non-strict {c}"))


GOOD = {"format": "nodeibl-graph", "version": 1,
        "nodes": [{"id": "load", "type": "HDRLoad", "params": {"path": "p.hdr"}},
                  {"id": "c", "type": "Constant", "params": {"width": 4, "height": 2}},
                  {"id": "e", "type": "Exposure", "params": {}}],
        "edges": [{"from": "c.image", "to": "e.image"}], "output": "e"}
tokens = st.one_of(
    st.sampled_from(["g.json", "missing.json", "p.hdr", "--node", "c", "e.image", "load.image", "-o", "o.png",
                     "o.exr", "o.json", ".", "--set", "c.width=3", "c.width=1e400", "c.width=nan", "c.color=1,2",
                     "e.exposure=inf", "load.path=p.hdr", "load.path=/dev/zero", "--exposure", "2000", "nan",
                     "--memory-limit", "-1", "inf", "0.0001", "--cache-memory", "--cache-dir", "cache",
                     "--report", "r.json", "--timings", "--debug", "--json", "--markdown", "--allow-write",
                     "--over", "c.width=1,2", "--dry-run", "--workers", "0", "--retries", "-3", "--job-timeout",
                     "=", "", "-", "--", "\udcff", "a\x00b"]),
    st.text(max_size=8))
commands = st.sampled_from(["run", "validate", "nodes", "info", "batch", "bogus", "--help", "--debug"])


@SETTINGS
@given(command=commands, rest=st.lists(tokens, max_size=7))
def test_cli_returns_an_exit_code_for_any_arguments(folder, monkeypatch, capsys, command, rest):
    monkeypatch.chdir(folder)
    (folder / "g.json").write_text(json.dumps(GOOD))
    argv = [command, *rest]
    if command == "batch":
        argv.append("--dry-run")  # planning only: no cluster is started
    if "--debug" in argv:
        argv.remove("--debug")  # --debug re-raises on purpose
    try:
        rc = main(argv)
    except SystemExit as exc:  # only --help may exit through argparse
        rc = exc.code
    out = capsys.readouterr()
    assert rc in (0, 1, 2), (argv, rc)
    assert "Traceback" not in out.err, (argv, out.err)
    if rc == 1:
        assert out.err.strip() or out.out.strip(), argv  # an error always says what
    for name in os.listdir(folder):
        assert not name.startswith(".g.") and not name.startswith(".o."), name  # no temp files left

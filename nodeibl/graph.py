"""The graph model and its JSON file format (`nodeibl-graph`, version 1).

A graph is nodes (id, type, explicitly set params, ui state) and edges between typed ports.
Loading validates everything and reports *every* problem with the node, param or edge it concerns.
Keys this version does not know are kept and written back, so re-saving never loses data.
The editor edits the graph only through the methods here, which keep it valid.
"""

from __future__ import annotations

import copy
import json
import os
import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import networkx as nx

from .datatypes import compatible
from .errors import GraphError, Problem, UsageError
from .io.jsonio import parse_json_text
from .io.paths import _show, input_file_problem
from .registry import BUILTINS, NodeType, Registry, coerce_param, coerce_params

FORMAT = "nodeibl-graph"
VERSION = 1
_ID = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-]*\Z")  # \Z: "$" would accept a trailing "\n"
_NODE_KEYS = {"id", "type", "params", "ui", "version", "mute"}
_EDGE_KEYS = {"from", "to"}
_GRAPH_KEYS = {"format", "version", "nodes", "edges", "output"}

#: graph-format migrations: MIGRATIONS[v] turns a version-v document into a version-(v+1) one.
MIGRATIONS: dict[int, Callable[[dict], dict]] = {}


@dataclass
class Node:
    """One node instance. `params` holds only what the file/user set; defaults fill the rest."""

    id: str
    type: str
    params: dict[str, Any] = field(default_factory=dict)
    ui: dict[str, Any] = field(default_factory=dict)
    mute: bool = False
    extra: dict[str, Any] = field(default_factory=dict)
    #: the catalogue `type` is looked up in: its graph's (set by Graph); None means the built-ins
    registry: Registry | None = field(default=None, repr=False, compare=False)

    @property
    def cls(self) -> type[NodeType]:
        cls = (self.registry or BUILTINS).get(self.type)
        if cls is None:
            raise GraphError(Problem(f"node '{self.id}'", f"unknown node type '{self.type}'"))
        return cls

    def __deepcopy__(self, memo: dict) -> Node:
        """A copy of the node's data; the registry is shared, not copied (it is a catalogue, not state)."""
        return Node(self.id, self.type, copy.deepcopy(self.params, memo), copy.deepcopy(self.ui, memo),
                    self.mute, copy.deepcopy(self.extra, memo), self.registry)

    def effective_params(self) -> dict[str, Any]:
        values = self.cls.defaults()
        values.update(self.params)
        return values


@dataclass(frozen=True)
class Edge:
    """A connection `src.src_port -> dst.dst_port`."""

    src: str
    src_port: str
    dst: str
    dst_port: str
    extra: tuple = ()  # unknown keys, as sorted (key, json-text) pairs so the edge stays hashable

    def __str__(self) -> str:
        return f"{self.src}.{self.src_port} -> {self.dst}.{self.dst_port}"

    def to_json(self) -> dict:
        d: dict[str, Any] = {"from": f"{self.src}.{self.src_port}", "to": f"{self.dst}.{self.dst_port}"}
        d.update({k: json.loads(v) for k, v in self.extra})
        return d


def _split_ref(ref: Any) -> tuple[str, str] | None:
    if not isinstance(ref, str) or ref.count(".") < 1:
        return None
    node, port = ref.rsplit(".", 1)
    return (node, port) if node and port else None


class Graph:
    """A node graph. `base_dir` is where relative paths in params resolve (the file's folder);
    `registry` is the node catalogue its types come from (default: the built-ins)."""

    def __init__(self, base_dir: str | Path = ".", registry: Registry | None = None) -> None:
        self.registry = registry if registry is not None else BUILTINS
        self.nodes: dict[str, Node] = {}
        self.edges: list[Edge] = []
        self.output: str | None = None
        self.base_dir = Path(base_dir).resolve()
        self.path: Path | None = None
        self.extra: dict[str, Any] = {}

    # ------------------------------------------------------------------------------ queries
    def node(self, node_id: str) -> Node:
        try:
            return self.nodes[node_id]
        except KeyError:
            raise GraphError(Problem(f"node '{node_id}'", "no such node")) from None

    def edges_into(self, node_id: str, port: str | None = None) -> list[Edge]:
        return [e for e in self.edges if e.dst == node_id and (port is None or e.dst_port == port)]

    def digraph(self, ids: Iterable[str] | None = None) -> nx.DiGraph:
        """The dependency graph (node ids; an edge per connected pair) of all nodes or of `ids` only:
        the one place it is built (scheduling, cycle checks, the editor's auto-layout)."""
        g = nx.DiGraph()
        if ids is None:
            g.add_nodes_from(self.nodes)
            g.add_edges_from((e.src, e.dst) for e in self.edges)
        else:
            order = [i for i in ids if i in self.nodes]  # in the caller's order (layouts depend on it)
            chosen = set(order)
            g.add_nodes_from(order)
            g.add_edges_from((e.src, e.dst) for e in self.edges if e.src in chosen and e.dst in chosen)
        return g

    def resolve_target(self, node_arg: str | None = None, option: str = "--node") -> tuple[str, str | None]:
        """The node and port to evaluate: `node_arg` ("ID" or "ID.PORT") or else the graph's output.

        Parameters
        ----------
        node_arg : str or None
            What the user asked for (`--node`); None means the graph's `output`.
        option : str
            The option named in problems.

        Returns
        -------
        (node id, port name or None)
            None: the node's first declared output. Raises GraphError naming `option` or "output".
        """
        if node_arg:
            if node_arg in self.nodes:
                nid, port = node_arg, None
            elif "." in node_arg:
                nid, port = node_arg.rsplit(".", 1)
            else:
                raise GraphError(Problem(option, f"no node '{node_arg}'"))
        else:
            ref = self.output_ref()
            if ref is None:
                raise GraphError(Problem("output", f"the graph names no output; pass {option} ID[.PORT]"))
            nid, port = ref
        where = option if node_arg else "output"
        if nid not in self.nodes:
            raise GraphError(Problem(where, f"no node '{nid}'"))
        cls = self.nodes[nid].cls
        if port is not None and cls.output(port) is None:
            outs = ", ".join(p.name for p in cls.outputs)
            raise GraphError(Problem(where, f"node '{nid}' ({cls.type_name}) has no output '{port}' (has: {outs})"))
        return nid, port

    def apply_overrides(self, sets: list[str], option: str = "--set") -> None:
        """Apply `ID.PARAM=VALUE` overrides (command-line text, parsed by each param's own spec).

        A malformed item is a UsageError; unknown nodes/params and bad values are collected and raised
        as one GraphError. A relative path typed in a shell means the current folder if it exists
        there, else the graph's folder.
        """
        problems = []
        for item in sets:
            if "=" not in item or "." not in item.split("=", 1)[0]:
                raise UsageError(f"{option} expects ID.PARAM=VALUE, got {item!r}")
            lhs, text = item.split("=", 1)
            nid, pname = lhs.rsplit(".", 1)
            if nid not in self.nodes:
                problems.append(Problem(f"{option} {lhs}", f"no node '{nid}'"))
                continue
            node = self.nodes[nid]
            value, problem = coerce_param(node.cls, pname, text, f"{option} {lhs}", parse=True)
            if problem is not None:
                problems.append(problem)
                continue
            if node.cls.param(pname).kind == "path" and value and not Path(value).expanduser().is_absolute():
                here = Path(value).expanduser().resolve()
                value = str(here) if here.exists() else value
            node.params[pname] = value
        if problems:
            raise GraphError(problems)

    def output_ref(self) -> tuple[str, str | None] | None:
        """The graph's output as (node id, port or None)."""
        if not self.output:
            return None
        if self.output in self.nodes:
            return self.output, None
        ref = _split_ref(self.output)
        return ref if ref else (self.output, None)

    def unique_id(self, prefix: str) -> str:
        base = re.sub(r"[^A-Za-z0-9_\-]", "_", prefix) or "node"
        if not _ID.match(base):
            base = "n_" + base
        if base not in self.nodes:
            return base
        i = 1
        while f"{base}{i}" in self.nodes:
            i += 1
        return f"{base}{i}"

    # ------------------------------------------------------------------------------ editing
    def add_node(self, type_name: str, node_id: str | None = None, params: dict[str, Any] | None = None,
                 ui: dict[str, Any] | None = None) -> Node:
        cls = self.registry.get(type_name)
        if cls is None:
            raise GraphError(Problem(f"node '{node_id or type_name}'", f"unknown node type '{type_name}'"))
        node_id = node_id or self.unique_id(type_name.lower())
        if not _ID.fullmatch(node_id):
            raise GraphError(Problem(f"node '{node_id}'", "id must be letters, digits, '_' or '-' "
                                                          "and start with a letter or '_'"))
        if node_id in self.nodes:
            raise GraphError(Problem(f"node '{node_id}'", "id already used"))
        node = Node(node_id, type_name, {}, dict(ui or {}), registry=self.registry)
        values, problems = coerce_params(cls, params or {}, f"node '{node_id}' ({type_name})")
        if problems:
            raise GraphError(problems[0])
        node.params.update(values)
        self.nodes[node_id] = node
        return node

    def remove_node(self, node_id: str) -> list[Edge]:
        """Remove a node and its edges; returns the removed edges (for undo)."""
        self.node(node_id)
        removed = [e for e in self.edges if node_id in (e.src, e.dst)]
        self.edges = [e for e in self.edges if node_id not in (e.src, e.dst)]
        del self.nodes[node_id]
        if self.output and (self.output == node_id or self.output.startswith(node_id + ".")):
            self.output = None
        return removed

    def set_param(self, node_id: str, name: str, value: Any) -> Any:
        """Set one param (validated); returns the previous explicit value (None if it was default)."""
        node = self.node(node_id)
        old = node.params.get(name)
        node.params[name] = self._coerce(node, name, value)
        return old

    def reset_param(self, node_id: str, name: str) -> None:
        self.node(node_id).params.pop(name, None)

    def _edge_problem(self, src: str, src_port: str, dst: str, dst_port: str) -> str | None:
        """The one edge check shared by `can_connect` and the loader: both ends exist, both ports
        exist, their types are compatible. None if so, else why not."""
        for nid in (src, dst):
            if nid not in self.nodes:
                return f"no node '{nid}'"
        out = self.nodes[src].cls.output(src_port)
        inp = self.nodes[dst].cls.input(dst_port)
        if out is None:
            return f"node '{src}' ({self.nodes[src].type}) has no output '{src_port}'"
        if inp is None:
            return f"node '{dst}' ({self.nodes[dst].type}) has no input '{dst_port}'"
        if not compatible(out.type, inp.type):
            return f"cannot connect {out.type} output '{src}.{src_port}' to {inp.type} input '{dst}.{dst_port}'"
        return None

    def can_connect(self, src: str, src_port: str, dst: str, dst_port: str) -> str | None:
        """Why this edge is refused, or None if it is fine (replacing a single input is fine)."""
        why = self._edge_problem(src, src_port, dst, dst_port)
        if why is not None:
            return why
        if src == dst or nx.has_path(self.digraph(), dst, src):
            return f"connecting {src}.{src_port} -> {dst}.{dst_port} would make a cycle"
        if any(e.src == src and e.src_port == src_port and e.dst == dst and e.dst_port == dst_port
               for e in self.edges):
            return "these ports are already connected"
        return None

    def connect(self, src: str, src_port: str, dst: str, dst_port: str) -> tuple[Edge, list[Edge]]:
        """Connect two ports; a single (non-multi) input's old edge is replaced.

        Returns (new edge, replaced edges)."""
        why = self.can_connect(src, src_port, dst, dst_port)
        if why:
            raise GraphError(Problem(f"edge {src}.{src_port} -> {dst}.{dst_port}", why))
        replaced: list[Edge] = []
        inp = self.nodes[dst].cls.input(dst_port)
        if inp is not None and not inp.multi:
            replaced = self.edges_into(dst, dst_port)
            self.edges = [e for e in self.edges if e not in replaced]
        edge = Edge(src, src_port, dst, dst_port)
        self.edges.append(edge)
        return edge, replaced

    def disconnect(self, edge: Edge) -> None:
        self.edges.remove(edge)

    def _coerce(self, node: Node, name: str, value: Any) -> Any:
        value, problem = coerce_param(node.cls, name, value, f"node '{node.id}' ({node.type}) param '{name}'")
        if problem is not None:
            raise GraphError(problem)
        return value

    # ------------------------------------------------------------------------------ validation
    def problems(self, require_inputs: bool = False) -> list[Problem]:
        """Every problem in the graph (load-time checks; `require_inputs` adds unconnected inputs)."""
        out: list[Problem] = []
        for node in self.nodes.values():
            cls = self.registry.get(node.type)
            if cls is None:
                continue  # reported at load; an in-memory graph cannot hold unknown types
            connected = {e.dst_port for e in self.edges_into(node.id)}
            for msg in cls().check(node.effective_params(), connected):
                out.append(Problem(f"node '{node.id}' ({node.type})", msg))
            if require_inputs and not node.mute:
                for port in cls.inputs:
                    if not port.optional and port.name not in connected:
                        out.append(Problem(f"node '{node.id}' ({node.type}) input '{port.name}'",
                                           "is not connected"))
        try:
            cycle = nx.find_cycle(self.digraph())
        except nx.NetworkXNoCycle:
            cycle = None
        if cycle:
            path = " -> ".join([c[0] for c in cycle] + [cycle[0][0]])
            out.append(Problem("edges", f"the graph has a cycle: {path}"))
        ref = self.output_ref()
        if self.output and ref is not None:
            nid, port = ref
            if nid not in self.nodes:
                out.append(Problem("output", f"no node '{nid}'"))
            elif port is not None and self.nodes[nid].cls.output(port) is None:
                out.append(Problem("output", f"node '{nid}' has no output '{port}'"))
        return out

    # ------------------------------------------------------------------------------ JSON
    def to_json(self) -> dict:
        nodes = []
        for n in self.nodes.values():
            d: dict[str, Any] = {"id": n.id, "type": n.type}
            cls = self.registry.get(n.type)
            if cls is not None and cls.version != 1:
                d["version"] = cls.version
            d["params"] = copy.deepcopy(n.params)
            if n.mute:
                d["mute"] = True
            if n.ui:
                d["ui"] = copy.deepcopy(n.ui)
            d.update(copy.deepcopy(n.extra))
            nodes.append(d)
        doc: dict[str, Any] = {"format": FORMAT, "version": VERSION, "nodes": nodes,
                               "edges": [e.to_json() for e in self.edges]}
        if self.output:
            doc["output"] = self.output
        doc.update(copy.deepcopy(self.extra))
        return doc

    def dumps(self) -> str:
        return json.dumps(self.to_json(), indent=2, allow_nan=False) + "\n"

    def save(self, path: str | Path) -> None:
        """Write atomically; relative path params are rebased when the graph moves to a new folder."""
        from .io.atomic import atomic_write_text

        path = Path(path).resolve()
        new_base = path.parent
        if new_base != self.base_dir:
            self._rebase_paths(new_base)
        atomic_write_text(path, self.dumps())
        self.path = path
        self.base_dir = new_base

    def _rebase_paths(self, new_base: Path) -> None:
        for node in self.nodes.values():
            for spec in node.cls.params:
                value = node.params.get(spec.name)
                if spec.kind != "path" or not value or Path(value).expanduser().is_absolute():
                    continue
                target = (self.base_dir / value).resolve()
                try:
                    node.params[spec.name] = Path(os.path.relpath(target, new_base)).as_posix()
                except ValueError:  # different drive on Windows
                    node.params[spec.name] = str(target)

    @classmethod
    def from_json(cls, doc: Any, base_dir: str | Path = ".", source: str = "",
                  registry: Registry | None = None) -> Graph:
        """Build and validate a graph from a parsed `nodeibl-graph` document.

        Parameters
        ----------
        doc : Any
            The parsed JSON (anything: a non-object is reported, not trusted). Older format versions
            are migrated first (`MIGRATIONS`); unknown keys are kept for re-saving.
        base_dir : str or Path
            The folder relative path params resolve against (the graph file's folder).
        source : str
            A name for messages (the file), prefixed to every problem.
        registry : Registry, optional
            The node catalogue types are looked up in (default: `registry.BUILTINS`).

        Returns
        -------
        Graph
            A valid graph. Raises GraphError listing *every* problem found (nodes, params, edges,
            cycles, output), each naming what it concerns.
        """
        problems: list[Problem] = []
        if not isinstance(doc, dict):
            raise GraphError(Problem("", "a graph file must hold a JSON object"), source)
        if doc.get("format") != FORMAT:
            raise GraphError(Problem("format", f"expected \"{FORMAT}\", got {doc.get('format')!r}"), source)
        version = doc.get("version")
        if not isinstance(version, int) or isinstance(version, bool):
            raise GraphError(Problem("version", f"expected an integer, got {version!r}"), source)
        if version > VERSION:
            raise GraphError(Problem("version", f"the file is format version {version}; this nodeibl reads "
                                                f"up to version {VERSION} — upgrade nodeibl"), source)
        doc = copy.deepcopy(doc)
        while version < VERSION:
            step = MIGRATIONS.get(version)
            if step is None:
                raise GraphError(Problem("version", f"format version {version} is not supported"), source)
            doc = step(doc)
            version += 1
        g = cls(base_dir, registry)
        g.extra = {k: v for k, v in doc.items() if k not in _GRAPH_KEYS}
        nodes = doc.get("nodes", [])
        if not isinstance(nodes, list):
            raise GraphError(Problem("nodes", "must be a list"), source)
        broken: set[str] = set()
        for i, nd in enumerate(nodes):
            found = g._load_node(i, nd)
            if found and isinstance(nd, dict) and isinstance(nd.get("id"), str) and nd["id"] not in g.nodes:
                broken.add(nd["id"])
            problems.extend(found)
        edges = doc.get("edges", [])
        if not isinstance(edges, list):
            problems.append(Problem("edges", "must be a list"))
            edges = []
        for i, ed in enumerate(edges):
            ends = [_split_ref(ed.get(k)) for k in ("from", "to")] if isinstance(ed, dict) else []
            if any(r is not None and r[0] in broken for r in ends):
                continue  # its node already has a problem; a second message would be noise
            problems.extend(g._load_edge(i, ed))
        out = doc.get("output")
        if out is not None and not isinstance(out, str):
            problems.append(Problem("output", f"expected a node id, got {out!r}"))
        else:
            g.output = out
        if not problems:
            problems.extend(g.problems())
        if problems:
            raise GraphError(problems, source)
        return g

    def _load_node(self, i: int, nd: Any) -> list[Problem]:
        where = f"nodes[{i}]"
        if not isinstance(nd, dict):
            return [Problem(where, "must be an object")]
        nid, tname = nd.get("id"), nd.get("type")
        if not isinstance(nid, str) or not _ID.fullmatch(nid):
            return [Problem(where, f"invalid node id {nid!r} (letters, digits, '_', '-'; no '.')")]
        where = f"node '{nid}'"
        if nid in self.nodes:
            return [Problem(where, "id used twice")]
        cls = self.registry.get(tname) if isinstance(tname, str) else None
        if cls is None:
            known = ", ".join(self.registry.catalogue())
            return [Problem(where, f"unknown node type {tname!r} (known: {known})")]
        where = f"node '{nid}' ({tname})"
        saved_version = nd.get("version", 1)
        if not isinstance(saved_version, int) or isinstance(saved_version, bool) or saved_version < 1:
            return [Problem(where, f"invalid version {saved_version!r}")]
        if saved_version > cls.version:
            return [Problem(where, f"saved by implementation version {saved_version}, this nodeibl has "
                                   f"{cls.version} — upgrade nodeibl")]
        params = nd.get("params", {})
        if not isinstance(params, dict):
            return [Problem(where, "params must be an object")]
        if saved_version < cls.version:
            params = cls.migrate(dict(params), saved_version)
        problems = []
        node = Node(nid, tname, {}, {}, extra={k: v for k, v in nd.items() if k not in _NODE_KEYS},
                    registry=self.registry)
        ui = nd.get("ui", {})
        node.ui = ui if isinstance(ui, dict) else {}
        mute = nd.get("mute", False)
        if not isinstance(mute, bool):
            problems.append(Problem(where, f"mute must be true or false, got {mute!r}"))
        node.mute = mute is True
        values, bad = coerce_params(cls, params, where)
        node.params.update(values)
        problems.extend(bad)
        self.nodes[nid] = node
        return problems

    def _load_edge(self, i: int, ed: Any) -> list[Problem]:
        if not isinstance(ed, dict):
            return [Problem(f"edges[{i}]", "must be an object with 'from' and 'to'")]
        src, dst = _split_ref(ed.get("from")), _split_ref(ed.get("to"))
        label = f"edge {ed.get('from')!r} -> {ed.get('to')!r}"
        if src is None or dst is None:
            return [Problem(label, "'from' and 'to' must be 'node.port'")]
        (s, sp), (d, dp) = src, dst
        why = self._edge_problem(s, sp, d, dp)
        if why is not None:
            return [Problem(label, ("dangling: " if why.startswith("no node") else "") + why)]
        if not self.nodes[d].cls.input(dp).multi and self.edges_into(d, dp):
            return [Problem(label, f"input '{d}.{dp}' takes one edge and already has one")]
        extra = tuple(sorted((k, json.dumps(v)) for k, v in ed.items() if k not in _EDGE_KEYS))
        self.edges.append(Edge(s, sp, d, dp, extra))
        return []

    @classmethod
    def load(cls, path: str | Path, registry: Registry | None = None) -> Graph:
        """Read and validate a graph file.

        Parameters
        ----------
        path : str or Path
            A `nodeibl-graph` JSON file (strict UTF-8 JSON; never executed).
        registry : Registry, optional
            The node catalogue (default: `registry.BUILTINS`).

        Returns
        -------
        Graph
            The validated graph, `path` and `base_dir` set. Every failure (missing, unreadable, not
            JSON, invalid graph) is a GraphError naming the file.
        """
        path = Path(path)
        where = _show(path)
        why = input_file_problem(path)
        if why is not None:
            raise GraphError(Problem(where, why))
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise GraphError(Problem(where, f"cannot read: {exc.strerror or exc}")) from None
        doc = parse_json_text(data, where)
        g = cls.from_json(doc, path.resolve().parent, source=where, registry=registry)
        g.path = path.resolve()
        return g

    def copy(self) -> Graph:
        g = Graph(self.base_dir, self.registry)
        g.nodes = {k: copy.deepcopy(v) for k, v in self.nodes.items()}
        g.edges = list(self.edges)
        g.output, g.path, g.extra = self.output, self.path, copy.deepcopy(self.extra)
        return g

    def subgraph_json(self, node_ids: Iterable[str]) -> dict:
        """The selected nodes and the edges among them, as a graph document (copy/paste)."""
        ids = set(node_ids)
        doc = self.to_json()
        doc["nodes"] = [n for n in doc["nodes"] if n["id"] in ids]
        doc["edges"] = [e.to_json() for e in self.edges if e.src in ids and e.dst in ids]
        doc.pop("output", None)
        return doc

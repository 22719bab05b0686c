"""Evaluate a graph: only the ancestors of the requested outputs, in topological order, with
content-hash caching, per-node reports, error attribution and cooperative cancellation.

A node's cache key hashes the code fingerprint (package version + digest of the installed sources),
its type, implementation version, canonical params (paths resolved exactly as the node reads them),
mute flag, its upstream keys in port order and a BLAKE3 digest of every file its path params name.
Evaluation is pull-based: keys are computed for every ancestor, then values are fetched only where
a node must actually run, so a fully cached graph costs one hash per node and one cache lookup.
"""

from __future__ import annotations

import hashlib
import json
import threading
import time
import traceback
from dataclasses import dataclass, field
from typing import Any

import networkx as nx

from .cache import DiskCache, MemoryCache, Outputs, code_fingerprint, file_digest, file_identity
from .context import DEFAULT_MEMORY_LIMIT, CancelToken, ComputeContext, ProgressCallback
from .datatypes import ANY, type_of, value_nbytes
from .errors import Cancelled, GraphError, InputError, NodeiblError, Problem
from .graph import Edge, Graph, Node
from .io.paths import WritePolicy, resolve_param_path
from .registry import NodeType, Registry

COMPUTED, CACHED, ERROR, BLOCKED = "computed", "cached", "error", "blocked"


@dataclass
class NodeReport:
    """What happened to one node in one evaluation."""

    status: str
    seconds: float = 0.0
    bytes: int = 0
    stats: dict[str, Any] = field(default_factory=dict)
    messages: list[str] = field(default_factory=list)
    error: str | None = None
    key: str = ""
    traceback: str | None = None
    #: the exception a failed node raised (for callers that re-raise it, e.g. nodeibl.testing)
    exception: BaseException | None = field(default=None, repr=False, compare=False)

    def to_json(self) -> dict:
        d: dict[str, Any] = {"status": self.status, "seconds": round(self.seconds, 6), "bytes": self.bytes,
                             "stats": self.stats}
        if self.messages:
            d["messages"] = self.messages
        if self.error:
            d["error"] = self.error
        return d


@dataclass
class Evaluation:
    """Result of `Engine.evaluate`: the targets' outputs and a report for every node involved."""

    values: dict[str, Outputs]
    reports: dict[str, NodeReport]
    total_seconds: float
    targets: list[str]
    #: each target's first *declared* output port (what "its output" means everywhere)
    first_ports: dict[str, str] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return all(self.reports[t].status in (COMPUTED, CACHED) for t in self.targets)

    def errors(self) -> list[tuple[str, NodeReport]]:
        return [(nid, r) for nid, r in self.reports.items() if r.status == ERROR]

    def output(self, node_id: str, port: str | None = None) -> Any:
        """One output value of a target (its first output when `port` is None)."""
        report = self.reports.get(node_id)
        if report is None or node_id not in self.values:
            if report is not None and report.error:
                raise NodeiblError(report.error)
            raise NodeiblError(f"node '{node_id}' was not evaluated")
        outs = self.values[node_id]
        if port is None:
            port = self.first_ports.get(node_id) or next(iter(outs), "")
        if port not in outs:
            raise NodeiblError(f"node '{node_id}' has no output '{port}'")
        return outs[port]

    def report_json(self) -> dict:
        return {"nodes": {nid: r.to_json() for nid, r in self.reports.items()},
                "total_seconds": round(self.total_seconds, 6)}


def _os_reason(exc: BaseException) -> str:
    if isinstance(exc, OSError):
        where = f" in {exc.filename}" if exc.filename else ""
        return f"{exc.strerror or exc}{where}"
    return str(exc)


def _canonical(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"))


@dataclass
class Plan:
    """What an evaluation will look at, worked out before anything runs (`Engine.plan`).

    `order` is the targets and their ancestors in topological order; `keys` each one's cache key;
    `incoming` each one's edges in; `classes` each one's node type (looked up once)."""

    targets: list[str]
    order: list[str]
    keys: dict[str, str]
    incoming: dict[str, list[Edge]]
    classes: dict[str, type[NodeType]]


class Engine:
    """Evaluates graphs; owns the caches, so repeated evaluations reuse unchanged sub-graphs."""

    def __init__(self, memory_bytes: int | None = None, cache_dir: str | None = None,
                 memory_limit: int = DEFAULT_MEMORY_LIMIT, write_outputs: bool = True,
                 allow_write: list[str] | None = None, diagnostics: bool = True,
                 registry: Registry | None = None, jobs: int = 1, content_keys: bool = True) -> None:
        """`write_outputs=False` (the editor) makes Save nodes pass through without writing;
        `allow_write` (a list, possibly empty) turns on the write policy: Save may write under the
        graph's folder and these folders only. None (library use) writes anywhere. `diagnostics`
        turns on the nodes' own accuracy stats (`--report`, the editor); off, nodes skip them.
        `registry` is the node catalogue types are looked up in; None: each graph's own.
        `jobs` > 1 runs independent ready nodes concurrently (nodeibl.dispatch: only node types
        with `threadsafe = True` on worker threads, GL and all others on the calling thread, within
        `memory_limit` by their planned peaks); 1 (the default, the editor) runs them in order.
        `content_keys=False` keys the files nodes read by their identity (device, inode, size, times)
        instead of a BLAKE3 digest of their bytes: for a one-shot run that caches nothing and reports
        no keys (`run` without --cache-dir, --cache-memory or --report), where a digest would only
        cost time (0.05 s for an 8K EXR, 0.2 s at 16K) before the first node can start."""
        self.registry = registry
        self.memory = MemoryCache() if memory_bytes is None else MemoryCache(memory_bytes)
        self.diagnostics = diagnostics
        self.disk = DiskCache(cache_dir) if cache_dir else None
        self.run_count = 0  # nodes the current (or last) evaluate() runs
        self.memory_limit = memory_limit
        self.write_outputs = write_outputs
        self.allow_write = allow_write
        self.jobs = max(1, int(jobs))
        self.content_keys = content_keys

    # ---------------------------------------------------------------------------------- keys
    def node_key(self, graph: Graph, node: Node, upstream: dict[str, str],
                 incoming: list | None = None, cls: type[NodeType] | None = None) -> str:
        """The cache key of `node`, given the keys of its upstream nodes (see the module doc)."""
        cls = cls or self._class(graph, node)
        params = node.effective_params()
        files = {}
        for spec in cls.params:
            if spec.kind == "path" and params.get(spec.name):
                try:
                    resolved = resolve_param_path(graph.base_dir, params[spec.name])
                except NodeiblError:
                    files[spec.name] = "invalid"
                    continue
                params[spec.name] = str(resolved)
                if not getattr(spec, "output", False):
                    files[spec.name] = file_digest(resolved) if self.content_keys else file_identity(resolved)
        edges = graph.edges_into(node.id) if incoming is None else incoming
        inputs = []
        for port in cls.inputs:
            refs = [f"{upstream[e.src]}:{e.src_port}" for e in edges if e.dst_port == port.name]
            inputs.append([port.name, refs])
        text = _canonical([code_fingerprint(), cls.type_name, cls.version, params, node.mute, inputs, files])
        return hashlib.sha256(text.encode()).hexdigest()

    def _class(self, graph: Graph, node: Node) -> type[NodeType]:
        if self.registry is None:
            return node.cls
        cls = self.registry.get(node.type)
        if cls is None:
            raise GraphError(Problem(f"node '{node.id}'", f"unknown node type '{node.type}'"))
        return cls

    # ---------------------------------------------------------------------------------- plan
    def plan(self, graph: Graph, targets: str | list[str] | None = None) -> Plan:
        """Work out what evaluating `targets` involves, without running or fetching anything.

        Parameters
        ----------
        graph : Graph
            The graph (not changed).
        targets : str, list of str or None
            Node ids; None means the graph's output node.

        Returns
        -------
        Plan
            The targets, their ancestors in topological order, each node's cache key (hashes and file
            digests only), incoming edges and node type. Raises GraphError for an unknown target,
            a graph without an output (when `targets` is None) or a cycle.
        """
        if targets is None:
            ref = graph.output_ref()
            if ref is None:
                raise GraphError(Problem("output", "the graph names no output node; pass a node id"))
            targets = [ref[0]]
        elif isinstance(targets, str):
            targets = [targets]
        for t in targets:
            graph.node(t)
        dg = graph.digraph()
        incoming: dict[str, list[Edge]] = {nid: [] for nid in graph.nodes}
        for e in graph.edges:
            incoming[e.dst].append(e)
        needed: set[str] = set(targets)
        for t in targets:
            needed |= nx.ancestors(dg, t)
        try:
            order = [n for n in nx.topological_sort(dg) if n in needed]
        except nx.NetworkXUnfeasible:
            raise GraphError(graph.problems() or [Problem("edges", "the graph has a cycle")]) from None
        classes = {nid: self._class(graph, graph.nodes[nid]) for nid in order}
        keys: dict[str, str] = {}
        for nid in order:
            keys[nid] = self.node_key(graph, graph.nodes[nid], keys, incoming[nid], classes[nid])
        return Plan(list(targets), order, keys, {nid: incoming[nid] for nid in order}, classes)

    def pending(self, graph: Graph, targets: list[str]) -> list[str]:
        """The nodes `evaluate(graph, targets)` would run now (not served by a cache), in order; runs
        nothing. Why: the editor's progress bar covers a whole job of several engine calls."""
        targets = [t for t in targets if t in graph.nodes]
        if not targets:
            return []
        try:
            plan = self.plan(graph, targets)
        except NodeiblError:
            return []
        must_run: set[str] = set()
        want = set(plan.targets)
        for nid in reversed(plan.order):
            if nid in want and not self._cached(plan.classes[nid], plan.keys[nid]):
                must_run.add(nid)
                want.update(e.src for e in plan.incoming[nid])
        return [n for n in plan.order if n in must_run]

    def _cached(self, cls: type[NodeType], key: str) -> bool:
        if not cls.cacheable:
            return False
        return key in self.memory or (self.disk is not None and self.disk.has(key))

    # ---------------------------------------------------------------------------------- evaluate
    def evaluate(self, graph: Graph, targets: str | list[str] | None = None,
                 cancel: CancelToken | None = None, progress: ProgressCallback | None = None) -> Evaluation:
        """Evaluate `targets`: plan, serve what the caches hold, run the rest in order.

        Parameters
        ----------
        graph : Graph
            The graph to evaluate (not changed).
        targets : str, list of str or None
            Node ids; None means the graph's output node.
        cancel : CancelToken, optional
            Checked between nodes and at every `ctx.progress`; a cancelled evaluation raises Cancelled.
        progress : callable, optional
            `progress(node_id, fraction, message)` with the fraction of the whole evaluation.

        Returns
        -------
        Evaluation
            The targets' outputs and a NodeReport for every node involved. A failing node does not
            raise: its report holds the error, and its dependents are reported as blocked.
        """
        t0 = time.perf_counter()
        cancel = cancel or CancelToken()
        plan = self.plan(graph, targets)
        targets, order, keys, incoming = plan.targets, plan.order, plan.keys, plan.incoming

        # Pull pass: which nodes must run, which are served by a cache.
        values: dict[str, Outputs] = {}
        reports: dict[str, NodeReport] = {}
        must_run: set[str] = set()
        want = set(targets)
        for nid in reversed(order):
            if nid not in want:
                continue
            hit = self._lookup(plan.classes[nid], keys[nid])
            if hit is not None:
                values[nid] = hit
                reports[nid] = NodeReport(CACHED, key=keys[nid], bytes=value_nbytes(hit))
            else:
                must_run.add(nid)
                want.update(e.src for e in incoming[nid])
        for nid in order:
            if nid not in reports and nid not in must_run:
                reports[nid] = NodeReport(CACHED, key=keys[nid])  # represented by a cached descendant

        run_order = [n for n in order if n in must_run]
        # how many nodes still to run read each value: a value nobody reads any more is dropped
        # from `values` at once (the memory cache may still hold it), so a chain over a big probe
        # keeps only what is live, not every intermediate until the end
        readers: dict[str, int] = {}
        for nid in run_order:
            for src in {e.src for e in incoming[nid]}:
                readers[src] = readers.get(src, 0) + 1
        keep = set(targets)
        self.run_count = len(run_order)  # lets a progress callback turn fractions into per-node ones

        def release_inputs(nid: str) -> None:
            for src in {e.src for e in incoming[nid]}:
                readers[src] -= 1
                if readers[src] == 0 and src not in keep:
                    values.pop(src, None)

        if self.jobs > 1 and len(run_order) > 1:
            self._run_concurrent(graph, plan, run_order, values, reports, cancel, progress, release_inputs)
        else:
            for i, nid in enumerate(run_order):
                cancel.check()
                node = graph.nodes[nid]
                blocked = self._blocked(plan, nid, reports)
                if blocked is not None:
                    reports[nid] = blocked
                    continue
                if progress is not None:
                    progress(nid, i / len(run_order), f"{node.type} '{nid}'")

                def node_progress(frac: float, msg: str, _i: int = i, _nid: str = nid) -> None:
                    if progress is not None:
                        progress(_nid, (_i + frac) / len(run_order), msg)

                reports[nid] = self._run(graph, node, plan, values, cancel, node_progress)
                release_inputs(nid)
        if progress is not None:
            progress("", 1.0, "done")
        reports = {nid: reports[nid] for nid in order}  # plan order, whatever order they ran in
        out_values = {t: values[t] for t in targets if t in values}
        first = {t: plan.classes[t].outputs[0].name for t in targets if plan.classes[t].outputs}
        return Evaluation(out_values, reports, time.perf_counter() - t0, list(targets), first)

    @staticmethod
    def _blocked(plan: Plan, nid: str, reports: dict[str, NodeReport]) -> NodeReport | None:
        failed = [e.src for e in plan.incoming[nid] if reports[e.src].status in (ERROR, BLOCKED)]
        if not failed:
            return None
        return NodeReport(BLOCKED, key=plan.keys[nid], error=f"not computed: upstream node '{failed[0]}' failed")

    def _run_concurrent(self, graph: Graph, plan: Plan, run_order: list[str], values: dict[str, Outputs],
                        reports: dict[str, NodeReport], cancel: CancelToken,
                        progress: ProgressCallback | None, release_inputs: Any) -> None:
        """`run_order` through nodeibl.dispatch: same reports and values as the serial loop; progress
        is the mean of every node's own fraction (called from the thread a node runs on, under a lock)."""
        from .dispatch import Task, dispatch

        todo = set(run_order)
        tasks = [Task(nid, {e.src for e in plan.incoming[nid] if e.src in todo},
                      bool(getattr(plan.classes[nid], "threadsafe", False))) for nid in run_order]
        fractions = dict.fromkeys(run_order, 0.0)
        lock = threading.Lock()

        def report_progress(nid: str, frac: float, msg: str) -> None:
            if progress is None:
                return
            with lock:
                fractions[nid] = frac
                progress(nid, sum(fractions.values()) / len(run_order), msg)

        def peak(nid: str) -> int:
            node, cls = graph.nodes[nid], plan.classes[nid]
            estimate = getattr(cls, "peak_bytes", None)
            if estimate is None or node.mute or self._blocked(plan, nid, reports) is not None:
                return 0
            try:
                return int(estimate(node.effective_params(),
                                    self.gather_inputs(graph, node, cls, plan.incoming[nid], values)))
            except Exception:  # noqa: BLE001 - the node's own run reports what is wrong
                return 0

        def compute(nid: str) -> tuple[NodeReport, Outputs | None]:
            cancel.check()
            blocked = self._blocked(plan, nid, reports)
            if blocked is not None:
                return blocked, None
            node = graph.nodes[nid]
            report_progress(nid, 0.0, f"{node.type} '{nid}'")
            inputs = {e.src: values[e.src] for e in plan.incoming[nid] if e.src in values}  # a snapshot
            outs: dict[str, Outputs] = {}
            report = self._run(graph, node, plan, inputs, cancel,
                               lambda f, m, _n=nid: report_progress(_n, f, m), store=outs)
            return report, outs.get(nid)

        def finish(nid: str, result: tuple[NodeReport, Outputs | None]) -> None:
            report, outs = result
            if outs is not None:
                values[nid] = outs
                self._store(plan.classes[nid], plan.keys[nid], outs, report)
            reports[nid] = report
            with lock:
                fractions[nid] = 1.0
            release_inputs(nid)

        from .blas import single_blas_thread

        with single_blas_thread():  # the nodes share the cores: no BLAS threads on top (nodeibl.blas)
            dispatch(tasks, compute, finish, peak, self.jobs, self.memory_limit, cancel)

    def _lookup(self, cls: type[NodeType], key: str) -> Outputs | None:
        if not cls.cacheable:
            return None
        hit = self.memory.get(key)
        if hit is None and self.disk is not None:
            ports = {p.name: p.type for p in cls.outputs}
            hit = self.disk.get(key, ports)
            if hit is not None:
                self.memory.put(key, hit)
        return hit

    def gather_inputs(self, graph: Graph, node: Node, cls: type[NodeType], edges_in: list[Edge],
                      values: dict[str, Outputs]) -> dict[str, Any]:
        """The `inputs` dict `compute` gets: per port the upstream value (a list for multi inputs, None
        for an unconnected optional one). Raises InputError/NodeiblError when a value is missing."""
        inputs: dict[str, Any] = {}
        for port in cls.inputs:
            edges = [e for e in edges_in if e.dst_port == port.name]
            vals = []
            for e in edges:
                outs = values[e.src]
                if e.src_port not in outs:
                    if graph.nodes[e.src].mute:  # a muted node with nothing to pass through
                        if port.multi or port.optional:
                            continue  # it contributes nothing, e.g. one picture fewer on a contact sheet
                        raise InputError(f"input '{port.name}': upstream node '{e.src}' is muted and "
                                           f"passes nothing (it has no {e.src_port} input to pass through)")
                    raise NodeiblError(f"upstream node '{e.src}' produced no output '{e.src_port}'")
                vals.append(outs[e.src_port])
            if port.multi:
                inputs[port.name] = vals
            elif vals:
                inputs[port.name] = vals[0]
            elif port.optional:
                inputs[port.name] = None
            else:
                raise InputError(f"input '{port.name}' is not connected")
        return inputs

    def _run(self, graph: Graph, node: Node, plan: Plan, values: dict[str, Outputs], cancel: CancelToken,
             node_progress: Any, store: dict[str, Outputs] | None = None) -> NodeReport:
        """Compute one node; its outputs go into `values` and the caches, or only into `store` when
        given (a worker thread: the caller stores them on its own thread, `_store`)."""
        cls, key = plan.classes[node.id], plan.keys[node.id]
        ctx = ComputeContext(node.id, node.type, graph.base_dir, cancel, node_progress, self.memory_limit,
                             self.diagnostics)
        ctx.write_outputs = self.write_outputs
        if self.allow_write is not None:
            ctx.write_policy = WritePolicy(graph.base_dir, self.allow_write)
        t = time.perf_counter()
        try:
            if node.mute:
                outs = self._bypass(cls, node, plan.incoming[node.id], values)
            else:
                inputs = self.gather_inputs(graph, node, cls, plan.incoming[node.id], values)
                params = node.effective_params()
                instance = cls()
                # the node's own cross-field rules, on what actually arrived (a muted upstream that
                # passes nothing leaves an optional input unconnected): compute() need not repeat them
                present = {k for k, v in inputs.items() if v is not None and not (isinstance(v, list) and not v)}
                problems = instance.check(params, present)
                if problems:
                    raise InputError("; ".join(problems))
                self._check_peak(cls, inputs, params)
                outs = instance.compute(ctx, inputs, params)
                self._check_outputs(cls, outs)
        except Cancelled:
            raise
        except Exception as exc:  # noqa: BLE001 - attribute any failure to its node
            msg = str(exc) if isinstance(exc, (NodeiblError, ValueError, OSError)) else \
                f"{type(exc).__name__}: {exc}"
            return NodeReport(ERROR, time.perf_counter() - t, key=key, stats=ctx.stats,
                              messages=ctx.messages, error=f"node '{node.id}' ({node.type}): {msg}",
                              traceback=traceback.format_exc(),
                              exception=exc.with_traceback(None))  # no frames kept: they hold the inputs
        seconds = time.perf_counter() - t
        report = NodeReport(COMPUTED, seconds, value_nbytes(outs), ctx.stats, ctx.messages, key=key)
        if store is not None:
            store[node.id] = outs
            return report
        values[node.id] = outs
        self._store(cls, key, outs, report)
        return report

    def _store(self, cls: type[NodeType], key: str, outs: Outputs, report: NodeReport) -> None:
        """Put a computed node's outputs into the memory and disk caches (a failed disk write is a note)."""
        if not cls.cacheable:
            return
        self.memory.put(key, outs, report.bytes)
        if self.disk is not None:
            try:
                self.disk.put(key, outs)
            except (OSError, TypeError, ValueError) as exc:  # full/read-only cache: warn, go on
                report.messages.append(f"cache entry not written ({_os_reason(exc)}); the result is still used")

    def _check_peak(self, cls: Any, inputs: dict[str, Any], params: dict[str, Any]) -> None:
        """Refuse, before it allocates, a node whose own estimate of its peak (a `peak_bytes(params,
        inputs)` static method: outputs + temporaries, real channel counts) exceeds the memory limit."""
        estimate = getattr(cls, "peak_bytes", None)
        if estimate is None:
            return
        need = int(estimate(params, inputs))
        if need > self.memory_limit:
            raise InputError(f"would need about {need / 2**30:.2f} GiB at its peak (estimate), more than "
                             f"the {self.memory_limit / 2**30:.2f} GiB memory limit (--memory-limit)")

    def _bypass(self, cls: type[NodeType], node: Node, edges_in: list[Edge], values: dict[str, Outputs]) -> Outputs:
        """A muted node passes one input through to its first output of the same type; one with no
        such input connected (a render, a loader) passes nothing, and `gather_inputs` tells its
        dependents so (multi and optional inputs just go without it)."""
        if not cls.outputs:
            return {}
        first = cls.outputs[0]
        candidates = [p for p in cls.inputs if p.name == cls.bypass_input] or \
            [p for p in cls.inputs if p.type == first.type and not p.multi]
        for port in candidates:
            edges = [e for e in edges_in if e.dst_port == port.name]
            if edges:
                upstream = values[edges[0].src]
                if edges[0].src_port in upstream:
                    return {first.name: upstream[edges[0].src_port]}
        return {}

    @staticmethod
    def _check_outputs(cls: type[NodeType], outs: Any) -> None:
        if not isinstance(outs, dict):
            raise NodeiblError("compute() must return a dict of outputs")
        for port in cls.outputs:
            if port.name not in outs:
                raise NodeiblError(f"compute() returned no output '{port.name}'")
            got = type_of(outs[port.name])
            if port.type != ANY and got != port.type:
                raise NodeiblError(f"output '{port.name}' should be {port.type}, got {got}")

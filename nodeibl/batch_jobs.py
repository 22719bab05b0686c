"""Worker side of `nodeibl batch`: run one job (one headless graph evaluation) and write its output.

Jobs travel as plain JSON-able dicts (the graph document with the job's overrides already applied,
its base folder, target, output path) and come back as plain dicts, so a worker needs nothing from
the client but this module and the node types. Everything that can go wrong inside a job is caught
and returned as an error result: one bad input fails its own job, never the batch or the worker.
"""

from __future__ import annotations

import os
import socket
import sys
import threading
import time
from pathlib import Path
from typing import Any

from .cache import DEFAULT_MEMORY_BYTES, DiskCache, Outputs

#: per-worker in-memory cache: a worker runs many jobs, and consecutive jobs on the same probe reuse
#: its cube/irradiance from memory before even reaching the shared disk cache.
WORKER_MEMORY_BYTES = min(DEFAULT_MEMORY_BYTES, 1024**3)

_engines: dict[str | None, Any] = {}
_lock = threading.Lock()


class SharedDiskCache(DiskCache):
    """The batch's `--cache-dir`, written only for results another job of the batch reads.

    Every job used to write every intermediate (~15 MB of .npz per look-dev job, each fsynced): about
    an eighth of a job's time, spent on results nothing reads (the target's value is the job's output
    file; a node only one job uses is never looked up again). The client knows from the job keys which
    node results are shared; `allow` collects them (a set that only grows, so concurrent jobs on one
    worker cannot un-share each other's keys). `allow = None` writes everything, as a plain Engine does."""

    def __init__(self, root: str | Path) -> None:
        super().__init__(root)
        self.allow: set[str] | None = set()

    def share(self, keys: list[str] | None) -> None:
        with _lock:
            if keys is None:
                self.allow = None
            elif self.allow is not None:
                self.allow.update(keys)

    def put(self, key: str, outputs: Outputs) -> None:
        allow = self.allow
        if allow is None or key in allow:
            super().put(key, outputs)


def _engine(cache_dir: str | None) -> Any:
    """One Engine per worker process and cache folder, kept between jobs (its memory cache is the point)."""
    from .scheduler import Engine

    with _lock:
        engine = _engines.get(cache_dir)
        if engine is None:
            engine = Engine(memory_bytes=WORKER_MEMORY_BYTES)
            if cache_dir is not None:
                engine.disk = SharedDiskCache(cache_dir)
            _engines[cache_dir] = engine
        return engine


def worker_name() -> str:
    """Who ran the job: the Dask worker address when inside one, with host and pid."""
    where = f"{socket.gethostname()}:{os.getpid()}"
    if "distributed" not in sys.modules:  # a plain sequential run: no worker to ask, and no 0.4 s import
        return where
    try:
        from distributed import get_worker

        return f"{get_worker().address} ({where})"
    except (ImportError, ValueError):
        return where


def run_job(spec: dict[str, Any], registry: Any = None) -> dict[str, Any]:
    """Evaluate one job; returns {"status", "error", "timings", "worker", "outputs"} (never raises
    for a job-level failure). `registry`: the node catalogue (default: the built-ins, which hold
    what `--preload` registered in this worker)."""
    t0 = time.perf_counter()
    result: dict[str, Any] = {"index": spec["index"], "status": "error", "error": None,
                              "timings": {}, "worker": worker_name(), "outputs": []}
    try:
        _run(spec, result, registry)
    except Exception as exc:  # noqa: BLE001 - any failure belongs to this job alone
        from .errors import NodeiblError

        msg = str(exc) if isinstance(exc, (NodeiblError, ValueError, OSError)) else f"{type(exc).__name__}: {exc}"
        result["status"], result["error"] = "error", msg.replace("\n", "; ")
    result["timings"]["total"] = round(time.perf_counter() - t0, 6)
    return result


def _run(spec: dict[str, Any], result: dict[str, Any], registry: Any = None) -> None:
    from .graph import Graph
    from .writers import write_value

    graph = Graph.from_json(spec["graph"], spec["base_dir"], source=spec.get("graph_path", ""), registry=registry)
    problems = graph.problems()
    if problems:
        result["error"] = "; ".join(str(p) for p in problems)
        return
    from .context import CancelToken
    from .errors import Cancelled, NodeiblError
    from .io.paths import WritePolicy

    target, port = spec["target"], spec["port"]
    engine = _engine(spec.get("cache_dir"))
    if engine.disk is not None:
        engine.disk.share(spec.get("disk_keys"))
    if spec.get("allow_write") is not None:  # the client checked the Save paths; the worker holds them
        policy = WritePolicy(graph.base_dir, spec["allow_write"])
        for node in graph.nodes.values():
            params = node.effective_params()
            for p in node.cls.params:
                if p.kind == "path" and p.output and params.get(p.name) and not node.mute:
                    policy.check(params[p.name], f"node '{node.id}' ({node.type}) path")
    token = CancelToken()
    timeout = spec.get("timeout")
    timer = threading.Timer(timeout, token.cancel) if timeout else None
    if timer is not None:
        timer.daemon = True
        timer.start()
    t = time.perf_counter()
    try:
        evaluation = engine.evaluate(graph, target, cancel=token)
    except Cancelled:
        if token.cancelled and timeout:
            raise NodeiblError(f"timed out after {timeout:g} s (--job-timeout)") from None
        raise
    finally:
        if timer is not None:
            timer.cancel()
    result["timings"]["evaluate"] = round(time.perf_counter() - t, 6)
    result["timings"]["nodes"] = {nid: {"status": rep.status, "seconds": round(rep.seconds, 6)}
                                  for nid, rep in evaluation.reports.items()}
    errors = [rep.error for _nid, rep in evaluation.errors()]
    if errors or not evaluation.ok:
        result["error"] = "; ".join(e for e in errors if e) or f"node '{target}' was not computed"
        return
    value = evaluation.output(target, port)
    t = time.perf_counter()
    written = write_value(value, spec["output"], spec.get("exposure", 0.0))
    result["timings"]["write"] = round(time.perf_counter() - t, 6)
    result["outputs"] = [str(written)]
    result["status"] = "ok"

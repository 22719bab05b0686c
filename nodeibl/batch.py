"""`nodeibl batch`: run one graph over the cross product of parameter values on a Dask cluster.

The client (this module) does everything that can be checked up front: it loads the graph, expands
`--over` globs/lists into jobs, parses every value with its param's spec, formats each job's output
path, computes each job's content key, skips jobs finished by an earlier run, and orders the rest.
Workers (`batch_jobs.run_job`) only evaluate and write. Jobs go to the cluster just in time (two per
worker thread), so the client can keep jobs that share unfinished upstream work apart.
"""

from __future__ import annotations

import argparse
import glob
import hashlib
import heapq
import importlib
import itertools
import json
import logging
import os
import re
import sys
import time
import uuid
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import EXIT_ERROR, EXIT_OK, GraphError, NodeiblError, Problem, UsageError
from .graph import Graph
from .registry import BUILTINS, coerce_param, registering_into
from .usage import MAX_EXPOSURE, check_number

PRELOADED = BUILTINS.extended()  # the client's catalogue: built-ins + `--preload` types (workers: BUILTINS)
MANIFEST_FORMAT = "nodeibl-batch-manifest"
_KEY_VERSION = 1  # bump when what a job key covers changes (old manifests then re-run everything)
_FIELD = re.compile(r"\{([^{}]*)\}")


# ------------------------------------------------------------------------------------------ CLI


def add_batch_parser(sub: Any) -> None:
    """Register the `batch` sub-command on the `nodeibl` argument parser."""
    p = sub.add_parser("batch", help="run a graph over many inputs/values on a Dask cluster",
                       description="Run GRAPH once per combination of the --over values (their cross "
                                   "product), each run in a Dask worker process, and write a manifest.")
    p.add_argument("graph", help="graph .json file")
    p.add_argument("--over", action="append", default=[], metavar="ID.PARAM=GLOB_OR_LIST",
                   help="vary a param: a glob for path params (e.g. 'probes/*.hdr', relative to the current "
                        "folder), else comma-separated values (vec3/color: ';'-separated); repeatable")
    p.add_argument("--set", action="append", default=[], metavar="ID.PARAM=VALUE",
                   help="fixed override applied to every job (repeatable)")
    p.add_argument("-o", "--output", required=True, metavar="TEMPLATE",
                   help="output path per job, e.g. 'out/{load.path.stem}_{node}.png'; fields: {ID.PARAM}, "
                        "{ID.PARAM.stem}, {ID.PARAM.name}, {node}, {port}, {index}")
    p.add_argument("--node", metavar="ID.PORT", help="evaluate and write ID or ID.PORT instead of the graph's output")
    p.add_argument("--scheduler", default="local", metavar="ADDRESS|local",
                   help="Dask scheduler address (tcp://host:8786), or 'local' to start a LocalCluster")
    p.add_argument("--workers", type=int, metavar="N",
                   help="local: worker processes to start (default: CPU count); remote: workers to wait for")
    p.add_argument("--cache-dir", help="content-addressed cache shared by all workers (shared upstream runs once)")
    p.add_argument("--manifest", metavar="PATH", help="manifest JSON (default: manifest.json beside the outputs)")
    p.add_argument("--exposure", type=float, default=0.0, help="exposure (stops) applied when writing outputs")
    p.add_argument("--retries", type=int, default=3, metavar="N",
                   help="times a job is retried after its worker dies or it raises unexpectedly (default 3)")
    p.add_argument("--preload", action="append", default=[], metavar="MODULE",
                   help="import MODULE here and on every local worker (custom node types); repeatable")
    p.add_argument("--force", action="store_true", help="re-run jobs even if an earlier run finished them")
    p.add_argument("--dry-run", action="store_true", help="list the jobs and their outputs, run nothing")
    p.add_argument("--job-timeout", type=float, default=3600.0, metavar="SECONDS",
                   help="a job running longer is cancelled and fails alone (default 3600)")
    p.add_argument("--allow-write", action="append", default=[], metavar="DIR",
                   help="let the graph's Save nodes write under DIR too (repeatable); by default only under "
                        "the graph's folder and the current folder")
    p.add_argument("--debug", action="store_true", help=argparse.SUPPRESS)


def cmd_batch(args: argparse.Namespace) -> int:
    """Plan, run and record a batch; 0 when every job is ok or skipped, 1 when any failed."""
    if args.workers is not None and args.workers < 1:
        raise UsageError("--workers must be at least 1")
    if args.retries < 0:
        raise UsageError("--retries must be 0 or more")
    check_number("--exposure", args.exposure, -MAX_EXPOSURE, MAX_EXPOSURE)
    check_number("--job-timeout", args.job_timeout, positive=True)
    for name in args.preload:
        import_preload(name)
    if args.cache_dir:
        from .cache import DiskCache

        DiskCache(args.cache_dir)  # a file or an unwritable place fails here, not in every job
    plan = plan_batch(args.graph, args.over, args.output, node=args.node, sets=args.set,
                      cache_dir=args.cache_dir, manifest=args.manifest, exposure=args.exposure,
                      allow_write=[str(Path.cwd()), *args.allow_write], job_timeout=args.job_timeout)
    if args.dry_run:
        for job in plan.jobs:
            print(f"{job.index}: {_describe(job)} -> {job.output}")
        print(f"{len(plan.jobs)} jobs; manifest {plan.manifest}")
        return EXIT_OK
    if not args.force:
        mark_finished(plan)
    started = time.perf_counter()
    todo = [j for j in plan.jobs if j.status != "skipped"]
    workers = 0
    try:
        if todo:
            with connect(args.scheduler, args.workers, len(todo), args.retries, args.preload) as client:
                workers = len(client.nthreads())
                run_jobs(client, plan, args.retries, job_timeout=args.job_timeout)
    finally:  # also on Ctrl-C: unfinished jobs are recorded as pending, and a re-run picks them up
        seconds = time.perf_counter() - started
        write_manifest(plan, seconds)
    failed = [j for j in plan.jobs if j.status == "error"]
    for job in failed:
        print(f"error: job {job.index} ({_describe(job)}): {job.error}", file=sys.stderr)
    counts = Counter(j.status for j in plan.jobs)
    where = f" on {workers} worker{'s' if workers != 1 else ''}" if workers else ""
    print(f"batch: {len(plan.jobs)} jobs: {counts['ok']} ok, {counts['skipped']} skipped, {counts['error']} failed "
          f"in {seconds:.1f} s{where}; manifest {plan.manifest}")
    return EXIT_ERROR if failed else EXIT_OK


def import_preload(name: str) -> None:
    """Import a module by name (custom node types register on import, into `PRELOADED`); once per process."""
    if name.endswith(".py") or "/" in name:
        raise UsageError(f"--preload {name}: give an importable module name (put its folder on PYTHONPATH)")
    if name in sys.modules:
        return
    try:
        with registering_into(PRELOADED):
            importlib.import_module(name)
    except Exception as exc:  # noqa: BLE001 - any import failure is a usage problem for this option
        raise UsageError(f"--preload {name}: cannot import: {exc}") from None


# ------------------------------------------------------------------------------------------ planning


@dataclass
class Axis:
    """One `--over`: a param and its values as (shown to the user, canonical value) pairs."""

    node: str
    param: str
    kind: str
    values: list[tuple[str, Any]]

    @property
    def name(self) -> str:
        return f"{self.node}.{self.param}"


@dataclass
class Job:
    """One graph run of the batch and, once finished, its result."""

    index: int
    params: dict[str, str]  # ID.PARAM -> value as shown (what the manifest records)
    output: str  # as formatted from the template (relative to the current folder if the template is)
    spec: dict[str, Any]  # what the worker gets (JSON-able)
    key: str  # content key of everything the output depends on
    upstream: set[str]  # node keys of the target and its ancestors (for ordering)
    problems: list[str] = field(default_factory=list)
    status: str = "pending"
    error: str | None = None
    timings: dict[str, Any] = field(default_factory=dict)
    worker: str | None = None
    outputs: list[str] = field(default_factory=list)

    def manifest_entry(self) -> dict[str, Any]:
        return {"index": self.index, "params": self.params, "outputs": self.outputs or [self.output],
                "status": self.status, "error": self.error, "timings": self.timings, "worker": self.worker,
                "key": self.key}


@dataclass
class Plan:
    graph_path: str
    target: str
    port: str | None
    jobs: list[Job]
    manifest: Path
    cache_dir: str | None


def parse_over(graph: Graph, items: list[str]) -> list[Axis]:
    """Turn `--over ID.PARAM=VALUES` strings into axes; every value parsed by the param's spec."""
    axes: list[Axis] = []
    problems: list[Problem] = []
    for item in items:
        lhs, sep, text = item.partition("=")
        if not sep or "." not in lhs:
            raise UsageError(f"--over expects ID.PARAM=GLOB_OR_LIST, got {item!r}")
        nid, pname = lhs.rsplit(".", 1)
        if any(a.name == lhs for a in axes):
            raise UsageError(f"--over {lhs} is given twice; list all its values in one --over")
        if nid not in graph.nodes:
            problems.append(Problem(f"--over {lhs}", f"no node '{nid}'"))
            continue
        cls = graph.nodes[nid].cls
        spec = cls.param(pname)
        if spec is None:
            problems.append(coerce_param(cls, pname, None, f"--over {lhs}")[1])
            continue
        sep_char = ";" if spec.kind in ("vec3", "color") else ","
        raw = [v.strip() for v in text.split(sep_char)]
        if not text.strip() or any(not v for v in raw):
            raise UsageError(f"--over {lhs}: empty value in {text!r}")
        values: list[tuple[str, Any]] = []
        for v in raw:
            if spec.kind == "path":
                matches = sorted(glob.glob(v, recursive=True)) if glob.has_magic(v) else [v]
                if not matches:
                    raise UsageError(f"--over {lhs}: no files match {v!r} (relative to {Path.cwd()})")
                values.extend((m, str(Path(m).resolve())) for m in matches)
                continue
            value, problem = coerce_param(cls, pname, v, f"--over {lhs}: value {v!r}", parse=True)
            if problem is not None:
                problems.append(problem)
            else:
                values.append((v, value))
        axes.append(Axis(nid, pname, spec.kind, values))
    if problems:
        raise GraphError(problems)
    return axes


def plan_batch(graph_path: str, overs: list[str], template: str, node: str | None = None,
               sets: list[str] | None = None, cache_dir: str | None = None, manifest: str | None = None,
               exposure: float = 0.0, allow_write: list[str] | None = None,
               job_timeout: float | None = None) -> Plan:
    """Every job of the batch, with its output path and key, in the order they should run.

    `allow_write` (a list) applies the write policy to the graph's Save nodes: a job whose Save would
    write outside the graph's folder and these folders fails before it runs."""
    from .scheduler import Engine
    from .writers import write_report

    base = Graph.load(graph_path, registry=PRELOADED)
    base.apply_overrides(sets or [])
    if not overs:
        raise UsageError("give at least one --over ID.PARAM=GLOB_OR_LIST")
    axes = parse_over(base, overs)
    target, port = base.resolve_target(node)
    outputs = base.nodes[target].cls.outputs
    port_name = port or (outputs[0].name if outputs else "")
    keyer = Engine()
    cache = str(Path(cache_dir).resolve()) if cache_dir else None
    jobs: list[Job] = []
    for index, combo in enumerate(itertools.product(*(a.values for a in axes))):
        graph = base.copy()
        params: dict[str, str] = {}
        for axis, (shown, value) in zip(axes, combo, strict=True):
            graph.nodes[axis.node].params[axis.param] = value
            params[axis.name] = shown
        output = format_output(template, graph, params, {"node": target, "port": port_name, "index": index})
        keys = keyer.plan(graph, [target]).keys  # the engine's keys of target + ancestors (no evaluation)
        key = _digest([_KEY_VERSION, keys[target], port, exposure])
        spec = {"index": index, "graph": graph.to_json(), "base_dir": str(graph.base_dir),
                "graph_path": str(graph_path), "target": target, "port": port,
                "output": str(Path(output).resolve()), "exposure": exposure, "cache_dir": cache,
                "timeout": job_timeout, "allow_write": allow_write}
        job = Job(index, params, output, spec, key, set(keys.values()))
        job.problems = [str(p) for p in graph.problems()]
        if allow_write is not None:
            job.problems += [str(p) for p in write_report(graph, allow_write)[0]]
        jobs.append(job)
    seen: dict[str, int] = {}
    for job in jobs:
        resolved = job.spec["output"]
        if resolved in seen:
            raise UsageError(f"-o {template!r} gives the same file {job.output!r} for jobs {seen[resolved]} and "
                             f"{job.index}; add a field such as {{index}} or {{{axes[-1].name}.stem}}")
        seen[resolved] = job.index
    if manifest:
        manifest_path = Path(manifest)
    else:
        common = os.path.commonpath([os.path.dirname(os.path.abspath(j.output)) for j in jobs])
        rel = os.path.relpath(common)
        manifest_path = Path(common if os.path.isabs(template) or rel.startswith("..") else rel) / "manifest.json"
    # The shared --cache-dir holds what one job computes for another: node results more than one job needs.
    # Nothing else is read back in this batch (a re-run skips finished jobs by the manifest), so workers
    # write only these (batch_jobs.SharedDiskCache).
    counts = Counter(k for j in jobs for k in j.upstream)
    for job in jobs:
        job.spec["disk_keys"] = sorted(k for k in job.upstream if counts[k] > 1)
    ordered = [jobs[i] for i in order_jobs([j.upstream for j in jobs])]
    return Plan(str(graph_path), target, port, ordered, manifest_path, cache)


def order_jobs(upstream: list[set[str]]) -> list[int]:
    """Job order that runs the first job for each shared upstream node before jobs that reuse it.

    Greedy: repeatedly take the job that brings the most shared node keys not yet covered by an
    earlier job (ties: original order). Jobs that bring nothing new run last, when their upstream
    is already in the cache. With probes x looks this runs one look per probe first."""
    counts = Counter(k for keys in upstream for k in keys)
    shared = [{k for k in keys if counts[k] > 1} for keys in upstream]
    heap = [(-len(s), i) for i, s in enumerate(shared)]
    heapq.heapify(heap)
    covered: set[str] = set()
    order: list[int] = []
    while heap:
        neg, i = heapq.heappop(heap)
        fresh = len(shared[i] - covered)
        if fresh != -neg:  # stale score: scores only drop, so re-queue and look again (lazy greedy)
            heapq.heappush(heap, (-fresh, i))
            continue
        order.append(i)
        covered |= shared[i]
    return order


def format_output(template: str, graph: Graph, params: dict[str, str], fixed: dict[str, Any]) -> str:
    """Fill `{field}` / `{field:spec}` in an output template ('{{' and '}}' are literal braces)."""
    def value(name: str) -> Any:
        if name in fixed:
            return fixed[name]
        parts = name.split(".")
        attr = parts.pop() if len(parts) == 3 else None
        if len(parts) != 2 or attr not in (None, "stem", "name"):
            raise UsageError(f"-o: unknown field {{{name}}} (fields: {{ID.PARAM}}, {{ID.PARAM.stem}}, "
                             "{ID.PARAM.name}, {node}, {port}, {index})")
        nid, pname = parts
        node = graph.nodes.get(nid)
        spec = node.cls.param(pname) if node is not None else None
        if spec is None:
            raise UsageError(f"-o: field {{{name}}}: no param '{pname}' on a node '{nid}'")
        shown = params.get(f"{nid}.{pname}")
        raw = node.effective_params()[pname]
        if attr is not None:
            if spec.kind != "path":
                raise UsageError(f"-o: field {{{name}}}: .{attr} applies to path params only")
            return getattr(Path(shown if shown is not None else raw), attr)
        if shown is not None:
            return shown
        if isinstance(raw, list):
            return ",".join(f"{x:g}" for x in raw)
        return str(raw).lower() if isinstance(raw, bool) else raw

    def sub(m: re.Match[str]) -> str:
        name, _, fmt = m.group(1).partition(":")
        v = value(name.strip())
        if fmt and isinstance(v, str):
            try:
                v = float(v) if any(c in v for c in ".eE") else int(v)
            except ValueError:
                pass
        try:
            return format(v, fmt)
        except (ValueError, TypeError) as exc:
            raise UsageError(f"-o: field {{{m.group(1)}}}: {exc}") from None

    text = template.replace("{{", "\0").replace("}}", "\1")
    return _FIELD.sub(sub, text).replace("\0", "{").replace("\1", "}")


def _digest(value: Any) -> str:
    return hashlib.sha256(json.dumps(value, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def _describe(job: Job) -> str:
    return ", ".join(f"{k}={v}" for k, v in job.params.items())


# ------------------------------------------------------------------------------------------ manifest


def mark_finished(plan: Plan) -> None:
    """Mark jobs an earlier run finished as skipped: same key and outputs in its manifest, files present."""
    try:
        doc = json.loads(plan.manifest.read_text(encoding="utf-8"))
        entries = doc["jobs"] if doc.get("format") == MANIFEST_FORMAT else []
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return
    done: dict[tuple[str, tuple[str, ...]], dict] = {}
    for e in entries:
        if isinstance(e, dict) and e.get("status") in ("ok", "skipped") and isinstance(e.get("key"), str):
            done[(e["key"], tuple(e.get("outputs") or ()))] = e
    for job in plan.jobs:
        prev = done.get((job.key, (job.output,)))
        if prev is not None and Path(job.output).is_file():
            job.status, job.outputs, job.worker = "skipped", [job.output], prev.get("worker")
            job.timings = {}


def write_manifest(plan: Plan, seconds: float) -> None:
    from .io.atomic import atomic_write_text

    jobs = sorted(plan.jobs, key=lambda j: j.index)
    counts = Counter(j.status for j in jobs)
    doc = {"format": MANIFEST_FORMAT, "version": 1, "graph": plan.graph_path,
           "node": plan.target if plan.port is None else f"{plan.target}.{plan.port}",
           "cache_dir": plan.cache_dir, "seconds": round(seconds, 3),
           "summary": {s: counts[s] for s in ("ok", "skipped", "error", "pending")},
           "jobs": [j.manifest_entry() for j in jobs]}
    atomic_write_text(plan.manifest, json.dumps(doc, indent=2) + "\n")


# ------------------------------------------------------------------------------------------ running


#: Dask settings for the local cluster, each measured on the look-dev benchmark (benchmarks/bench_batch.py).
LOCAL_CONFIG: dict[str, Any] = {
    # The statistical profiler samples each worker's stack every 10 ms: pure overhead for jobs that are
    # one long task each.
    "distributed.worker.profile.enabled": False,
    # Dask sets MALLOC_TRIM_THRESHOLD_=64 KiB in workers, which also turns off glibc's adaptive mmap
    # threshold: every large numpy temporary becomes a fresh mmap + page faults (+12 % CPU per job).
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
    # Fewer wake-ups of each process's event loop (tick 20 ms, system monitor 500 ms, the nannies' memory
    # poll 100 ms, all in processes that share the 2 cores with the jobs).
    "distributed.admin.tick.interval": "200ms",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "500ms",
    # Workers start by 'spawn' (Dask's default). Measured: 'forkserver' (one clean process that imports
    # the node library once, workers forked from it) starts the cluster ~0.2 s sooner, but its workers ran
    # every job ~25 % slower; 'fork' of this client is unsafe (it may hold llvmpipe threads or a Qt app).
}

@contextmanager
def connect(scheduler: str, workers: int | None, jobs: int, retries: int, preload: list[str]) -> Iterator[Any]:
    """A Dask client: on a fresh LocalCluster of single-threaded worker processes, or a running cluster."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler == "local":
        n = workers or os.cpu_count() or 1
        n = max(1, min(n, jobs))
        env = {}
        if "LP_NUM_THREADS" not in os.environ:  # llvmpipe: one render thread per core, not per worker
            env["LP_NUM_THREADS"] = str(max(1, (os.cpu_count() or 1) // n))
        with dask.config.set(LOCAL_CONFIG), \
                LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                             silence_logs=logging.ERROR, scheduler_kwargs={"allowed_failures": retries},
                             preload=list(preload), env=env) as cluster, Client(cluster) as client:
            yield client
        return
    try:
        client = Client(scheduler, timeout="20s")
    except (OSError, TimeoutError) as exc:
        raise NodeiblError(f"cannot connect to the Dask scheduler {scheduler}: {exc}") from None
    with client:
        try:
            client.wait_for_workers(workers or 1, timeout=120)
        except TimeoutError:
            raise NodeiblError(f"scheduler {scheduler}: fewer than {workers or 1} workers after 120 s") from None
        yield client


class _Progress:
    """`[####......] 7/16  ok 5  skipped 1  failed 1  in flight 4` on a terminal's stderr."""

    def __init__(self, total: int) -> None:
        self.total = total
        self.enabled = sys.stderr.isatty()
        self.shown = False

    def update(self, jobs: list[Job], running: int) -> None:
        if not self.enabled:
            return
        c = Counter(j.status for j in jobs)
        done = c["ok"] + c["skipped"] + c["error"]
        width = 30
        filled = int(round(width * done / max(1, self.total)))
        sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{self.total}  ok {c['ok']}  "
                         f"skipped {c['skipped']}  failed {c['error']}  in flight {running} ")
        sys.stderr.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            sys.stderr.write("\n")
            sys.stderr.flush()


#: seconds past 2 x --job-timeout after which the client gives a job up even if its worker never
#: answers (a node stuck in C code cannot be cancelled cooperatively); the 2 x covers the one job
#: queued ahead of it on the same worker thread
HARD_TIMEOUT_GRACE = 60.0


def run_jobs(client: Any, plan: Plan, retries: int, manifest_every: float = 2.0,
             job_timeout: float | None = None) -> None:
    """Run the plan's pending jobs on the cluster, recording each result on its Job.

    Jobs are submitted just in time, two per worker thread, picking (in plan order) the job that
    shares the fewest still-uncomputed upstream nodes with jobs in flight, so two workers rarely compute
    the same cube at once; when every candidate overlaps, the least-overlapping one runs anyway
    (a duplicate computation costs less than an idle worker)."""
    from distributed import as_completed

    from .batch_jobs import run_job

    for job in plan.jobs:
        if job.status == "pending" and job.problems:
            job.status, job.error = "error", "; ".join(job.problems)
    pending = [j for j in plan.jobs if j.status == "pending"]
    counts = Counter(k for j in pending for k in j.upstream)
    shared = {j.index: {k for k in j.upstream if counts[k] > 1} for j in pending}
    done_keys: set[str] = set()
    in_flight: dict[str, Job] = {}
    batch_id = uuid.uuid4().hex[:8]
    progress = _Progress(len(plan.jobs))
    completed = as_completed()
    last_write = time.perf_counter()

    def pick() -> Job:
        busy = set().union(*(shared[j.index] for j in in_flight.values())) - done_keys
        best, best_overlap = 0, None
        for i, job in enumerate(pending):
            overlap = len(shared[job.index] & busy)
            if best_overlap is None or overlap < best_overlap:
                best, best_overlap = i, overlap
                if overlap == 0:
                    break
        return pending.pop(best)

    futures: dict[str, Any] = {}
    deadlines: dict[str, float] = {}
    expired: set[str] = set()
    hard_limit = 2 * job_timeout + HARD_TIMEOUT_GRACE if job_timeout else None

    def fill() -> None:
        # two per worker thread: each worker has its next job queued, so it never waits on the client
        slots = 2 * max(1, sum(client.nthreads().values()))
        while pending and len(in_flight) < slots:
            job = pick()
            fut = client.submit(run_job, job.spec, key=f"nodeibl-job-{job.index}-{batch_id}", pure=False,
                                retries=retries)
            in_flight[fut.key] = job
            futures[fut.key] = fut
            if hard_limit is not None:
                deadlines[fut.key] = time.monotonic() + hard_limit
            completed.add(fut)

    def finished() -> Iterator[Any]:
        """Futures as they finish; a job past its hard deadline is cancelled (and so finishes)."""
        while not completed.is_empty():
            if completed.has_ready():
                yield from completed.next_batch(block=False)
                continue
            now = time.monotonic()
            for key in [k for k, d in deadlines.items() if d < now and k not in expired]:
                expired.add(key)
                futures[key].cancel()
            time.sleep(0.02)

    try:
        fill()
        progress.update(plan.jobs, len(in_flight))
        for fut in finished():
            job = in_flight.pop(fut.key)
            futures.pop(fut.key, None)
            deadlines.pop(fut.key, None)
            _record(job, fut)
            if fut.key in expired and job.status != "ok":
                job.status, job.error = "error", (f"timed out: no result {hard_limit:g} s after it was queued "
                                                  f"(--job-timeout {job_timeout:g}); its worker may be stuck")
            if job.status == "ok":
                done_keys |= shared[job.index]
            fut.release()
            fill()
            progress.update(plan.jobs, len(in_flight))
            if time.perf_counter() - last_write > manifest_every:
                write_manifest(plan, 0.0)  # an interrupted batch resumes from this
                last_write = time.perf_counter()
    finally:
        progress.close()


def _record(job: Job, fut: Any) -> None:
    """Copy a finished future's result (or why it has none) onto its job."""
    if fut.status == "finished":
        result = fut.result()
        job.status, job.error = result["status"], result["error"]
        job.timings, job.worker = result["timings"], result["worker"]
        job.outputs = result["outputs"] if result["outputs"] else [job.output]
        if job.status == "ok":
            job.outputs = [job.output]  # as the user wrote it (the worker reports the absolute path)
        return
    job.status = "error"
    if fut.status == "cancelled":
        job.error = "cancelled"
        return
    exc = fut.exception()
    name = type(exc).__name__
    if name == "KilledWorker":
        job.error = f"its worker died {getattr(exc, 'allowed_failures', 0) + 1} times running it (last: " \
                    f"{getattr(getattr(exc, 'last_worker', None), 'address', '?')})"
    else:
        job.error = f"{name}: {exc}"

"""Evaluation off the UI thread: one long-lived worker (the engine's GL context is per thread, so the
same thread must run every evaluation), latest-request-wins coalescing and cancellation of stale work.

A job runs in two phases: first the viewed node alone (so the viewport updates as soon as possible),
then every other node for statuses and thumbnails. A newer request cancels whatever is running; the
nodes finished before the cancel stay in the engine's cache, so no work is wasted.
"""

from __future__ import annotations

import gc
import math
import threading
import time
import weakref
from dataclasses import dataclass, field
from typing import Any

from PySide6.QtCore import QObject, Signal

from nodeibl.context import CancelToken
from nodeibl.errors import Cancelled, NodeiblError
from nodeibl.graph import Graph
from nodeibl.scheduler import Engine, NodeReport

from . import preview, proxy, resolution
from .write_job import run_write

ALL_PHASE_DELAY_S = 0.12  # phase two (statuses, thumbnails) waits this long for a newer request
RELEASE_WAIT_S = 10.0  # at 1:1 the full job waits at most this long for the viewer to drop the old image


@dataclass
class Job:
    graph: Graph  # a private copy: the editor keeps editing its own graph meanwhile
    view: str | None  # node id to show, or None
    view_port: str | None = None
    generation: int = 0
    compare: str | None = None  # the A/B wipe's B node, evaluated with the viewed one
    interactive: bool = False  # a slider drag: show a proxy-resolution result first (ui.proxy)
    drag: bool = False  # a move of a slider drag (proxy or not): its result is superseded by the next
    requested_at: float = field(default_factory=time.perf_counter)
    write: tuple[str, ...] = ()  # Save node ids to evaluate with writing on (ui.write_action)
    allow_write: tuple[str, ...] = ()  # folders outside the graph's the user agreed to write to
    zoom: resolution.Zoom | None = None  # the viewer's zoom: a big image is shown at display resolution


@dataclass
class Result:
    generation: int
    phase: str  # "view" (the viewed node) or "all" (every node, for statuses and thumbnails)
    reports: dict[str, NodeReport]
    view: str | None = None
    view_value: Any = None
    thumbnails: dict[str, Any] = field(default_factory=dict)
    compare: str | None = None
    compare_value: Any = None
    proxy: tuple[int, int] | None = None  # the full size (w, h) a proxy or display-resolution value stands for
    display: bool = False  # the view value is at display resolution (ui.resolution), not a drag proxy
    scalable: bool = False  # the viewed node could be shown at display resolution (zooming re-asks)
    error: str | None = None  # a graph-level problem (cycle, no output)
    seconds: float = 0.0
    requested_at: float = 0.0
    shown: threading.Event | None = None  # set by the window once the viewer shows this value


class Evaluator(QObject):
    """Queue of one: `request()` replaces the pending job and cancels the running one."""

    resultReady = Signal(object)  # Result, delivered in the UI thread (queued connection)
    busyChanged = Signal(bool)
    progress = Signal(str, float, str)  # node id, fraction of the current engine call, message
    jobProgress = Signal(float)  # fraction of the whole job (every engine call of one request)
    nodeProgress = Signal(str, float)  # node id, fraction of that node's own work (0 when it starts)
    cancelled = Signal(int)  # the generation a user cancel stopped
    written = Signal(object)  # a write_job.WriteResult, after an explicit Write

    def __init__(self, engine: Engine | None = None, parent: QObject | None = None) -> None:
        super().__init__(parent)
        self.engine = engine or Engine(write_outputs=False)  # Save writes on an explicit Write only
        self._cond = threading.Condition()
        self._pending: Job | None = None
        self._writes: list[Job] = []  # explicit Writes: queued, never replaced or cancelled by edits
        self._writing = False
        self._token: CancelToken | None = None
        self._stop = False
        self._busy = False
        self._thumbs: dict[str, tuple[str, Any]] = {}  # node id -> (cache key, thumbnail) last made
        self._running: Job | None = None
        self._user_cancel = False
        self._drag_keys: dict[str, str] = {}  # node id -> cache key its last drag move computed
        self.display = resolution.DisplayResults(self.engine)
        self._job_total = self._job_done = 0  # nodes the running job runs / has run in finished engine calls
        self._thread = threading.Thread(target=self._loop, name="nodeibl-eval", daemon=True)
        self._thread.start()

    def request(self, job: Job) -> None:
        with self._cond:
            self._pending = job
            if self._token is not None and not self._writing:
                self._token.cancel()
            self._cond.notify()

    def request_write(self, job: Job) -> None:
        """Queue an explicit Write (a job with `write` set); an edit meanwhile does not cancel it."""
        with self._cond:
            self._writes.append(job)
            self._cond.notify()

    def cancel(self) -> bool:
        """Stop the running and the pending evaluation (the Cancel button); finished nodes stay cached.
        Returns whether there was anything to stop."""
        with self._cond:
            busy = self._busy or self._pending is not None or bool(self._writes)
            self._pending = None
            self._writes.clear()
            if self._token is not None:
                self._user_cancel = True
                self._token.cancel()
            return busy

    def idle(self) -> bool:
        with self._cond:
            return self._pending is None and not self._writes and not self._busy

    def shutdown(self, timeout: float = 5.0) -> None:
        with self._cond:
            self._stop = True
            if self._token is not None:
                self._token.cancel()
            self._cond.notify()
        self._thread.join(timeout)

    # ---------------------------------------------------------------------------------- worker
    def _loop(self) -> None:
        while True:
            with self._cond:
                while self._pending is None and not self._writes and not self._stop:
                    self._busy = False
                    self._cond.wait()
                if self._stop:
                    return
                if self._writes:
                    job = self._writes.pop(0)
                else:
                    job, self._pending = self._pending, None
                self._writing = bool(job.write)
                token = self._token = CancelToken()
                self._busy = True
            self.busyChanged.emit(True)
            try:
                self._run(job, token)
            except Cancelled:
                with self._cond:
                    user, self._user_cancel = self._user_cancel, False
                if user:
                    self.cancelled.emit(job.generation)
            except Exception as exc:  # noqa: BLE001 - never let the worker die; show the problem
                self.resultReady.emit(Result(job.generation, "all", {}, error=f"{type(exc).__name__}: {exc}"))
            with self._cond:
                self._token = None
                self._writing = False
                done = self._pending is None and not self._writes
            if done:
                self.busyChanged.emit(False)

    def _proxy_view(self, job: Job, token: CancelToken, t0: float) -> bool:
        try:
            got = proxy.evaluate_proxy(self.engine, job.graph, job.view, token)
        except Cancelled:
            raise
        except Exception:  # noqa: BLE001 - no proxy for this node: fall back to the full evaluation
            return False
        if got is None:
            return False
        value, _factor, full = got
        compare, b = self._proxy_compare(job, token)
        self.resultReady.emit(Result(job.generation, "view", {}, job.view, value, proxy=full,
                                     seconds=time.perf_counter() - t0, requested_at=job.requested_at,
                                     compare=compare, compare_value=b))
        return True

    def _proxy_compare(self, job: Job, token: CancelToken) -> tuple[str | None, Any]:
        """The wipe's B during a drag: its cached full result when nothing it depends on changed (the
        usual case: B is another branch), else its own proxy when its inputs are cached, else None
        (the window keeps the B it shows: a full evaluation per move would defeat the proxy)."""
        g, nid = job.graph, job.compare
        if nid not in g.nodes or nid == job.view:
            return None, None
        if not self.engine.pending(g, [nid]):
            try:
                outs = self.engine.evaluate(g, [nid], cancel=token).values.get(nid)
            except NodeiblError:
                return nid, None
            return nid, (next(iter(outs.values())) if outs else None)
        if self.engine.pending(g, sorted({e.src for e in g.edges_into(nid)})):
            return nid, None
        try:
            got = proxy.evaluate_proxy(self.engine, g, nid, token)
        except Cancelled:
            raise
        except Exception:  # noqa: BLE001 - no proxy for B: keep the one shown
            got = None
        return nid, (got[0] if got is not None else None)

    def _newer_request_within(self, seconds: float) -> bool:
        """Wait up to `seconds` for a newer request (a slider drag sends one every few ms)."""
        with self._cond:
            if self._pending is None and not self._stop:
                self._cond.wait(seconds)
            return self._pending is not None or self._stop

    def _progress(self, node_id: str, fraction: float, message: str) -> None:
        self.progress.emit(node_id, fraction, message)
        if self._job_total:
            done = self._job_done + fraction * self.engine.run_count
            self.jobProgress.emit(min(max(done / self._job_total, 0.0), 1.0))
        if node_id:
            n = max(self.engine.run_count, 1)
            index = self._node_index.setdefault(node_id, math.floor(fraction * n + 1e-6))
            self.nodeProgress.emit(node_id, min(max(fraction * n - index, 0.0), 1.0))

    def _run(self, job: Job, token: CancelToken) -> None:
        g = job.graph
        t0 = time.perf_counter()
        reports: dict[str, NodeReport] = {}
        values: dict[str, Any] = {}
        if job.write:
            self._node_index = {}
            self.written.emit(run_write(self.engine, job, token, self._progress))
            return
        if job.interactive and job.view in g.nodes and self._proxy_view(job, token, t0):
            return  # the full-resolution result comes with the request the end of the drag sends
        self._plan_job(job)  # a drag move skips the plan (its keys cost ~5 ms; its bar is never shown)
        if job.view is not None and job.view in g.nodes:
            compare = job.compare if job.compare in g.nodes and job.compare != job.view else None
            got = self._view(job, compare, token, t0)
            if got is None:
                return
            reports.update(got[0])
            values.update(got[1])
        token.check()
        if self._newer_request_within(ALL_PHASE_DELAY_S):
            return  # still dragging: the next value is already waiting, skip the rest of this one
        # Non-cacheable nodes (e.g. Save, which writes a file) run only when they are viewed.
        rest = [n for n, node in g.nodes.items()
                if n not in (job.view, job.compare) and node.cls.cacheable]
        if rest:
            ev = self._evaluate(job, rest, token)
            if ev is None:
                return
            for nid, rep in ev.reports.items():  # phase one's "computed" stays: it ran in this job
                if nid not in reports or rep.status != "cached":
                    reports[nid] = rep
            values.update(ev.values)
        thumbs = self._thumbnails(g, reports, values, token)
        self.jobProgress.emit(1.0)  # also when all was cached or the plan over-counted (twins in the cache)
        self.resultReady.emit(Result(job.generation, "all", reports, thumbnails=thumbs,
                                     seconds=time.perf_counter() - t0, requested_at=job.requested_at))

    def _view(self, job: Job, compare: str | None, token: CancelToken, t0: float
              ) -> tuple[dict[str, NodeReport], dict[str, Any]] | None:
        """Phase one: the viewed node (and the wipe's B) at display resolution when the viewer's zoom
        allows it, else at full resolution; emits the view result. None after a graph-level error."""
        g = job.graph
        reports: dict[str, NodeReport] = {}
        values: dict[str, Any] = {}
        first = g.nodes[job.view].cls.outputs[0].name if g.nodes[job.view].cls.outputs else None
        zoom = job.zoom if job.view_port in (None, first) else None  # display res makes the first output
        shown = {nid: self.display.get(g, nid, zoom, token, reports) for nid in (job.view, compare) if nid}
        full = [nid for nid, s in shown.items() if s is None]
        if job.view in full and zoom is not None:
            self._preview_first(job, compare, token, t0)
        if full:
            ev = self._evaluate(job, full, token)
            if ev is None:
                return None
            reports.update(ev.reports)
            values.update(ev.values)
            self._drop_superseded(job, ev.reports)
        self.display.keep_only(set(shown))
        out: dict[str, Any] = {}
        for nid, s in shown.items():
            if s is not None:
                reports[nid] = s.report
                values[nid] = {g.nodes[nid].cls.outputs[0].name: s.value}
                out[nid] = s.value
                continue
            outs = values.get(nid)
            if outs and nid == job.view and job.view_port in outs:
                out[nid] = outs[job.view_port]
            elif outs:
                out[nid] = g.nodes[nid].cls.first_output(outs)
            if nid in out and nid in reports:
                self.display.shown_full(g, nid, reports[nid].key, out[nid])
        a = shown[job.view]
        self.resultReady.emit(Result(job.generation, "view", dict(reports), job.view, out.get(job.view),
                                     proxy=a.full if a else None, display=a is not None,
                                     scalable=resolution.scalable(g, job.view),
                                     seconds=time.perf_counter() - t0, requested_at=job.requested_at,
                                     compare=compare, compare_value=out.get(compare) if compare else None))
        return reports, values

    def _preview_first(self, job: Job, compare: str | None, token: CancelToken, t0: float) -> None:
        """Zoomed in to 1:1 on a big image that changed: show it at the fitted view's display
        resolution first (tens of ms; the full one takes seconds at 8K). Why else: the viewer then
        lets go of the superseded full-size image before the new one is made (its cache entry is
        dropped here, and the full job waits until the UI thread has let go of the old pixels), so
        two full-size results are never alive together, however the threads are scheduled."""
        g, nid = job.graph, job.view
        old = self.display.full_key(nid)
        if old is None or job.zoom is None:
            return
        try:
            key = self.engine.plan(g, [nid]).keys[nid]
        except NodeiblError:
            return  # the full evaluation reports it
        if key == old:
            return
        pixels = self.display.full_pixels(nid)
        self.display.supersede(g, nid, key)
        fitted = resolution.Zoom(0.0, job.zoom.view, (0, 0))
        s = self.display.get(g, nid, fitted, token, {})
        if s is not None:
            shown = threading.Event()
            self.resultReady.emit(Result(job.generation, "view", {}, nid, s.value, proxy=s.full, display=True,
                                         scalable=True, seconds=time.perf_counter() - t0,
                                         requested_at=job.requested_at, compare=compare, shown=shown))
            if pixels is not None and old not in self.engine.memory:  # (kept: another node uses it)
                self._await_release(pixels, shown, token)

    def _await_release(self, pixels: weakref.ref, shown: threading.Event, token: CancelToken) -> None:
        """Wait until the old full-size array is freed: the window sets `shown` once the viewer shows
        the display-resolution result just sent, which lets go of the old image. Why: the worker
        started the full job before the UI thread got there, so old and new were alive together
        (3.8x the 8K probe instead of 2.9x in a quiet run). Stops early when cancelled, when the
        array outlives `shown` and a collection (someone else holds it: waiting would not help), and
        after RELEASE_WAIT_S (no window listening)."""
        arr = pixels()
        if arr is None:
            return
        freed = threading.Event()
        watch = weakref.finalize(arr, freed.set)
        del arr
        deadline = time.perf_counter() + RELEASE_WAIT_S
        while not freed.wait(0.005) and not token.cancelled and time.perf_counter() < deadline:
            if shown.is_set():
                gc.collect()  # held only by a reference cycle: free it now
                break
        watch.detach()

    def _drop_superseded(self, job: Job, reports: dict[str, NodeReport]) -> None:
        """During a drag, each move's result replaces the previous move's in the memory cache (the
        result from before the drag stays, for undo). Why: at 8K every move's 384 MiB result stayed
        cached (up to the 2 GiB bound), 7.6x the probe in all."""
        if not job.drag:
            self._drag_keys.clear()
            return
        for nid, rep in reports.items():
            if rep.status != "computed":
                continue
            prev = self._drag_keys.get(nid)
            if prev is not None and prev != rep.key:
                self.engine.memory.discard(prev)
            self._drag_keys[nid] = rep.key

    def _plan_job(self, job: Job) -> None:
        """How many nodes the whole job runs (its phases together), so the overall progress goes once
        from 0 to 1 instead of once per engine call."""
        g = job.graph
        self._job_total = self._job_done = 0
        if job.drag:
            return
        targets = [n for n in (job.view, job.compare) if n in g.nodes]
        targets += [n for n, node in g.nodes.items() if n not in targets and node.cls.cacheable]
        try:
            self._job_total = len(self.engine.pending(g, targets))
        except NodeiblError:
            self._job_total = 0

    def _evaluate(self, job: Job, targets: list[str], token: CancelToken) -> Any:
        """One engine call; a graph-level error (cycle...) is reported as a result and gives None."""
        self._node_index: dict[str, int] = {}
        try:
            return self.engine.evaluate(job.graph, targets, cancel=token, progress=self._progress)
        except Cancelled:
            raise
        except NodeiblError as exc:
            self.resultReady.emit(Result(job.generation, "all", {}, error=str(exc), requested_at=job.requested_at))
            return None
        finally:
            self._job_done += self.engine.run_count

    def _thumbnails(self, graph: Graph, reports: dict[str, NodeReport], values: dict[str, Any],
                    token: CancelToken) -> dict[str, Any]:
        """A thumbnail for every node with a result (None = clear it), each made once per cache key:
        the scene shows them whether its items are new (a graph opened on cached results, a node
        restored by undo) or not."""
        out: dict[str, Any] = {}
        for nid, rep in reports.items():
            outs = values.get(nid)
            if rep.status not in ("computed", "cached") or not outs:
                if rep.status in ("error", "blocked"):
                    self._thumbs.pop(nid, None)
                    out[nid] = None
                elif nid in self._thumbs and self._thumbs[nid][0] == rep.key:
                    out[nid] = self._thumbs[nid][1]  # cached, represented by a descendant
                continue
            old = self._thumbs.get(nid)
            if old is None or old[0] != rep.key:
                token.check()
                self._thumbs[nid] = (rep.key, preview.thumbnail(graph.nodes[nid].cls.first_output(outs)))
            out[nid] = self._thumbs[nid][1]
        return out

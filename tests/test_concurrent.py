"""The engine's concurrent mode (Engine(jobs=N), `run --jobs N`, nodeibl.dispatch): the same values and
reports as a serial run, threadsafe nodes overlapping on workers and the rest on the calling thread,
errors attributed per branch, cancellation, and the memory-limit fallback to one node at a time."""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from nodeibl.context import CancelToken
from nodeibl.datatypes import Image
from nodeibl.dispatch import Task, dispatch
from nodeibl.errors import Cancelled
from nodeibl.graph import Graph
from nodeibl.params import Bool, Float
from nodeibl.registry import BUILTINS, Input, NodeType, Output
from nodeibl.scheduler import Engine

ROOT = Path(__file__).resolve().parents[1]
PROBE = ROOT / "graphs" / "probes" / "uffizi.hdr"

ACTIVE = {"now": 0, "max": 0}
THREADS: dict[str, str] = {}
_lock = threading.Lock()
BARRIER: list[threading.Barrier] = []


class ConcSource(NodeType):
    type_name = "ConcSource"
    threadsafe = True
    outputs = (Output("image", "image"),)
    params = (Float("value", 1.0, "pixel value"),)

    def compute(self, ctx, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        THREADS[ctx.node_id] = threading.current_thread().name
        return {"image": Image(np.full((2, 2, 3), params["value"], np.float32))}


class ConcWork(NodeType):
    """Threadsafe: sleeps `seconds` in small steps (a cancellation point each), counting how many run
    at once; `meet` waits for a second one at a barrier; `fail` raises; peak_bytes = `peak` GiB."""

    type_name = "ConcWork"
    threadsafe = True
    inputs = (Input("a", "image"),)
    outputs = (Output("image", "image"),)
    params = (Float("offset", 1.0, "added"), Float("seconds", 0.0, "work time", max=10.0),
              Bool("meet", False, "wait for a second ConcWork at the barrier"), Bool("fail", False, "raise"),
              Float("peak", 0.0, "planned peak, GiB", max=1e6))

    @staticmethod
    def peak_bytes(params: dict[str, Any], inputs: dict[str, Any]) -> int:
        return int(params["peak"] * 2**30)

    def compute(self, ctx, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        THREADS[ctx.node_id] = threading.current_thread().name
        with _lock:
            ACTIVE["now"] += 1
            ACTIVE["max"] = max(ACTIVE["max"], ACTIVE["now"])
        try:
            if params["meet"]:
                BARRIER[0].wait()
            steps = max(1, int(params["seconds"] / 0.01))
            for i in range(steps):
                ctx.progress(i / steps, "working")
                time.sleep(params["seconds"] / steps)
            if params["fail"]:
                raise ValueError("asked to fail")
            return {"image": Image(inputs["a"].pixels + np.float32(params["offset"]))}
        finally:
            with _lock:
                ACTIVE["now"] -= 1


class ConcMain(NodeType):
    """Not threadsafe (like every GL node): must run on the thread that called evaluate."""

    type_name = "ConcMain"
    inputs = (Input("a", "image"), Input("b", "image", optional=True))
    outputs = (Output("image", "image"),)

    def compute(self, ctx, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        THREADS[ctx.node_id] = threading.current_thread().name
        px = inputs["a"].pixels * 2
        if inputs["b"] is not None:
            px = px + inputs["b"].pixels
        return {"image": Image(px)}


REG = BUILTINS.extended(ConcSource, ConcWork, ConcMain)


@pytest.fixture(autouse=True)
def _reset():
    ACTIVE.update(now=0, max=0)
    THREADS.clear()
    BARRIER[:] = [threading.Barrier(2, timeout=10)]


def diamond(left: dict | None = None, right: dict | None = None) -> Graph:
    """src -> (left, right) -> join: two branches that only need the source."""
    g = Graph(registry=REG)
    g.add_node("ConcSource", "src", {"value": 1.0})
    g.add_node("ConcWork", "left", {"offset": 1.0, **(left or {})})
    g.add_node("ConcWork", "right", {"offset": 10.0, **(right or {})})
    g.add_node("ConcMain", "join")
    g.connect("src", "image", "left", "a")
    g.connect("src", "image", "right", "a")
    g.connect("left", "image", "join", "a")
    g.connect("right", "image", "join", "b")
    g.output = "join"
    return g


def test_branches_overlap_on_workers_and_the_rest_stays_on_the_calling_thread():
    g = diamond({"meet": True, "seconds": 0.05}, {"meet": True, "seconds": 0.05})
    ev = Engine(jobs=2).evaluate(g)  # serially the barrier would time out: both must run at once
    assert ev.ok, ev.errors()
    assert ACTIVE["max"] == 2
    assert np.all(ev.output("join").pixels == (1 + 1) * 2 + (1 + 10))
    me = threading.current_thread().name
    assert THREADS["join"] == me
    assert THREADS["left"] != me and THREADS["right"] != me
    assert list(ev.reports) == ["src", "left", "right", "join"]  # plan order, not finishing order


def test_jobs_1_runs_one_node_at_a_time_on_the_calling_thread():
    g = diamond({"seconds": 0.03}, {"seconds": 0.03})
    ev = Engine(jobs=1).evaluate(g)
    assert ev.ok and ACTIVE["max"] == 1
    assert set(THREADS.values()) == {threading.current_thread().name}


def test_planned_peaks_over_the_memory_limit_run_one_at_a_time():
    # each fits the 1 GiB limit alone (the per-node peak check passes), together they would not
    g = diamond({"seconds": 0.05, "peak": 0.6}, {"seconds": 0.05, "peak": 0.6})
    ev = Engine(jobs=2, memory_limit=2**30).evaluate(g)
    assert ev.ok, ev.errors()
    assert ACTIVE["max"] == 1
    assert np.all(ev.output("join").pixels == 15.0)
    ACTIVE.update(now=0, max=0)
    BARRIER[:] = [threading.Barrier(2, timeout=10)]
    g = diamond({"seconds": 0.05, "peak": 0.4, "meet": True}, {"seconds": 0.05, "peak": 0.4, "meet": True})
    assert Engine(jobs=2, memory_limit=2**30).evaluate(g).ok and ACTIVE["max"] == 2  # 0.8 GiB fits


def test_an_error_in_one_branch_names_its_node_and_the_other_branch_completes():
    g = diamond({"fail": True}, {"seconds": 0.1})
    g.output = None
    ev = Engine(jobs=2).evaluate(g, ["join", "right"])
    assert not ev.ok
    assert ev.reports["left"].status == "error"
    assert "node 'left' (ConcWork): asked to fail" in ev.reports["left"].error
    assert ev.reports["right"].status == "computed"
    assert np.all(ev.output("right").pixels == 11.0)
    assert ev.reports["join"].status == "blocked" and "'left'" in ev.reports["join"].error
    serial = Engine(jobs=1).evaluate(g, ["join", "right"])
    assert {n: r.status for n, r in serial.reports.items()} == {n: r.status for n, r in ev.reports.items()}


def test_cancel_stops_every_running_branch_and_returns_nothing():
    g = diamond({"seconds": 5.0}, {"seconds": 5.0})
    token = CancelToken()
    timer = threading.Timer(0.2, token.cancel)
    timer.start()
    t = time.perf_counter()
    with pytest.raises(Cancelled):
        Engine(jobs=2).evaluate(g, cancel=token)
    assert time.perf_counter() - t < 3.0
    assert ACTIVE["now"] == 0  # both workers stopped before evaluate returned
    assert "join" not in THREADS


def test_progress_is_monotonic_enough_and_ends_at_one():
    seen: list[float] = []
    ev = Engine(jobs=2).evaluate(diamond({"seconds": 0.05}, {"seconds": 0.05}),
                                 progress=lambda nid, f, msg: seen.append(f))
    assert ev.ok and seen[-1] == 1.0
    assert all(0.0 <= f <= 1.0 for f in seen)


def test_dispatch_keeps_dependencies_and_priority():
    log: list[str] = []
    tasks = [Task("a"), Task("b", {"a"}), Task("c", {"a"}, threadsafe=True), Task("d", {"b", "c"})]
    dispatch(tasks, lambda tid: tid, lambda tid, res: log.append(res), lambda tid: 0, 2, 1 << 30, CancelToken())
    assert log[0] == "a" and log[-1] == "d" and sorted(log) == ["a", "b", "c", "d"]


def test_dispatch_reraises_a_task_exception_after_the_others_stop():
    def compute(tid: str) -> str:
        if tid == "bad":
            raise RuntimeError("boom")
        time.sleep(0.05)
        return tid

    with pytest.raises(RuntimeError, match="boom"):
        dispatch([Task("ok", threadsafe=True), Task("bad", threadsafe=True)], compute,
                 lambda tid, res: None, lambda tid: 0, 2, 1 << 30, CancelToken())


def probe_graph() -> Graph:
    g = Graph(registry=REG)
    g.add_node("HDRLoad", "load", {"path": str(PROBE)})
    g.add_node("CrossToCube", "cube", {"layout": "latlong", "size": 32, "filter": "auto"})
    g.add_node("MedianCut", "lights", {"count": 8})
    g.add_node("DiffuseConvolve", "irr", {"method": "sh9", "size": 8})
    g.connect("load", "image", "cube", "image")
    g.connect("load", "image", "lights", "image")
    g.connect("cube", "cube", "irr", "cube")
    return g


def test_real_nodes_give_the_same_values_and_reports_as_a_serial_run():
    targets = ["irr", "lights"]
    a = Engine(jobs=1).evaluate(probe_graph(), targets)
    b = Engine(jobs=2).evaluate(probe_graph(), targets)
    assert a.ok and b.ok
    assert list(a.reports) == list(b.reports)
    assert {n: (r.status, r.key, r.bytes) for n, r in a.reports.items()} == \
        {n: (r.status, r.key, r.bytes) for n, r in b.reports.items()}
    assert np.array_equal(a.output("irr").faces, b.output("irr").faces)
    la, lb = a.output("lights"), b.output("lights")
    assert np.array_equal(la.directions, lb.directions) and np.array_equal(la.colors, lb.colors)


def test_cli_jobs_option(tmp_path, capsys):
    from nodeibl.cli import main

    path = tmp_path / "g.json"
    g = probe_graph()
    g.output = "irr"
    g.save(path)
    assert main(["run", str(path), "--jobs", "0"], registry=REG) == 2
    assert "--jobs" in capsys.readouterr().err
    for jobs in ("1", "2"):
        assert main(["run", str(path), "--jobs", jobs, "--timings"], registry=REG) == 0
        out = capsys.readouterr().out
        assert "lights" not in out and "irr" in out and "computed" in out


def test_concurrent_runs_use_one_blas_thread_and_restore_it():
    from nodeibl.blas import blas_threads, single_blas_thread

    before = blas_threads()
    if before is None:
        pytest.skip("numpy's BLAS is not an OpenBLAS found in /proc/self/maps")
    seen: list[int | None] = []  # BLAS threads whenever a node reports progress (on its own thread)
    ev = Engine(jobs=2).evaluate(diamond({"seconds": 0.03}, {"seconds": 0.03}),
                                 progress=lambda nid, f, msg: nid and seen.append(blas_threads()))
    assert ev.ok and seen and set(seen) == {1}
    assert blas_threads() == before
    with single_blas_thread():
        with single_blas_thread():
            assert blas_threads() == 1
        assert blas_threads() == 1
    assert blas_threads() == before

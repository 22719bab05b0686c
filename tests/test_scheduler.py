"""Scheduler and caches: what runs, what is cached, errors, cancellation, progress, mute."""

from __future__ import annotations

import os
import threading

import numpy as np
import pytest

from nodeibl.cache import DiskCache, MemoryCache
from nodeibl.context import CancelToken
from nodeibl.datatypes import Cube, Image, Lights
from nodeibl.errors import Cancelled
from nodeibl.graph import Graph
from nodeibl.scheduler import Engine
from tests._engine_nodes import CALLS, REGISTRY


@pytest.fixture(autouse=True)
def _reset_calls():
    CALLS.clear()


def chain(n: int = 3) -> Graph:
    g = Graph(registry=REGISTRY)
    g.add_node("TestSource", "n0", {"value": 1.0})
    for i in range(1, n):
        g.add_node("TestAdd", f"n{i}", {"offset": 1.0})
        g.connect(f"n{i - 1}", "image", f"n{i}", "a")
    g.output = f"n{n - 1}"
    return g


def test_values_and_reports():
    g = chain(3)
    ev = Engine().evaluate(g)
    assert ev.ok
    assert np.all(ev.output("n2").pixels == 3.0)
    assert {r.status for r in ev.reports.values()} == {"computed"}
    assert ev.reports["n2"].bytes == 2 * 2 * 3 * 4
    assert ev.reports["n2"].stats == {"mean": 3.0}
    assert set(ev.report_json()["nodes"]) == {"n0", "n1", "n2"}


def test_only_ancestors_of_target_run():
    g = chain(3)
    g.add_node("TestSource", "unrelated")
    Engine().evaluate(g, "n1")
    assert CALLS == {"n0": 1, "n1": 1}


def test_changing_last_param_runs_only_that_node_and_changing_back_hits():
    g, eng = chain(4), Engine()
    eng.evaluate(g)
    CALLS.clear()
    g.set_param("n3", "offset", 5.0)
    ev = eng.evaluate(g)
    assert CALLS == {"n3": 1}
    assert np.all(ev.output("n3").pixels == 8.0)
    assert [ev.reports[n].status for n in ("n0", "n1", "n2", "n3")] == ["cached", "cached", "cached", "computed"]
    CALLS.clear()
    g.set_param("n3", "offset", 1.0)
    ev = eng.evaluate(g)
    assert CALLS == {} and ev.reports["n3"].status == "cached"
    assert np.all(ev.output("n3").pixels == 4.0)


def test_upstream_change_recomputes_downstream_only_where_needed():
    g, eng = chain(3), Engine()
    eng.evaluate(g)
    CALLS.clear()
    g.set_param("n0", "value", 10.0)
    eng.evaluate(g)
    assert CALLS == {"n0": 1, "n1": 1, "n2": 1}


def test_file_digest_is_part_of_the_key(tmp_path):
    f = tmp_path / "data.bin"
    f.write_bytes(b"one")
    g = Graph(tmp_path, registry=REGISTRY)
    g.add_node("TestSource", "s", {"path": "data.bin"})
    eng = Engine()
    eng.evaluate(g, "s")
    eng.evaluate(g, "s")
    assert CALLS["s"] == 1
    f.write_bytes(b"three")  # size changes, so the digest does even within one mtime tick
    os.utime(f, ns=(f.stat().st_atime_ns, f.stat().st_mtime_ns + 10**9))
    eng.evaluate(g, "s")
    assert CALLS["s"] == 2


def test_disk_cache_reused_by_a_new_engine(tmp_path):
    g = chain(3)
    Engine(cache_dir=str(tmp_path / "c")).evaluate(g)
    CALLS.clear()
    ev = Engine(cache_dir=str(tmp_path / "c")).evaluate(g)
    assert CALLS == {}
    assert np.all(ev.output("n2").pixels == 3.0)
    assert not list((tmp_path / "c").rglob("*.pkl"))


def test_disk_cache_round_trips_every_value_type_without_pickle(tmp_path):
    dc = DiskCache(tmp_path)
    cube = Cube(np.random.rand(6, 4, 4, 3), mips=(np.random.rand(6, 2, 2, 3),), roughness=(0.0, 0.5))
    lights = Lights(np.eye(3), np.ones((3, 3)))
    dc.put("k" * 64, {"cube": cube, "lights": lights, "img": Image(np.ones((3, 5, 4)), {"path": "x"})})
    back = dc.get("k" * 64)
    assert np.array_equal(back["cube"].faces, cube.faces) and back["cube"].roughness == (0.0, 0.5)
    assert np.array_equal(back["cube"].mips[0], cube.mips[0])
    assert np.array_equal(back["lights"].directions, lights.directions)
    assert back["img"].meta == {"path": "x"} and back["img"].channels == 4


def test_corrupt_disk_entry_is_a_miss(tmp_path):
    dc = DiskCache(tmp_path)
    dc.put("a" * 64, {"img": Image(np.ones((2, 2, 3)))})
    npz = tmp_path / "aa" / ("a" * 64 + ".npz")
    for junk in (b"garbage", b"", b"PK\x03\x04truncated zip"):
        npz.write_bytes(junk)
        assert dc.get("a" * 64) is None


def test_memory_cache_is_lru_bounded_in_bytes():
    mc = MemoryCache(max_bytes=100)
    small = {"v": Image(np.ones((1, 2, 3)))}  # 24 bytes
    for k in "abcd":
        mc.put(k, small)
    assert len(mc) == 4 and mc.nbytes == 96
    mc.get("a")
    mc.put("e", small)  # evicts the least recently used: b
    assert "b" not in mc and "a" in mc and mc.nbytes <= 100
    mc.put("huge", {"v": Image(np.ones((10, 10, 3)))})
    assert "huge" not in mc


def test_error_is_attributed_and_blocks_only_dependents():
    g = Graph(registry=REGISTRY)
    g.add_node("TestSource", "s")
    g.add_node("TestAdd", "bad", {"fail": True})
    g.add_node("TestAdd", "after")
    g.add_node("TestAdd", "ok")
    g.connect("s", "image", "bad", "a")
    g.connect("bad", "image", "after", "a")
    g.connect("s", "image", "ok", "a")
    ev = Engine().evaluate(g, ["after", "ok"])
    assert ev.reports["bad"].status == "error"
    assert ev.reports["bad"].error == "node 'bad' (TestAdd): asked to fail"
    assert ev.reports["after"].status == "blocked" and "'bad'" in ev.reports["after"].error
    assert ev.reports["ok"].status == "computed" and np.all(ev.output("ok").pixels == 1.0)
    assert not ev.ok


def test_missing_required_input_is_a_node_error():
    g = Graph(registry=REGISTRY)
    g.add_node("TestAdd", "a")
    ev = Engine().evaluate(g, "a")
    assert ev.reports["a"].status == "error" and "input 'a' is not connected" in ev.reports["a"].error


def test_multi_input_keeps_edge_order_and_accepts_none():
    g = Graph(registry=REGISTRY)
    g.add_node("TestSum", "sum")
    assert np.all(Engine().evaluate(g, "sum").output("sum").pixels == 0)
    for i, v in enumerate([1.0, 2.0, 4.0]):
        g.add_node("TestSource", f"s{i}", {"value": v})
        g.connect(f"s{i}", "image", "sum", "images")
    assert np.all(Engine().evaluate(g, "sum").output("sum").pixels == 7.0)


def test_mute_passes_input_through():
    g = chain(3)
    g.nodes["n1"].mute = True
    ev = Engine().evaluate(g)
    assert np.all(ev.output("n2").pixels == 2.0)
    assert "n1" not in CALLS


def test_cancellation_between_and_inside_nodes():
    g = chain(2)
    g.add_node("TestSlow", "slow")
    g.connect("n1", "image", "slow", "a")
    token = CancelToken()
    seen = []

    def progress(node_id, fraction, message):
        seen.append((node_id, fraction))
        if node_id == "slow" and fraction > 0.7:
            token.cancel()

    eng = Engine()
    with pytest.raises(Cancelled):
        eng.evaluate(g, "slow", cancel=token, progress=progress)
    assert CALLS["slow"] == 1
    fractions = [f for _, f in seen]
    assert fractions == sorted(fractions) and fractions[-1] > 0.7
    CALLS.clear()
    ev = eng.evaluate(g, "slow")  # upstream work survived the cancelled run
    assert CALLS == {"slow": 1} and ev.reports["n1"].status == "cached"


def test_cancel_from_another_thread_before_start():
    token = CancelToken()
    t = threading.Thread(target=token.cancel)
    t.start()
    t.join()
    with pytest.raises(Cancelled):
        Engine().evaluate(chain(2), cancel=token)


def test_save_node_always_runs(tmp_path):
    g = Graph(tmp_path, registry=REGISTRY)
    g.add_node("Constant", "c", {"width": 4, "height": 2})
    g.add_node("Save", "save", {"path": "out.exr"})
    g.connect("c", "image", "save", "image")
    eng = Engine()
    eng.evaluate(g, "save")
    (tmp_path / "out.exr").unlink()
    ev = eng.evaluate(g, "save")
    assert (tmp_path / "out.exr").exists()
    assert ev.reports["c"].status == "cached" and ev.reports["save"].status == "computed"

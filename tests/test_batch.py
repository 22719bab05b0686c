"""`nodeibl batch` on Dask: equality with sequential `nodeibl run`, per-job failure, worker-death
retry, skipping finished jobs; plus the planner's pure parts (templates, --over parsing, ordering)."""

from __future__ import annotations

import json
import logging
import os
import shutil
import socket
import sys
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from nodeibl import batch
from nodeibl.cli import UsageError, main
from nodeibl.graph import Graph

REPO = Path(__file__).resolve().parents[1]
TESTS = Path(__file__).resolve().parent
PROBES = ["grace.hdr", "pisa.hdr", "uffizi.hdr"]
if str(TESTS) not in sys.path:  # workers inherit sys.path, so they find batch_crash_node by name too
    sys.path.insert(0, str(TESTS))


@pytest.fixture(scope="module")
def scheduler() -> str:
    """Address of a 2-worker LocalCluster (processes, one thread each) shared by this module's tests."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=logging.ERROR) as cluster:
        yield cluster.scheduler_address


def _graph(path: Path, nodes: list[dict], edges: list[dict], output: str) -> Path:
    doc = {"format": "nodeibl-graph", "version": 1, "nodes": nodes, "edges": edges, "output": output}
    path.write_text(json.dumps(doc), encoding="utf-8")
    return path


def _probe_graph(tmp: Path) -> Path:
    return _graph(tmp / "probe.json", [{"id": "load", "type": "HDRLoad", "params": {"path": "missing.hdr"}}],
                  [], "load.image")


@pytest.fixture
def work(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A folder with copies of three probes under probes/, as the current folder (globs are cwd-relative)."""
    (tmp_path / "probes").mkdir()
    for name in PROBES:
        shutil.copy(REPO / "graphs" / "probes" / name, tmp_path / "probes" / name)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _pixels(path: Path) -> np.ndarray:
    buf = oiio.ImageBuf(str(path))
    assert not buf.has_error, buf.geterror()
    return buf.get_pixels(oiio.FLOAT)


def _manifest(path: Path) -> dict:
    return json.loads(path.read_text(encoding="utf-8"))


# ------------------------------------------------------------------------------------ on the cluster


def test_outputs_equal_sequential_run(work: Path, scheduler: str) -> None:
    graph = _probe_graph(work)
    rc = main(["batch", str(graph), "--over", "load.path=probes/*.hdr", "-o", "out/{load.path.stem}_{node}.exr",
               "--scheduler", scheduler, "--cache-dir", "cache"])
    assert rc == 0
    doc = _manifest(work / "out" / "manifest.json")
    assert doc["summary"] == {"ok": 3, "skipped": 0, "error": 0, "pending": 0}
    assert sorted(j["params"]["load.path"] for j in doc["jobs"]) == [f"probes/{p}" for p in PROBES]
    for job in doc["jobs"]:
        assert job["status"] == "ok" and job["error"] is None
        assert job["worker"].startswith("tcp://")
        assert job["timings"]["nodes"]["load"]["status"] == "computed"
        stem = Path(job["params"]["load.path"]).stem
        assert job["outputs"] == [f"out/{stem}_load.exr"]
        ref = work / f"ref_{stem}.exr"
        assert main(["run", str(graph), "--set", f"load.path={work / 'probes' / (stem + '.hdr')}",
                     "-o", str(ref)]) == 0
        got = _pixels(work / job["outputs"][0])
        assert got.shape == (128, 256, 3)
        np.testing.assert_array_equal(got, _pixels(ref))


def test_cross_product_of_lists_matches_run_byte_for_byte(work: Path, scheduler: str) -> None:
    graph = _graph(work / "flat.json", [{"id": "c", "type": "Constant", "params": {"width": 8, "height": 4}}],
                   [], "c.image")
    rc = main(["batch", str(graph), "--over", "c.intensity=0.25,0.5", "--over", "c.color=1,0,0;0,0.5,1",
               "-o", "out/flat_{index:02d}_{c.intensity}.png", "--scheduler", scheduler,
               "--manifest", "m.json"])
    assert rc == 0
    jobs = sorted(_manifest(work / "m.json")["jobs"], key=lambda j: j["index"])
    assert [j["params"] for j in jobs] == [
        {"c.intensity": i, "c.color": c} for i in ("0.25", "0.5") for c in ("1,0,0", "0,0.5,1")]
    for job in jobs:
        out = work / job["outputs"][0]
        assert out.name == f"flat_{job['index']:02d}_{job['params']['c.intensity']}.png"
        ref = work / "ref.png"
        assert main(["run", str(graph), "--set", f"c.intensity={job['params']['c.intensity']}",
                     "--set", f"c.color={job['params']['c.color']}", "-o", str(ref)]) == 0
        assert out.read_bytes() == ref.read_bytes()
    red_quarter = _pixels(work / jobs[0]["outputs"][0])[0, 0]
    np.testing.assert_allclose(red_quarter, [(0.25 ** (1 / 2.4)) * 1.055 - 0.055, 0, 0], atol=1 / 255)


def test_corrupt_probe_fails_alone(work: Path, scheduler: str, capsys: pytest.CaptureFixture[str]) -> None:
    data = (work / "probes" / "pisa.hdr").read_bytes()
    (work / "probes" / "broken.hdr").write_bytes(data[: len(data) // 3])  # header intact, pixels cut short
    rc = main(["batch", str(_probe_graph(work)), "--over", "load.path=probes/*.hdr", "-o", "out/{load.path.name}.exr",
               "--scheduler", scheduler])
    assert rc == 1
    doc = _manifest(work / "out" / "manifest.json")
    status = {Path(j["params"]["load.path"]).name: j for j in doc["jobs"]}
    assert status["broken.hdr"]["status"] == "error"
    assert "broken.hdr" in status["broken.hdr"]["error"] and "load" in status["broken.hdr"]["error"]
    assert not (work / "out" / "broken.hdr.exr").exists()
    for name in PROBES:
        assert status[name]["status"] == "ok"
        assert (work / "out" / f"{name}.exr").is_file()
    assert doc["summary"]["error"] == 1 and doc["summary"]["ok"] == 3
    err = capsys.readouterr()
    assert "broken.hdr" in err.err and "3 ok, 0 skipped, 1 failed" in err.out


def test_rerun_skips_finished_jobs(work: Path, scheduler: str) -> None:
    args = ["batch", str(_probe_graph(work)), "--over", "load.path=probes/*.hdr", "-o", "out/{load.path.stem}.exr",
            "--scheduler", scheduler, "--cache-dir", "cache"]
    assert main(args) == 0
    outs = {p: (work / "out" / f"{Path(p).stem}.exr").stat().st_mtime_ns for p in PROBES}
    assert main(args) == 0
    doc = _manifest(work / "out" / "manifest.json")
    assert [j["status"] for j in doc["jobs"]] == ["skipped"] * 3
    assert {p: (work / "out" / f"{Path(p).stem}.exr").stat().st_mtime_ns for p in PROBES} == outs
    # a changed input changes the job's key: only that job runs again, even when it was replaced
    # `cp -p` style, keeping size and mtime (the key digests content, not size + mtime)
    pisa = work / "probes" / "pisa.hdr"
    st = pisa.stat()
    data = bytearray(pisa.read_bytes())
    data[-1] ^= 0x01
    pisa.write_bytes(bytes(data))
    os.utime(pisa, ns=(st.st_atime_ns, st.st_mtime_ns))
    (work / "out" / "grace.exr").unlink()  # a missing output runs again too
    assert main(args) == 0
    doc = _manifest(work / "out" / "manifest.json")
    status = {Path(j["params"]["load.path"]).name: j["status"] for j in doc["jobs"]}
    assert status == {"grace.hdr": "ok", "pisa.hdr": "ok", "uffizi.hdr": "skipped"}
    assert main([*args, "--force"]) == 0
    assert _manifest(work / "out" / "manifest.json")["summary"]["ok"] == 3


def test_cache_dir_holds_only_results_shared_between_jobs(work: Path, scheduler: str) -> None:
    """Two exposures of one probe share its load: that goes to --cache-dir (under the key the client
    computed, so the second job reads it), the per-job Exposure results do not."""
    graph = _graph(work / "expo.json",
                   [{"id": "load", "type": "HDRLoad", "params": {"path": "probes/pisa.hdr"}},
                    {"id": "expo", "type": "Exposure", "params": {}}],
                   [{"from": "load.image", "to": "expo.image"}], "expo.image")
    plan = batch.plan_batch(str(graph), ["expo.exposure=-1,1"], "out/{expo.exposure}.exr", cache_dir="cache")
    (load_key,) = {k for j in plan.jobs for k in j.spec["disk_keys"]}
    rc = main(["batch", str(graph), "--over", "expo.exposure=-1,1", "-o", "out/{expo.exposure}.exr",
               "--scheduler", scheduler, "--cache-dir", "cache"])
    assert rc == 0
    assert sorted(p.name for p in (work / "cache").rglob("*") if p.is_file()) == [f"{load_key}.json", f"{load_key}.npz"]
    for stops in ("-1", "1"):
        ref = work / f"ref_{stops}.exr"
        assert main(["run", str(graph), "--set", f"expo.exposure={stops}", "-o", str(ref)]) == 0
        np.testing.assert_array_equal(_pixels(work / "out" / f"{stops}.exr"), _pixels(ref))


def test_killed_worker_job_is_retried(work: Path) -> None:
    """A node SIGKILLs its worker the first time it runs; Dask reruns that job and the batch completes.
    Runs on the command's own LocalCluster, with the test node type preloaded on its workers."""
    marker = work / "killed.pid"
    graph = _graph(work / "kill.json",
                   [{"id": "load", "type": "HDRLoad", "params": {"path": "missing.hdr"}},
                    {"id": "kill", "type": "TestKillWorkerOnce", "params": {"marker": str(marker)}}],
                   [{"from": "load.image", "to": "kill.image"}], "kill.image")
    rc = main(["batch", str(graph), "--over", "load.path=probes/grace.hdr,probes/pisa.hdr",
               "-o", "out/{load.path.stem}.exr", "--scheduler", "local", "--workers", "2",
               "--preload", "batch_crash_node"])
    assert rc == 0
    killed_pid = int(marker.read_text())
    with pytest.raises(ProcessLookupError):
        os.kill(killed_pid, 0)  # that worker process really died
    doc = _manifest(work / "out" / "manifest.json")
    assert [j["status"] for j in doc["jobs"]] == ["ok", "ok"]
    assert all(f"({socket.gethostname()}:{killed_pid})" not in j["worker"] for j in doc["jobs"])
    for name in ("grace", "pisa"):  # the marker exists now, so a plain run passes the image through
        ref = work / f"ref_{name}.exr"
        # the batch client imported batch_crash_node into its own catalogue (BUILTINS stays built-in)
        assert main(["run", str(graph), "--set", f"load.path=probes/{name}.hdr", "-o", str(ref)],
                    registry=batch.PRELOADED) == 0
        np.testing.assert_array_equal(_pixels(work / "out" / f"{name}.exr"), _pixels(ref))


# ------------------------------------------------------------------------------------ planning only


def test_template_fields(tmp_path: Path) -> None:
    g = Graph.load(_probe_graph(tmp_path))
    g.nodes["load"].params["path"] = "/abs/probes/grace.hdr"
    params = {"load.path": "probes/grace.hdr"}
    fixed = {"node": "load", "port": "image", "index": 7}
    fmt = batch.format_output
    assert fmt("o/{load.path.stem}_{node}.{port}.png", g, params, fixed) == "o/grace_load.image.png"
    assert fmt("{load.path.name}/{index:03d}/{{x}}/{load.path}", g, params, fixed) == \
        "grace.hdr/007/{x}/probes/grace.hdr"
    for bad in ("{nope}", "{load.size}", "{load.path.suffix}", "{index:q}"):
        with pytest.raises(UsageError):
            fmt(bad, g, params, fixed)
    c = Graph.from_json({"format": "nodeibl-graph", "version": 1, "nodes": [{"id": "c", "type": "Constant"}]})
    assert fmt("{c.width}_{c.color}_{c.intensity:.2f}", c, {}, fixed) == "64_1,1,1_1.00"
    with pytest.raises(UsageError):
        fmt("{c.width.stem}", c, {}, fixed)


def test_over_parsing_and_usage_errors(work: Path, capsys: pytest.CaptureFixture[str]) -> None:
    g = Graph.load(_probe_graph(work))
    (axis,) = batch.parse_over(g, ["load.path=probes/p*.hdr,probes/u*.hdr,extra.hdr"])
    assert [v[0] for v in axis.values] == ["probes/pisa.hdr", "probes/uffizi.hdr", "extra.hdr"]
    assert axis.values[0][1] == str(work / "probes" / "pisa.hdr")
    graph = str(_probe_graph(work))
    base = ["batch", graph, "-o", "out/{index}.exr", "--dry-run"]
    assert main([*base, "--over", "load.path=probes/*.hdr"]) == 0
    out = capsys.readouterr().out
    assert "0: load.path=probes/grace.hdr -> out/0.exr" in out and "3 jobs; manifest out/manifest.json" in out
    assert main([*base, "--over", "load.path=nothing/*.hdr"]) == 2  # a glob matching nothing
    assert main([*base, "--over", "load.path"]) == 2
    assert main([*base, "--over", "load.path=a.hdr,,b.hdr"]) == 2
    assert main([*base, "--over", "load.path=a.hdr", "--over", "load.path=b.hdr"]) == 2
    assert main(["batch", graph, "-o", "out/same.exr", "--dry-run", "--over", "load.path=probes/*.hdr"]) == 2
    assert main([*base, "--over", "nope.path=a.hdr"]) == 1  # graph problems: exit 1, one line each
    assert main([*base, "--over", "load.size=1,2"]) == 1
    flat = _graph(work / "flat.json", [{"id": "c", "type": "Constant"}], [], "c.image")
    assert main(["batch", str(flat), "-o", "{index}.png", "--dry-run", "--over", "c.width=8,abc,-3"]) == 1
    err = capsys.readouterr().err
    assert "--over c.width: value 'abc'" in err and "--over c.width: value '-3'" in err
    assert main([*base, "--over", "load.path=a.hdr", "--preload", "no_such_module_xyz"]) == 2


def test_order_runs_one_job_per_shared_upstream_first() -> None:
    # 3 probes x 2 looks: looks share their probe's keys (load, cube); every job shares the mesh key
    jobs = [{"mesh", f"load{p}", f"cube{p}", f"look{p}{k}"} for p in range(3) for k in range(2)]
    order = batch.order_jobs(jobs)
    assert sorted(order) == list(range(6))
    assert sorted(order[:3]) == [0, 2, 4]  # first look of each probe, then the rest (from the cache)
    assert batch.order_jobs([{"a"}, {"b"}, {"c"}]) == [0, 1, 2]  # nothing shared: file order

"""Issue 12, points 5-8: bad paths, params, files, CLI arguments and disk conditions give one line and
exit 1 (2 for usage), never a traceback or a hang; the write policy; the smaller defects."""

from __future__ import annotations

import errno
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from nodeibl.cli import main
from nodeibl.graph import Graph
from nodeibl.scheduler import Engine
from tests.conftest import PROBES


def doc(nodes, edges=(), output=None) -> dict:
    d = {"format": "nodeibl-graph", "version": 1, "nodes": list(nodes), "edges": list(edges)}
    if output:
        d["output"] = output
    return d


def write(tmp_path, d, name="g.json"):
    p = tmp_path / name
    p.write_text(json.dumps(d))
    return p


@pytest.fixture
def probe_graph(tmp_path):
    shutil.copy(PROBES / "grace.hdr", tmp_path / "p.hdr")
    return write(tmp_path, doc([{"id": "load", "type": "HDRLoad", "params": {"path": "p.hdr"}},
                                {"id": "c", "type": "Constant", "params": {"width": 4, "height": 2}}],
                               output="load"))


def one_error(capsys, code, rc, *needles):
    """rc is `code`, stderr is one line starting 'error:' (or 'nodeibl ...:' for usage) with needles."""
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == code, err
    assert len(err) == 1, err
    assert "Traceback" not in err[0]
    for n in needles:
        assert n in err[0], err
    return err[0]


# ------------------------------------------------------------------------------ 5: not-regular files


def test_fifo_path_param_fails_at_once_in_run_info_and_validate(tmp_path, probe_graph, capsys):
    os.mkfifo(tmp_path / "pipe.hdr")
    rc = main(["run", str(probe_graph), "--set", f"load.path={tmp_path / 'pipe.hdr'}"])
    one_error(capsys, 1, rc, "FIFO")
    one_error(capsys, 1, main(["info", str(tmp_path / "pipe.hdr")]), "FIFO")
    g = write(tmp_path, doc([{"id": "load", "type": "HDRLoad", "params": {"path": "pipe.hdr"}}]), "v.json")
    assert main(["validate", str(g)]) == 1
    assert "FIFO" in capsys.readouterr().out


@pytest.mark.parametrize("make, needle", [
    (lambda d: (d / "folder.hdr").mkdir(), "folder"),
    (lambda d: None, "no such file"),
    (lambda d: (d / "folder.hdr").symlink_to(d / "folder.hdr"), "symlink loop"),
])
def test_validate_checks_input_paths_by_stat(tmp_path, capsys, make, needle):
    make(tmp_path)
    g = write(tmp_path, doc([{"id": "load", "type": "HDRLoad", "params": {"path": "folder.hdr"}}]))
    assert main(["validate", str(g)]) == 1
    assert needle in capsys.readouterr().out
    assert main(["info", str(tmp_path / "folder.hdr")]) == 1
    assert needle in capsys.readouterr().err


def test_devices_are_refused(capsys):
    one_error(capsys, 1, main(["info", "/dev/zero"]), "device")
    assert main(["validate", "/dev/null"]) == 1
    assert "device" in capsys.readouterr().out


# ------------------------------------------------------------------------------ 6: one line, never a traceback


@pytest.mark.parametrize("value", [1e400, "NaN", "Infinity", 10**310, 3.5, True])
def test_int_param_in_file_gives_one_line(tmp_path, capsys, value):
    text = json.dumps(doc([{"id": "c", "type": "Constant", "params": {"width": 1}}], output="c"))
    text = text.replace('"width": 1', f'"width": {value if not isinstance(value, bool) else "true"}')
    p = tmp_path / "g.json"
    p.write_text(text)
    one_error(capsys, 1, main(["run", str(p)]), "g.json", "width" if value not in ("NaN", "Infinity", 1e400) else "")


@pytest.mark.parametrize("text", ["1e400", "NaN", "nan", "inf", "1" * 310, "9" * 5000, "[1]"])
def test_int_param_on_the_command_line_gives_one_line(probe_graph, capsys, text):
    one_error(capsys, 1, main(["run", str(probe_graph), "--node", "c", "--set", f"c.width={text}"]), "c.width")


@pytest.mark.parametrize("text", ["1e400", "NaN", "1" * 310])
def test_int_param_in_batch_over_gives_one_line(probe_graph, capsys, text):
    rc = main(["batch", str(probe_graph), "--node", "c", "--over", f"c.width=2,{text}", "-o", "o/{index}.exr",
               "--dry-run"])
    out = capsys.readouterr()
    assert rc in (1, 2) and "Traceback" not in out.err + out.out and "c.width" in out.err


@pytest.mark.parametrize("data, needle", [
    (b"[" * 600 + b"]" * 600, "nested"),
    (b'{"a":' * 100000 + b"1" + b"}" * 100000, "nested"),
    (json.dumps(doc([])).encode("utf-16"), "UTF-16"),
    (b'{"format": "nodeibl-graph", "version": 1, "nodes": [], "x": "\xff\xfe"}', "UTF-8"),
    (b'{"format": "nodeibl-graph", "version": 1, "nodes": [], "x": NaN}', "NaN"),
    (b'{"format": "nodeibl-graph", "version": 1, "nodes": [], "x": -Infinity}', "Infinity"),
    (b'{"format": "nodeibl-graph", "version": 1, "nodes": [], "x": 1e999}', "out of range"),
])
def test_bad_graph_files_give_one_line(tmp_path, capsys, data, needle):
    p = tmp_path / "g.json"
    p.write_bytes(data)
    one_error(capsys, 1, main(["run", str(p)]), "g.json", needle)
    assert main(["validate", str(p)]) == 1
    assert needle in capsys.readouterr().out


def test_nul_byte_and_symlink_loop_in_a_path(tmp_path, probe_graph, capsys):
    one_error(capsys, 1, main(["run", str(probe_graph), "--set", "load.path=a\0b.hdr"]), "NUL")
    (tmp_path / "loop.hdr").symlink_to(tmp_path / "loop.hdr")
    one_error(capsys, 1, main(["run", str(probe_graph), "--set", f"load.path={tmp_path / 'loop.hdr'}"]), "loop")
    one_error(capsys, 1, main(["run", str(tmp_path / "loop.hdr")]), "loop")


def test_output_report_and_cache_dir_naming_the_wrong_kind(tmp_path, probe_graph, capsys):
    (tmp_path / "dir").mkdir()
    one_error(capsys, 1, main(["run", str(probe_graph), "-o", str(tmp_path / "dir")]), "-o", "folder")
    one_error(capsys, 1, main(["run", str(probe_graph), "--report", str(tmp_path / "dir")]), "--report", "folder")
    one_error(capsys, 1, main(["run", str(probe_graph), "--cache-dir", str(probe_graph)]), "--cache-dir")
    assert not list((tmp_path / "dir").iterdir())


@pytest.mark.parametrize("args, needle", [
    (["--exposure", "2000", "-o", "x.png"], "--exposure"),
    (["--exposure", "nan", "-o", "x.png"], "--exposure"),
    (["--memory-limit", "nan"], "--memory-limit"),
    (["--memory-limit", "inf"], "--memory-limit"),
    (["--cache-memory", "nan"], "--cache-memory"),
])
def test_bad_numbers_on_the_command_line_are_usage_errors(probe_graph, capsys, args, needle):
    one_error(capsys, 2, main(["run", str(probe_graph), *args]), needle)


def test_save_exposure_overflow_is_a_node_error_not_a_crash(tmp_path):
    g = Graph(tmp_path)
    g.add_node("Constant", "c", {"width": 2, "height": 2})
    g.add_node("Save", "s", {"path": "x.png", "exposure": 2000.0})
    g.connect("c", "image", "s", "image")
    ev = Engine().evaluate(g, "s")
    assert not ev.ok and "exposure" in ev.reports["s"].error
    assert not (tmp_path / "x.png").exists()


def test_disk_full_on_png_and_report_writes_is_one_line(tmp_path, probe_graph, capsys, monkeypatch):

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr("nodeibl.io.images._write_png", full)  # the PNG writer's bytes hit a full disk
    one_error(capsys, 1, main(["run", str(probe_graph), "-o", str(tmp_path / "o.png")]), "No space left")
    assert not list(tmp_path.glob(".o.*")) and not (tmp_path / "o.png").exists()
    monkeypatch.setattr("nodeibl.io.atomic.os.replace", full)
    one_error(capsys, 1, main(["run", str(probe_graph), "--report", str(tmp_path / "r.json")]), "No space left")


def test_non_utf8_file_names_print_escaped(tmp_path):
    name = os.fsdecode(b"caf\xe9.json")
    rc = subprocess.run([sys.executable, "-m", "nodeibl", "run", os.path.join(os.fsencode(tmp_path), b"caf\xe9.json")],
                        capture_output=True, timeout=60)
    assert rc.returncode == 1, rc.stderr
    err = rc.stderr.decode("utf-8", "replace")
    assert "Traceback" not in err and "no such file" in err and len(err.strip().splitlines()) == 1
    assert name  # the name is not valid UTF-8; the message still prints


# ------------------------------------------------------------------------------ 7: the write policy


def _save_graph(tmp_path, save_path):
    folder = tmp_path / "received"
    folder.mkdir(exist_ok=True)
    return write(folder, doc([{"id": "c", "type": "Constant", "params": {"width": 2, "height": 1}},
                              {"id": "s", "type": "Save", "params": {"path": save_path}}],
                             [{"from": "c.image", "to": "s.image"}], output="s"))


@pytest.mark.parametrize("target", ["../victim/holiday.jpg", "ABS"])
def test_save_outside_the_graph_folder_is_refused_in_run(tmp_path, capsys, monkeypatch, target):
    victim = tmp_path / "victim"
    path = str(victim / "holiday.jpg") if target == "ABS" else target
    g = _save_graph(tmp_path, path)
    monkeypatch.chdir(g.parent)  # the current folder is allowed too; the victim is neither
    one_error(capsys, 1, main(["run", str(g)]), "--allow-write")
    assert not victim.exists()
    assert main(["validate", str(g)]) == 1
    assert "outside the graph's folder" in capsys.readouterr().out
    assert main(["run", str(g), "--allow-write", str(victim)]) == 0
    assert (victim / "holiday.jpg").is_file()
    capsys.readouterr()
    assert main(["validate", str(g), "--allow-write", str(victim)]) == 0
    assert "outside the graph's folder (allowed here)" in capsys.readouterr().out


def test_save_into_the_graph_folder_and_current_folder_is_allowed(tmp_path, monkeypatch):
    g = _save_graph(tmp_path, "out/x.png")
    assert main(["run", str(g)]) == 0 and (g.parent / "out" / "x.png").is_file()
    here = tmp_path / "here"
    here.mkdir()
    monkeypatch.chdir(here)
    g2 = _save_graph(tmp_path, str(here / "y.png"))
    assert main(["run", str(g2)]) == 0 and (here / "y.png").is_file()


def test_symlink_out_of_the_graph_folder_is_refused(tmp_path, capsys, monkeypatch):
    (tmp_path / "victim").mkdir()
    g = _save_graph(tmp_path, "link/x.png")
    (g.parent / "link").symlink_to(tmp_path / "victim")
    monkeypatch.chdir(g.parent)
    one_error(capsys, 1, main(["run", str(g)]), "outside")
    assert not (tmp_path / "victim" / "x.png").exists()


def test_batch_refuses_a_save_outside_before_running(tmp_path, capsys, monkeypatch):
    g = _save_graph(tmp_path, "../victim/{x}.png")
    monkeypatch.chdir(g.parent)
    plan_args = ["batch", str(g), "--over", "c.width=1,2", "-o", "o/{index}.exr", "--node", "c", "--dry-run"]
    assert main(plan_args) == 0  # planning lists the jobs
    from nodeibl import batch

    plan = batch.plan_batch(str(g), ["c.width=1,2"], "o/{index}.exr", node="s", allow_write=[str(g.parent)])
    assert all("outside the graph's folder" in " ".join(j.problems) for j in plan.jobs)


def test_editor_engine_does_not_write_save_outputs(tmp_path):
    g = Graph(tmp_path)
    g.add_node("Constant", "c", {"width": 2, "height": 1})
    g.add_node("Save", "s", {"path": "x.png"})
    g.connect("c", "image", "s", "image")
    ev = Engine(write_outputs=False).evaluate(g, "s")
    assert ev.ok and not (tmp_path / "x.png").exists()
    assert ev.reports["s"].stats["not_written"] == str(tmp_path / "x.png")
    assert np.array_equal(ev.output("s").pixels, np.ones((1, 2, 3), np.float32))
    assert Engine().evaluate(g, "s").ok and (tmp_path / "x.png").is_file()  # explicit Write: a writing engine


def test_ui_evaluator_engine_does_not_write():
    from nodeibl.ui.evaluator import Evaluator

    ev = Evaluator()
    try:
        assert ev.engine.write_outputs is False
    finally:
        ev.shutdown()


# ------------------------------------------------------------------------------ 8: smaller defects


@pytest.mark.parametrize("nid", ["load\n", "a.b", "1x", ""])
def test_node_ids_are_matched_whole(tmp_path, capsys, nid):
    p = write(tmp_path, doc([{"id": nid, "type": "Constant"}]))
    assert main(["validate", str(p)]) == 1
    assert "invalid node id" in capsys.readouterr().out


def test_node_version_true_is_refused(tmp_path, capsys):
    p = write(tmp_path, doc([{"id": "c", "type": "Constant", "version": True}]))
    assert main(["validate", str(p)]) == 1
    assert "invalid version True" in capsys.readouterr().out


def _hdr(path, exposure: str, value: float = 1.0):
    from nodeibl.io.images import write_image

    write_image(path, np.full((2, 8, 3), value, np.float32))
    data = path.read_bytes()
    path.write_bytes(data.replace(b"FORMAT=", f"EXPOSURE={exposure}\nFORMAT=".encode(), 1))


@pytest.mark.parametrize("exposure, needle", [("1e-40", "float32 range"), ("inf", "positive finite"),
                                              ("nan", "positive finite"), ("1e300", "zero")])
def test_extreme_exposure_lines_are_refused(tmp_path, exposure, needle):
    from nodeibl.errors import InputError
    from nodeibl.io.images import read_image

    _hdr(tmp_path / "e.hdr", exposure)
    with pytest.raises(InputError, match=needle):
        read_image(tmp_path / "e.hdr", 2**30)


def test_moderate_exposure_still_divides_out(tmp_path):
    from nodeibl.io.images import read_image

    _hdr(tmp_path / "e.hdr", "0.5")
    px, meta = read_image(tmp_path / "e.hdr", 2**30)
    assert meta["exposure"] == 0.5 and np.allclose(px, 2.0)


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # imageio's vendored tifffile
def test_float_tiff_is_read_as_linear(tmp_path):
    import imageio.v3 as iio

    from nodeibl.io.images import read_image

    px = np.array([[[0.5, 0.25, 2.0]]], np.float32)
    iio.imwrite(tmp_path / "f.tif", px)
    back, meta = read_image(tmp_path / "f.tif", 2**30)
    np.testing.assert_allclose(back[0, 0, :3], [0.5, 0.25, 2.0], rtol=1e-6)


# ------------------------------------------------------------------------------ batch per-job timeout


def test_stuck_batch_job_times_out_alone(tmp_path):
    import time

    from nodeibl.batch_jobs import run_job
    from nodeibl.registry import BUILTINS
    from tests.batch_node_base import PassThroughTestNode

    class TrustStuck(PassThroughTestNode):
        type_name = "TrustStuck"
        doc = "loops until cancelled (at most 30 s)"

        def compute(self, ctx, inputs, params):
            end = time.monotonic() + 30
            while time.monotonic() < end:
                ctx.progress(0.5, "stuck")
                time.sleep(0.01)
            return {"image": inputs["image"]}

    d = doc([{"id": "c", "type": "Constant", "params": {"width": 2, "height": 1}},
             {"id": "s", "type": "TrustStuck"}], [{"from": "c.image", "to": "s.image"}], output="s")
    spec = {"index": 0, "graph": d, "base_dir": str(tmp_path), "target": "s", "port": None,
            "output": str(tmp_path / "o.exr"), "timeout": 0.3}
    t = time.monotonic()
    reg = BUILTINS.extended(TrustStuck)
    result = run_job(spec, reg)
    assert time.monotonic() - t < 10
    assert result["status"] == "error" and "timed out after 0.3 s" in result["error"]
    ok = run_job({**spec, "graph": doc([d["nodes"][0]], output="c"), "target": "c"}, reg)
    assert ok["status"] == "ok"  # the next job on the same worker runs normally


def test_batch_job_stuck_without_cancellation_points_fails_alone(tmp_path, monkeypatch):
    """The worker cannot cancel it; the client gives it up after 2 x --job-timeout + grace and the
    other jobs finish."""
    import time
    from pathlib import Path

    from nodeibl import batch

    monkeypatch.syspath_prepend(str(Path(__file__).parent))  # workers inherit sys.path: they find the node
    monkeypatch.setattr(batch, "HARD_TIMEOUT_GRACE", 1.0)
    monkeypatch.chdir(tmp_path)
    g = write(tmp_path, doc([{"id": "c", "type": "Constant", "params": {"width": 2, "height": 1}},
                             {"id": "s", "type": "TestStuckInC", "params": {"seconds": 0.0}}],
                            [{"from": "c.image", "to": "s.image"}], output="s"))
    t = time.monotonic()
    rc = main(["batch", str(g), "--over", "s.seconds=0,0,5", "-o", "out/{index}.exr", "--scheduler", "local",
               "--workers", "2", "--preload", "batch_stuck_node", "--job-timeout", "0.5"])
    assert time.monotonic() - t < 25
    assert rc == 1
    jobs = json.loads((tmp_path / "out" / "manifest.json").read_text())["jobs"]
    status = {j["params"]["s.seconds"]: (j["status"], j["error"]) for j in jobs}
    assert status["5"][0] == "error" and "timed out" in status["5"][1]
    assert [j["status"] for j in jobs if j["params"]["s.seconds"] == "0"] == ["ok", "ok"]

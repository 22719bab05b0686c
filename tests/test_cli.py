"""The `nodeibl` command line: verbs, outputs, reports and exit codes (0 ok, 1 error, 2 usage)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from nodeibl import cli
from nodeibl.io.images import read_image
from tests._engine_nodes import REGISTRY
from tests.conftest import PROBES


def main(argv: list[str]) -> int:
    """`nodeibl ARGV` with the test node types in its catalogue."""
    return cli.main(argv, registry=REGISTRY)


def write_graph(tmp_path, nodes, edges, output, name="g.json"):
    p = tmp_path / name
    p.write_text(json.dumps({"format": "nodeibl-graph", "version": 1, "nodes": nodes, "edges": edges,
                             "output": output}))
    return p


@pytest.fixture
def probe_graph(tmp_path):
    return write_graph(tmp_path, [{"id": "load", "type": "HDRLoad", "params": {"path": str(PROBES / "pisa.hdr")}},
                                  {"id": "c", "type": "Constant", "params": {"width": 8, "height": 4}}],
                       [], "load")


def test_run_writes_exr_and_report(tmp_path, probe_graph, capsys):
    out, rep = tmp_path / "o.exr", tmp_path / "r.json"
    assert main(["run", str(probe_graph), "-o", str(out), "--report", str(rep), "--timings"]) == 0
    img, _ = read_image(out, 2**31)
    ref, _ = read_image(PROBES / "pisa.hdr", 2**31)
    assert np.allclose(img, ref, rtol=1e-3, atol=1e-4)
    report = json.loads(rep.read_text())
    assert report["nodes"]["load"]["status"] == "computed"
    assert report["nodes"]["load"]["stats"]["width"] == 256
    assert report["total_seconds"] > 0
    assert "load" in capsys.readouterr().out  # the timings table


def test_run_node_and_set(tmp_path, probe_graph):
    out = tmp_path / "c.exr"
    assert main(["run", str(probe_graph), "--node", "c.image", "--set", "c.color=0.5,1,2",
                 "--set", "c.width=3", "-o", str(out)]) == 0
    img, _ = read_image(out, 2**31)
    assert img.shape == (4, 3, 3) and np.allclose(img[0, 0], [0.5, 1, 2])


@pytest.mark.parametrize("args, code, text", [
    (["--set", "c.width=abc"], 1, "--set c.width: expected a number"),
    (["--set", "c.width=0"], 1, "below the minimum 1"),
    (["--set", "ghost.width=3"], 1, "no node 'ghost'"),
    (["--set", "c.colour=3"], 1, "has no param 'colour'"),
    (["--set", "nonsense"], 2, "expects ID.PARAM=VALUE"),
    (["--node", "c.nothing"], 1, "has no output 'nothing'"),
    (["--node", "ghost"], 1, "no node 'ghost'"),
    (["--bogus-flag"], 2, ""),
])
def test_run_errors_exit_codes(probe_graph, capsys, args, code, text):
    assert main(["run", str(probe_graph), *args]) == code
    err = capsys.readouterr().err
    assert text in err and "Traceback" not in err


def test_node_error_is_one_line_naming_the_node(tmp_path, capsys):
    g = write_graph(tmp_path, [{"id": "load", "type": "HDRLoad", "params": {"path": "missing.hdr"}}], [], "load")
    assert main(["run", str(g)]) == 1
    err = capsys.readouterr().err
    assert "node 'load' (HDRLoad):" in err and "missing.hdr: no such file" in err and "Traceback" not in err


def test_cycle_and_unknown_type_exit_1(tmp_path, capsys):
    g = write_graph(tmp_path, [{"id": "a", "type": "TestAdd"}, {"id": "b", "type": "TestAdd"}],
                    [{"from": "a.image", "to": "b.a"}, {"from": "b.image", "to": "a.a"}], "a")
    assert main(["run", str(g)]) == 1
    assert "cycle" in capsys.readouterr().err
    g2 = write_graph(tmp_path, [{"id": "a", "type": "Nope"}], [], "a", name="u.json")
    assert main(["validate", str(g2)]) == 1
    assert "unknown node type 'Nope'" in capsys.readouterr().out


def test_validate_lists_every_problem(tmp_path, capsys):
    g = write_graph(tmp_path, [{"id": "a", "type": "TestAdd", "params": {"offset": "x", "fail": 3}}], [], "a")
    assert main(["validate", str(g)]) == 1
    out = capsys.readouterr().out
    assert "param 'offset'" in out and "param 'fail'" in out
    ok = write_graph(tmp_path, [{"id": "a", "type": "TestSource"}], [], "a", name="ok.json")
    assert main(["validate", str(ok)]) == 0
    unconnected = write_graph(tmp_path, [{"id": "a", "type": "TestAdd"}], [], "a", name="un.json")
    assert main(["validate", str(unconnected)]) == 1
    assert "input 'a'" in capsys.readouterr().out


def test_nodes_json_catalogue(capsys):
    assert main(["nodes", "--json"]) == 0
    cat = {d["type"]: d for d in json.loads(capsys.readouterr().out)}
    hdr = cat["HDRLoad"]
    assert hdr["outputs"][0] == {"name": "image", "type": "image", "doc": "linear RGB(A) radiance"}
    assert hdr["params"][0]["type"] == "path"
    const = {p["name"]: p for p in cat["Constant"]["params"]}
    assert const["width"]["range"] == [1, 16384] and const["width"]["default"] == 64


def test_info(capsys):
    assert main(["info", str(PROBES / "grace.hdr"), "--json"]) == 0
    st = json.loads(capsys.readouterr().out)
    assert st["width"] == 256 and st["dynamic_range_stops"] > 20
    assert main(["info", "/nonexistent.hdr"]) == 1


def test_no_command_is_usage_error(capsys):
    assert main([]) == 2


def test_module_entry_point(tmp_path, probe_graph):
    r = subprocess.run([sys.executable, "-m", "nodeibl", "run", str(probe_graph), "--node", "c",
                        "-o", str(tmp_path / "c.png")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "c.png").stat().st_size > 0


def test_cache_dir_second_run_reuses_everything(tmp_path, probe_graph):
    rep1, rep2 = tmp_path / "1.json", tmp_path / "2.json"
    cache = tmp_path / "cache"
    assert main(["run", str(probe_graph), "--cache-dir", str(cache), "--report", str(rep1)]) == 0
    assert main(["run", str(probe_graph), "--cache-dir", str(cache), "--report", str(rep2)]) == 0
    assert json.loads(rep1.read_text())["nodes"]["load"]["status"] == "computed"
    assert json.loads(rep2.read_text())["nodes"]["load"]["status"] == "cached"


def test_writers_by_type(tmp_path):
    from nodeibl.algo.layouts import cells_to_cube
    from nodeibl.datatypes import SH, Cube, Lights
    from nodeibl.errors import InputError
    from nodeibl.writers import write_value

    faces = np.random.default_rng(0).uniform(0, 5, (6, 4, 4, 3)).astype(np.float32)
    write_value(Cube(faces), tmp_path / "cross.exr")
    cross, _ = read_image(tmp_path / "cross.exr", 2**31)
    assert cross.shape == (16, 12, 3)
    assert np.allclose(cells_to_cube(cross, "vertical_cross"), faces, rtol=1e-3)
    write_value(SH(np.arange(27.0).reshape(9, 3)), tmp_path / "sh.json")
    sh = json.loads((tmp_path / "sh.json").read_text())
    assert sh["coefficients"][8] == [24.0, 25.0, 26.0] and len(sh["order"]) == 9
    write_value(Lights(np.eye(3), np.ones((3, 3)) * 2), tmp_path / "lights.json")
    lights = json.loads((tmp_path / "lights.json").read_text())
    assert lights[1]["direction"] == [0.0, 1.0, 0.0] and lights[1]["color"] == [2.0, 2.0, 2.0]
    with pytest.raises(InputError, match="written as .json"):
        write_value(Lights(np.eye(3), np.ones((3, 3))), tmp_path / "lights.png")


def test_memory_limit_flag_refuses_large_images(probe_graph, capsys):
    assert main(["run", str(probe_graph), "--memory-limit", "0.0001"]) == 1
    assert "would need" in capsys.readouterr().err
    assert main(["run", str(probe_graph), "--memory-limit", "0"]) == 2


def test_set_path_is_relative_to_the_current_folder(tmp_path, probe_graph, monkeypatch):
    monkeypatch.chdir(PROBES.parent)
    out = tmp_path / "g.exr"
    assert main(["run", str(probe_graph), "--set", "load.path=probes/grace.hdr", "-o", str(out)]) == 0
    img, _ = read_image(out, 2**31)
    ref, _ = read_image(PROBES / "grace.hdr", 2**31)
    assert np.allclose(img, ref, rtol=1e-3, atol=1e-3)


def test_gui_without_a_display_fails_cleanly(monkeypatch, capsys):
    for var in ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    assert main(["gui", str(PROBES.parent / "teapot.json")]) == 1
    assert "xvfb-run" in capsys.readouterr().err

"""What `nodeibl run` imports: not the modules its graph does not need (process start is part of
every one-shot run's wall time)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

GRAPHS = Path(__file__).resolve().parent.parent / "graphs"


def _modules_after(args: list[str], cwd: Path) -> list[str]:
    code = ("import json, sys\nfrom nodeibl.cli import main\nrc = main(json.loads(sys.argv[1]))\n"
            "print(json.dumps([rc, sorted(sys.modules)]))\n")
    out = subprocess.run([sys.executable, "-c", code, json.dumps(args)], capture_output=True, text=True,
                         check=True, cwd=cwd)
    rc, mods = json.loads(out.stdout.strip().splitlines()[-1])
    assert rc == 0, out.stderr
    return mods


def test_run_imports_only_what_its_graph_needs(tmp_path):
    mods = _modules_after(["run", str(GRAPHS / "probe_to_irradiance.json"), "-o", str(tmp_path / "o.png")],
                          GRAPHS)
    families = {m for m in mods if m.startswith("nodeibl.nodes.")}
    assert families == {"nodeibl.nodes.io", "nodeibl.nodes.cube", "nodeibl.nodes.convolve"}
    assert "networkx" in mods  # the scheduler's graph algorithms: the library the product is specified on
    for heavy in ("nodeibl.batch", "nodeibl.bake", "dask", "distributed", "PySide6",
                  "matplotlib", "mitsuba", "nodeibl.ui"):
        assert heavy not in mods, heavy


def test_batch_and_bake_still_parse(tmp_path):
    for cmd in ("batch", "bake"):
        out = subprocess.run([sys.executable, "-m", "nodeibl", cmd, "--help"], capture_output=True, text=True)
        assert out.returncode == 0 and f"usage: nodeibl {cmd}" in out.stdout
    out = subprocess.run([sys.executable, "-m", "nodeibl", "--help"], capture_output=True, text=True)
    assert "batch" in out.stdout and "bake" in out.stdout

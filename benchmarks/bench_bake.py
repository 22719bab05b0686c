"""`nodeibl bake` on an 8K probe against the same nodes evaluated as in `nodeibl run` (goal: <= 2x).

The 8192x4096 probe is made in a temp folder by resizing a bundled 256x128 probe with OpenImageIO
(never committed). Both sides start from a fresh engine (no cache); they are timed interleaved in one
run, so machine-speed drift hits both, and the table prints the ratio.

    python benchmarks/bench_bake.py [--width 8192] [--repeat 2]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import OpenImageIO as oiio

from nodeibl.bake import bake, build_graph
from nodeibl.scheduler import Engine

PROBE = Path(__file__).resolve().parent.parent / "graphs" / "probes" / "uffizi.hdr"


def make_probe(folder: Path, width: int) -> Path:
    src = oiio.ImageBuf(str(PROBE))
    roi = oiio.ROI(0, width, 0, width // 2, 0, 1, 0, 3)
    big = oiio.ImageBufAlgo.resize(src, roi=roi)
    path = folder / f"probe_{width}.exr"
    big.set_write_format(oiio.HALF)
    if not big.write(str(path)):
        raise SystemExit(f"cannot write {path}: {big.geterror()}")
    return path


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--width", type=int, default=8192)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--cli", action="store_true", help="also time `nodeibl bake` vs `nodeibl run` as processes")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        probe = make_probe(folder, args.width)
        mem = 4 * 2**30
        run_t, bake_t, write_t = [], [], []
        for i in range(args.repeat):
            t = time.perf_counter()
            res = Engine(memory_limit=mem).evaluate(build_graph(probe), ["sky", "spec", "diff"])
            assert res.ok, res.errors()
            run_t.append(time.perf_counter() - t)
            del res
            t = time.perf_counter()
            summary = bake(probe, folder / f"out{i}", memory_limit=mem)
            bake_t.append(time.perf_counter() - t)
            write_t.append(summary["total_seconds"] - summary["nodes_seconds"])
        run_s, bake_s = statistics.median(run_t), statistics.median(bake_t)
        print(f"probe {args.width}x{args.width // 2} (OpenImageIO resize of {PROBE.name}); skybox 1024^2, "
              f"specular 256^2 x 9 levels, 128 samples, irradiance 32^2; median of {args.repeat}")
        print(f"{'case':<44}{'seconds':>10}")
        print(f"{'same nodes, engine evaluate (as run)':<44}{run_s:>10.2f}")
        print(f"{'bake (nodes + 7 files)':<44}{bake_s:>10.2f}")
        print(f"{'  of which file writes':<44}{statistics.median(write_t):>10.2f}")
        print(f"{'ratio bake / run (goal <= 2)':<44}{bake_s / run_s:>10.2f}")
        if args.cli:
            graph = build_graph(probe)
            graph.output = "spec.prefiltered"
            gpath = folder / "bake.json"
            gpath.write_text(graph.dumps())
            exe = [sys.executable, "-m", "nodeibl"]
            t = time.perf_counter()
            subprocess.run([*exe, "run", str(gpath), "--memory-limit", "4", "-o", str(folder / "s.ktx2")], check=True)
            cli_run = time.perf_counter() - t
            t = time.perf_counter()
            subprocess.run([*exe, "bake", str(probe), "-o", str(folder / "cli"), "--memory-limit", "4"], check=True)
            cli_bake = time.perf_counter() - t
            print(f"{'CLI: nodeibl run (specular only)':<44}{cli_run:>10.2f}")
            print(f"{'CLI: nodeibl bake (everything)':<44}{cli_bake:>10.2f}")
            print(f"{'CLI ratio bake / run':<44}{cli_bake / cli_run:>10.2f}")


if __name__ == "__main__":
    main()

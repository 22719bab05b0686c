"""What a one-shot `nodeibl run` pays besides node compute, and SpecularConvolve's first call in a
process, against a baseline commit, interleaved (each case alternates ours and the baseline's
child processes, so the VM's drift hits both). One run prints a table of medians and their ratio.

    python benchmarks/bench_start.py [--baseline REF] [--rounds 6] [--chain PROBE.exr]

The baseline (default: the branch point, `git merge-base HEAD main`, so commits merged into main
since do not count as ours) is `git archive`d into a temporary folder and imported through PYTHONPATH (its
nodes/, shaders/ and ui/ linked in where the installed package maps them), so both sides run
under the same interpreter, packages and Mesa. `--chain` adds issue 10's chain (`bench_scale`'s
`chain_graph`, `--jobs 1`) on that probe.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
GRAPHS = ROOT / "graphs"

SPEC = """
import sys, time
from pathlib import Path
import numpy as np
import OpenImageIO as oiio
from nodeibl import registry
from nodeibl.algo import cubemap
from nodeibl.context import CancelToken, ComputeContext
from nodeibl.datatypes import Cube
from nodeibl.testing import coerce_params
img = oiio.ImageBuf(sys.argv[1]).get_pixels(oiio.FLOAT)[:, :, :3]
big = cubemap.sample_latlong(img, cubemap.latlong_directions(2048, 1024, np.float32))
cube = Cube(cubemap.latlong_to_cube(big, 512, "bilinear"))
cls = registry.get("SpecularConvolve")
out = []
for _ in range(2):  # the first call pays what every one-shot run pays (GL context, mip chain texture)
    ctx = ComputeContext("bench", "SpecularConvolve", Path("."), CancelToken(), diagnostics=False)
    t = time.perf_counter()
    cls().compute(ctx, {"cube": cube}, coerce_params("SpecularConvolve", {"size": 256}))
    out.append(time.perf_counter() - t)
print(*out)
"""


def baseline_tree(ref: str, folder: Path) -> Path:
    """`ref` exported into `folder`, laid out as the installed package maps it."""
    folder.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", ref], capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    for sub in ("nodes", "shaders", "ui"):
        (folder / "nodeibl" / sub).symlink_to(folder / sub)
    return folder


def timed(cmd: list[str], cwd: Path, pythonpath: str | None) -> tuple[float, str]:
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    t = time.perf_counter()
    p = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if p.returncode:
        raise SystemExit(f"failed ({'baseline' if pythonpath else 'ours'}): {' '.join(cmd)}\n{p.stderr[-2000:]}")
    return wall, p.stdout


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default=None, help="git ref to compare against (default: merge-base HEAD main)")
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--chain", metavar="PROBE", help="also time the issue-10 chain on this probe (--jobs 1)")
    args = ap.parse_args()
    if args.baseline is None:
        args.baseline = subprocess.run(["git", "-C", str(ROOT), "merge-base", "HEAD", "main"], capture_output=True,
                                       text=True, check=True).stdout.strip()[:12]
    py = sys.executable
    with tempfile.TemporaryDirectory(prefix="bench_start_") as tmp:
        tmpd = Path(tmp)
        base = str(baseline_tree(args.baseline, tmpd / "base"))
        out_png = str(tmpd / "o.png")
        cases: dict[str, tuple[list[str], Path]] = {
            "import nodeibl.cli": ([py, "-c", "import nodeibl.cli"], tmpd),
            "validate teapot.json": ([py, "-m", "nodeibl", "validate", str(GRAPHS / "teapot.json")], GRAPHS),
            "run probe_to_irradiance (tiny)": ([py, "-m", "nodeibl", "run", str(GRAPHS / "probe_to_irradiance.json"),
                                                "-o", out_png, "--jobs", "1"], GRAPHS),
        }
        if args.chain:
            sys.path.insert(0, str(ROOT / "benchmarks"))
            from bench_scale import chain_graph

            graph = tmpd / "chain.json"
            graph.write_text(json.dumps(chain_graph()), encoding="utf-8")
            cases["chain --jobs 1 (2K..16K probe)"] = (
                [py, "-m", "nodeibl", "run", str(graph), "--set", f"load.path={Path(args.chain).resolve()}",
                 "-o", out_png, "--jobs", "1"], tmpd)
        spec_cmd = [py, "-c", SPEC, str(GRAPHS / "probes" / "grace.hdr")]
        times: dict[tuple[str, str], list[float]] = {}
        for r in range(args.rounds):
            sides = [("ours", None), ("baseline", base)]
            if r % 2:
                sides.reverse()
            for name, (cmd, cwd) in cases.items():
                for side, pp in sides:
                    times.setdefault((name, side), []).append(timed(cmd, cwd, pp)[0])
            for side, pp in sides:
                first, second = (float(x) for x in timed(spec_cmd, tmpd, pp)[1].split())
                times.setdefault(("SpecularConvolve 256^2, first call", side), []).append(first)
                times.setdefault(("SpecularConvolve 256^2, second call", side), []).append(second)
    load = os.getloadavg()
    print(f"{args.rounds} interleaved rounds vs {args.baseline}; load average {load[0]:.2f} {load[1]:.2f}")
    print(f"{'case (wall, s; median / min)':40s} {'baseline':>15s} {'ours':>15s} {'ours/base':>10s}")
    names = list(dict.fromkeys(n for n, _ in times))
    for n in names:
        b, o = times[(n, "baseline")], times[(n, "ours")]
        mb, mo = statistics.median(b), statistics.median(o)
        print(f"{n:40s} {mb:7.3f} / {min(b):5.3f} {mo:7.3f} / {min(o):5.3f} {mo / mb:9.2f}x")


if __name__ == "__main__":
    main()

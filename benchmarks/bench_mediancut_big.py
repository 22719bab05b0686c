"""MedianCut 64 (the node, as a plain `run` computes it) on real-size probes, ours against a baseline
checkout, interleaved: each round is a fresh process per tree that times the node's compute on the
same probe array (min of `--reps` calls, and its process CPU seconds), so both see the same machine.

    python benchmarks/bench_mediancut_big.py --base /tmp/base --probe /tmp/p8192.npy [--rounds 3]
    python benchmarks/bench_mediancut_big.py --base /tmp/base --chain /tmp/big/chain.json \
        --exr /tmp/big/probe_8192.exr [--rounds 4]

`--chain` times whole `nodeibl run`s of a graph (issue 10's chain) instead, base and ours
alternating: wall, user + system CPU seconds, peak RSS, and the MedianCut node's own milliseconds.

`--probe` is an (H, W, 3) float32 .npy lat-long (save one from an EXR with OpenImageIO); `--base` a
tree with the code to compare (e.g. `git archive` of main, its extension built in place). Prints a
table of wall and CPU seconds with ratios ours / base, and checks the lights are the same.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import wait_quiet  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent

WORKER = r"""
import json, os, resource, sys, time
import numpy as np
from nodeibl import registry
from nodeibl.context import CancelToken, ComputeContext
from nodeibl.datatypes import Image
from nodeibl.testing import coerce_params

registry.catalogue()
from nodeibl.pages import configure_numpy_hugepages
configure_numpy_hugepages()
img = np.load(sys.argv[1])
reps = int(sys.argv[2])
node = registry.get("MedianCut")()
params = coerce_params("MedianCut", {"count": 64})
walls, cpus = [], []
for _ in range(reps):
    ctx = ComputeContext("lights", "MedianCut", None, CancelToken(), diagnostics=False)
    c0, t0 = time.process_time(), time.perf_counter()
    out = node.compute(ctx, {"image": Image(img), "cube": None}, params)
    walls.append(time.perf_counter() - t0)
    cpus.append(time.process_time() - c0)
    lights = out["lights"]
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
np.savez(sys.argv[3], regions=lights.regions, directions=lights.directions, colors=lights.colors,
         overlay=out["overlay"].pixels)
print(json.dumps({"wall": min(walls), "cpu": min(cpus), "rss": rss, "img": img.nbytes}))
"""


def run(tree: Path, probe: str, reps: int, out: str) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    res = subprocess.run([sys.executable, "-c", WORKER, probe, str(reps), out], env=env, cwd=str(tree),
                         capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def run_chain(tree: Path, graph: str, exr: str) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    cmd = ["/usr/bin/time", "-f", "TIME %e %U %S %M", sys.executable, "-m", "nodeibl", "run", graph, "--set",
           f"load.path={exr}", "-o", "/tmp/_mc_chain.png", "--timings"]
    res = subprocess.run(cmd, env=env, cwd=str(tree), capture_output=True, text=True, check=True)
    text = res.stdout + res.stderr
    wall, user, system, rss = next(line.split()[1:] for line in text.splitlines() if line.startswith("TIME "))
    node = next(float(line.split()[3]) for line in text.splitlines() if line.split()[1:2] == ["MedianCut"])
    return {"wall": float(wall), "cpu": float(user) + float(system), "rss": int(rss) * 1024, "node": node / 1e3}


def chain(args) -> None:
    import statistics

    got: dict[str, list[dict]] = {"base": [], "ours": []}
    quiet = 0
    for _ in range(args.rounds):
        for name, tree in (("base", args.base), ("ours", ROOT)):
            quiet += bool(args.quiet) and wait_quiet(args.quiet)
            got[name].append(run_chain(tree, args.chain, args.exr))
    if args.quiet:
        print(f"{quiet} of {2 * args.rounds} runs started on an idle machine (waited up to {args.quiet:g} s each)")
    print(f"{'':6s} {'wall s (median, min)':>22s} {'CPU s (median)':>15s} {'MedianCut s (median, min)':>26s} "
          f"{'peak RSS GiB':>13s}")
    for name in ("base", "ours"):
        rs = got[name]
        med = {k: statistics.median(r[k] for r in rs) for k in ("wall", "cpu", "node")}
        print(f"{name:6s} {med['wall']:13.2f} {min(r['wall'] for r in rs):8.2f} {med['cpu']:15.2f} "
              f"{med['node']:17.3f} {min(r['node'] for r in rs):8.3f} {max(r['rss'] for r in rs) / 2**30:13.2f}")
    b, o = got["base"], got["ours"]
    ratio = {k: statistics.median(r[k] for r in o) / statistics.median(r[k] for r in b)
             for k in ("wall", "cpu", "node")}
    print(f"ratio ours/base (medians): wall {ratio['wall']:.2f}, CPU {ratio['cpu']:.2f}, MedianCut {ratio['node']:.2f}")
    for k in ("wall", "cpu", "node"):
        print(f"every {k}: base {' '.join(f'{r[k]:.2f}' for r in b)} | ours {' '.join(f'{r[k]:.2f}' for r in o)}")
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, type=Path, help="tree of the baseline code")
    ap.add_argument("--probe", action="append", default=[], help="(H, W, 3) float32 .npy; repeatable")
    ap.add_argument("--chain", help="a graph to time as whole `nodeibl run`s instead (with --exr)")
    ap.add_argument("--exr", help="the probe the chain's `load` node reads")
    ap.add_argument("--quiet", type=float, default=0.0,
                    help="before each chain run, wait up to this many seconds for an idle machine")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved process pairs per probe")
    ap.add_argument("--reps", type=int, default=3, help="timed calls per process (min taken)")
    args = ap.parse_args()
    import numpy as np

    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    if args.chain:
        chain(args)
        return
    print(f"{'probe':>10s} {'base wall':>10s} {'ours wall':>10s} {'ratio':>6s} {'base cpu':>9s} "
          f"{'ours cpu':>9s} {'ratio':>6s} {'base RSS/img':>12s} {'ours RSS/img':>12s}  lights ours vs base")
    for probe in args.probe:
        got: dict[str, list[dict]] = {"base": [], "ours": []}
        for _ in range(args.rounds):
            for name, tree in (("base", args.base), ("ours", ROOT)):
                got[name].append(run(tree, probe, args.reps, f"/tmp/_mc_{name}.npz"))
        a, b = np.load("/tmp/_mc_base.npz"), np.load("/tmp/_mc_ours.npz")
        ddir = float(np.abs(a["directions"] - b["directions"]).max())
        dcol = float(np.abs(a["colors"] / b["colors"] - 1).max())
        same = (f"regions {'same' if np.array_equal(a['regions'], b['regions']) else 'DIFFER'}, overlay "
                f"{'same' if np.array_equal(a['overlay'], b['overlay']) else 'DIFFERS'}, directions "
                f"max |d| {ddir:.1e}, colours max rel {dcol:.1e}")
        bw, ow = (min(r["wall"] for r in got[k]) for k in ("base", "ours"))
        bc, oc = (min(r["cpu"] for r in got[k]) for k in ("base", "ours"))
        br, orr = (max(r["rss"] for r in got[k]) / got[k][0]["img"] for k in ("base", "ours"))
        print(f"{Path(probe).stem:>10s} {bw:10.3f} {ow:10.3f} {ow / bw:6.2f} {bc:9.3f} {oc:9.3f} {oc / bc:6.2f} "
              f"{br:12.2f} {orr:12.2f}  {same}")
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()

"""The issue-10 chain's probe-independent steps (render setup, frame, PNG write, SCurve, Bloom) against a
baseline revision, in one interleaved run.

Each round runs `nodeibl run` of `bench_scale.chain_graph()` (`--jobs 1` unless told: serial, so the steps
do not overlap) once with this checkout and once with the baseline (`git archive REV` into a temporary folder,
put first on PYTHONPATH), alternating which goes first. A wrapper times these functions in the child
(wall seconds, cold: what one `nodeibl run` pays):

- `residual_prefilter` (pbr realtime's lights and residual level; inside it `extract` and `_prefilter`),
- `SceneRenderer.__init__` (uploads, programs, the residual level), `draw` + `read` (the frame: `draw`
  queues it and waits in the resolve pass, `read` waits for the rest),
- `_write_ldr` (the `-o out.png` write), `tonemap_gl.scurve` / `bloom` (the GL passes of the tone nodes),
- `specular_gl._run_level` (every GGX prefilter pass: SpecularConvolve's levels and the residual's level),
  `dfg_lut_gl` (the split-sum table),

plus the node times of `--timings` (every node of the chain but the instant ones), the process wall
(process start to exit) and its CPU time (user + system, every thread: llvmpipe's too; steadier than
wall on a loaded machine). Prints the minimum and median over rounds of each, the ratio baseline / ours,
the PNG sizes, whether the runs wrote the same PNG bytes (each side's, and base = ours) and the load
average before and after. The baseline tree gets the checkout's compiled kernels where its `_kernels.c`
is the same, and is byte-compiled once (as ours is installed).

    python benchmarks/bench_chain_fixed.py [--probe PATH] [--base REV] [--rounds 3] [--jobs N]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_scale import chain_graph, make_probes  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

_RUNNER = r"""
import atexit, functools, importlib, json, sys, time
acc = {}
def wrap(modname, qual):
    obj = importlib.import_module(modname)
    parts = qual.split(".")
    for p in parts[:-1]:
        obj = getattr(obj, p)
    fn = getattr(obj, parts[-1], None)
    if fn is None:
        return
    @functools.wraps(fn)
    def timed(*a, **k):
        t = time.perf_counter()
        try:
            return fn(*a, **k)
        finally:
            acc[qual] = acc.get(qual, 0.0) + time.perf_counter() - t
    setattr(obj, parts[-1], timed)
for spec in sys.argv[1].split(","):
    wrap(*spec.split(":"))
atexit.register(lambda: print("STEPS " + json.dumps(acc), file=sys.stderr))
from nodeibl.cli import main
sys.exit(main(sys.argv[2:]))
"""

STEPS = [("nodeibl.algo.env_lights", "residual_prefilter"), ("nodeibl.algo.env_lights", "extract"),
         ("nodeibl.algo.env_lights", "_prefilter"), ("nodeibl.algo.render_gl", "SceneRenderer.__init__"),
         ("nodeibl.algo.render_gl", "SceneRenderer.draw"), ("nodeibl.algo.render_gl", "SceneRenderer.read"),
         ("nodeibl.io.images", "_write_ldr"), ("nodeibl.algo.tonemap_gl", "scurve"),
         ("nodeibl.algo.tonemap_gl", "bloom"), ("nodeibl.algo.specular_gl", "_run_level"),
         ("nodeibl.algo.specular_gl", "dfg_lut_gl")]
NODES = ["load", "cube", "lights", "irradiance", "specular", "render", "tone", "bloom"]


def baseline_tree(rev: str, folder: Path) -> Path:
    """`git archive rev` unpacked, with the package's mapped folders linked in (nodes, ui, shaders live
    beside nodeibl/ in the repository), so PYTHONPATH=folder imports the baseline's code only."""
    data = subprocess.run(["git", "-C", str(ROOT), "archive", rev], capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(folder)], input=data, check=True)
    for sub in ("nodes", "ui", "shaders"):
        (folder / "nodeibl" / sub).symlink_to(folder / sub, target_is_directory=True)
    # the compiled kernels are a build product (not in git): the checkout's, where the source is the same
    ours = ROOT / "nodeibl" / "_kernels.c"
    if ours.exists() and (folder / "nodeibl" / "_kernels.c").read_bytes() == ours.read_bytes():
        for so in (ROOT / "nodeibl").glob("_kernels*.so"):
            shutil.copy2(so, folder / "nodeibl" / so.name)
    # compiled once, as an installed package is (PYTHONDONTWRITEBYTECODE would recompile it in every process)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(folder)], env=env, check=False,
                   capture_output=True)
    return folder


def run_once(tree: Path | None, graph: Path, probe: Path, out: Path, jobs: str) -> dict:
    env = dict(os.environ)
    if tree is not None:
        env["PYTHONPATH"] = str(tree) + os.pathsep + env.get("PYTHONPATH", "")
    steps = ",".join(f"{m}:{q}" for m, q in STEPS)
    cmd = [sys.executable, "-c", _RUNNER, steps, "run", str(graph), "--set", f"load.path={probe}", "-o", str(out),
           *(["--jobs", jobs] if jobs else []), "--timings"]
    t, before = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=graph.parent)
    wall, after = time.perf_counter() - t, resource.getrusage(resource.RUSAGE_CHILDREN)
    if res.returncode:
        raise SystemExit(f"failed ({tree or 'ours'}):\n{res.stderr[-3000:]}")
    line = next(ln for ln in res.stderr.splitlines() if ln.startswith("STEPS "))
    got = {q: json.loads(line[6:]).get(q, float("nan")) for _, q in STEPS}
    for ln in res.stdout.splitlines():
        parts = ln.split()
        if len(parts) >= 4 and parts[0] in NODES and parts[2] == "computed":
            got[f"node {parts[0]}"] = float(parts[3]) / 1000
    got["process wall"] = wall
    got["process CPU (all threads)"] = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    got["png bytes"] = out.stat().st_size
    got["png digest"] = hashlib.sha256(out.read_bytes()).hexdigest()[:16]
    return got


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--probe", type=Path, help="lat-long EXR (default: a 2048x1024 probe made in a temp folder)")
    ap.add_argument("--base", help="baseline git revision (default: this branch's point on main, "
                                   "`git merge-base HEAD main`: other work merged into main since stays out)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--jobs", default="1", help="`run --jobs` (default 1: serial, clean step times; '' for the "
                                               "default, concurrent)")
    args = ap.parse_args()
    if args.base is None:
        args.base = subprocess.run(["git", "-C", str(ROOT), "merge-base", "HEAD", "main"], capture_output=True,
                                   text=True, check=True).stdout.strip()
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        probe = args.probe or make_probes([2048], tmp)[2048]
        graph = tmp / "chain.json"
        graph.write_text(json.dumps(chain_graph()))
        (tmp / "base").mkdir()
        base = baseline_tree(args.base, tmp / "base")
        load0 = os.getloadavg()
        runs: dict[str, list[dict]] = {"base": [], "ours": []}
        for r in range(args.rounds):
            order = [("base", base), ("ours", None)]
            for name, tree in order if r % 2 == 0 else order[::-1]:
                runs[name].append(run_once(tree, graph, probe, tmp / f"{name}.png", args.jobs))
                print(f"  round {r + 1} {name}: {runs[name][-1]['process wall']:.2f} s", flush=True)
        load1 = os.getloadavg()
    keys = [k for k in runs["ours"][0] if not k.startswith("png ")]
    print(f"\nbase {args.base[:12]}, probe {probe.name}, {args.rounds} rounds, --jobs {args.jobs or 'default'}; "
          f"load average {load0[0]:.2f} -> {load1[0]:.2f}")
    head = ("base min", "ours min", "ratio", "", "base med", "ours med", "ratio")
    print(f"{'step (ms; ratio = base / ours)':30s} " + " ".join(f"{h:>9s}" if h else "" for h in head))
    for k in keys:
        b = [x.get(k, float("nan")) * 1e3 for x in runs["base"]]
        o = [x.get(k, float("nan")) * 1e3 for x in runs["ours"]]
        bm, om, bd, od = min(b), min(o), statistics.median(b), statistics.median(o)
        print(f"{k:30s} {bm:9.1f} {om:9.1f} {bm / om:9.2f}  {bd:9.1f} {od:9.1f} {bd / od:9.2f}")
    print(f"{'PNG bytes':30s} {runs['base'][0]['png bytes']:9d} {runs['ours'][0]['png bytes']:9d}")
    digests = {name: {r["png digest"] for r in rs} for name, rs in runs.items()}
    print("PNG bytes the same in every run: base " + ("yes" if len(digests["base"]) == 1 else "no") + ", ours "
          + ("yes" if len(digests["ours"]) == 1 else "no") + ", base = ours "
          + ("yes" if digests["base"] == digests["ours"] and len(digests["base"]) == 1 else "no"))


if __name__ == "__main__":
    main()

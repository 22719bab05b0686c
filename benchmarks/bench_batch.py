"""`nodeibl batch` on Dask: 16 probe variants through load -> cube -> irradiance + median cut ->
lit teapot render over the probe -> S-curve tone map, on 2 worker processes vs one after another in
one process (the same job code, no Dask: the strict baseline). A second table shows the shared
cache and job ordering: 4 probes x 4 camera angles, where each probe's cube, irradiance and lights
should be computed once, not once per angle. One run prints both tables.

    /work/venv/bin/python benchmarks/bench_batch.py                 # local: LocalCluster, 2 workers
    /work/venv/bin/python benchmarks/bench_batch.py --workers 4

On a real cluster: start a scheduler and workers on machines that share a filesystem, then point the
benchmark (or `nodeibl batch --scheduler`) at the scheduler, with a work folder they all see:

    dask scheduler                                   # prints tcp://HOST:8786
    dask worker tcp://HOST:8786 --nworkers 8 --nthreads 1     # on each render machine
    /work/venv/bin/python benchmarks/bench_batch.py --scheduler tcp://HOST:8786 --workdir /shared/bench
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from nodeibl import batch, registry
from nodeibl.batch_jobs import run_job
from nodeibl.io.images import write_image

REPO = Path(__file__).resolve().parent.parent
#: the environment as started: a LocalCluster's nannies write OMP_NUM_THREADS=1 & co. into this process's
#: os.environ, and the serial runs after the first batch must not inherit them
CLEAN_ENV = dict(os.environ)
LATLONG = ["ennis", "grace", "pisa", "uffizi", "wells"]
STAGES = ("CrossToCube", "DiffuseConvolve", "MedianCut", "Mesh", "MaterialShader", "RenderToFBO", "SCurve")
SHARED = ("cube", "irr", "lights")


def make_variants(folder: Path, n: int) -> list[Path]:
    """n distinct lat-long probes: the bundled ones rotated about +Y (rolled in u) and re-exposed."""
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for i in range(n):
        px = oiio.ImageBuf(str(REPO / "graphs" / "probes" / f"{LATLONG[i % 5]}.hdr")).get_pixels(oiio.FLOAT)
        px = np.roll(px[:, :, :3], 29 * (i // 5 + 1), axis=1) * np.float32(2.0 ** ((i // 5) * 0.5 - 0.5))
        path = folder / f"v{i:02d}_{LATLONG[i % 5]}.hdr"
        write_image(path, px)
        out.append(path)
    return out


def look_graph(path: Path) -> Path:
    """The look-dev graph: every stage the issue names, sized so one job is about a second here."""
    nodes = [
        {"id": "load", "type": "HDRLoad", "params": {"path": "probe.hdr"}},
        {"id": "cube", "type": "CrossToCube", "params": {"size": 256}},
        {"id": "irr", "type": "DiffuseConvolve", "params": {"size": 32}},
        {"id": "lights", "type": "MedianCut", "params": {"count": 64}},
        {"id": "mesh", "type": "Mesh", "params": {"shape": "teapot", "subdivisions": 8, "normalize": True}},
        {"id": "mat", "type": "MaterialShader", "params": {"shader": "lit"}},
        {"id": "render", "type": "RenderToFBO",
         "params": {"width": 512, "height": 512, "samples": 4, "ground": True, "shadow_lights": 8,
                    "shadow_size": 512}},
        {"id": "tone", "type": "SCurve", "params": {"adapt": True}},
    ]
    edges = [("load.image", "cube.image"), ("cube.cube", "irr.cube"), ("load.image", "lights.image"),
             ("mesh.mesh", "mat.mesh"), ("cube.cube", "mat.specular"), ("irr.irradiance", "mat.diffuse"),
             ("lights.lights", "mat.lights"), ("mat.object", "render.objects"),
             ("cube.cube", "render.background"), ("lights.lights", "render.lights"), ("render.image", "tone.image")]
    doc = {"format": "nodeibl-graph", "version": 1, "nodes": nodes,
           "edges": [{"from": a, "to": b} for a, b in edges], "output": "tone.image"}
    path.write_text(json.dumps(doc, indent=1), encoding="utf-8")
    return path


def plan(graph: Path, overs: list[str], out: Path, cache: Path) -> batch.Plan:
    return batch.plan_batch(str(graph), overs, str(out / "{index:02d}_{load.path.stem}.png"),
                            cache_dir=str(cache))


def serial_child(spec_file: str) -> None:
    """Child process: run the jobs in the file one after another; print wall and CPU seconds as JSON."""
    specs = json.loads(Path(spec_file).read_text(encoding="utf-8"))
    r0, t = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter()
    for spec in specs:
        result = run_job(spec)
        if result["status"] != "ok":
            raise SystemExit(f"serial job {spec['index']} failed: {result['error']}")
    wall, r1 = time.perf_counter() - t, resource.getrusage(resource.RUSAGE_SELF)
    cpu = r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime
    print(json.dumps({"wall": wall, "cpu": cpu}))


def serial(p: batch.Plan, one_thread: bool) -> tuple[float, float]:
    """(wall seconds, cores used) of every job run one after another in a fresh process, exactly the
    code a worker runs, like `nodeibl run` without a disk cache (one process keeps everything in memory);
    `one_thread` gives it a worker's thread settings (llvmpipe, BLAS: 1 thread)."""
    spec_file = p.manifest.with_name("serial_specs.json")
    spec_file.parent.mkdir(parents=True, exist_ok=True)
    spec_file.write_text(json.dumps([{**j.spec, "cache_dir": None} for j in p.jobs]), encoding="utf-8")
    env = dict(CLEAN_ENV)
    if one_thread:
        env.update({k: "1" for k in ("LP_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")})
    out = subprocess.run([sys.executable, __file__, "--serial-child", str(spec_file)], env=env, check=True,
                         capture_output=True, text=True).stdout
    doc = json.loads(out.strip().splitlines()[-1])
    return doc["wall"], doc["cpu"] / doc["wall"]


def batch_child(args_file: str) -> None:
    """Child process: plan and run one batch, timed like `serial_child` (its own imports excluded, Dask's
    import and the cluster start included); print the seconds and the job results as JSON."""
    a = json.loads(Path(args_file).read_text(encoding="utf-8"))
    p = plan(Path(a["graph"]), a["over"], Path(a["out"]), Path(a["cache"]))
    total, jobs, n = on_cluster(p, a["scheduler"], a["workers"])
    print(json.dumps({"total": total, "jobs": jobs, "workers": n,
                      "timings": [j.timings for j in sorted(p.jobs, key=lambda j: j.index)]}))


def batch_cold(graph: Path, over: list[str], out: Path, cache: Path, scheduler: str,
               workers: int) -> tuple[float, float, int]:
    """`on_cluster` in a fresh process each time, so every run pays a cold start as `nodeibl batch` does
    (Dask's import included; in one long process it would be paid by the first run only)."""
    args_file = out.with_name(out.name + "_args.json")
    args_file.write_text(json.dumps({"graph": str(graph), "over": over, "out": str(out), "cache": str(cache),
                                     "scheduler": scheduler, "workers": workers}), encoding="utf-8")
    res = subprocess.run([sys.executable, __file__, "--batch-child", str(args_file)], env=CLEAN_ENV,
                         capture_output=True, text=True)
    if res.returncode:
        raise SystemExit(f"batch run failed:\n{res.stderr[-3000:]}")
    doc = json.loads(res.stdout.strip().splitlines()[-1])
    return doc["total"], doc["jobs"], doc["workers"]


def on_cluster(p: batch.Plan, scheduler: str, workers: int) -> tuple[float, float, int]:
    """(seconds including cluster start, seconds of the jobs alone, workers used)."""
    t0 = time.perf_counter()
    with batch.connect(scheduler, workers, len(p.jobs), 3, []) as client:
        t1 = time.perf_counter()
        batch.run_jobs(client, p, 3)
        t2 = time.perf_counter()
        n = len(client.nthreads())
    failed = [j for j in p.jobs if j.status != "ok"]
    if failed:
        raise SystemExit(f"batch job {failed[0].index} failed: {failed[0].error}")
    return t2 - t0, t2 - t1, n


def naive(p: batch.Plan, scheduler: str, workers: int) -> tuple[float, list[dict]]:
    """All jobs submitted at once in file order (what a plain client.map would do), for comparison."""
    with batch.connect(scheduler, workers, len(p.jobs), 3, []) as client:
        t = time.perf_counter()
        specs = [j.spec for j in sorted(p.jobs, key=lambda j: j.index)]
        results = client.gather(client.map(run_job, specs, pure=False))
        return time.perf_counter() - t, results


def computed_counts(timings: list[dict]) -> Counter:
    c: Counter = Counter()
    for t in timings:
        for nid, rep in t.get("nodes", {}).items():
            if nid in SHARED and rep["status"] == "computed":
                c[nid] += 1
    return c


def compare_outputs(a: Path, b: Path) -> str:
    """How many outputs of two runs are byte-identical, and the largest pixel difference otherwise."""
    files = sorted(f.name for f in a.glob("*.png"))
    if not files or files != sorted(f.name for f in b.glob("*.png")):
        return "different file sets"
    same = [f for f in files if (a / f).read_bytes() == (b / f).read_bytes()]
    text = f"{len(same)}/{len(files)} byte-identical"
    diffs = [np.abs(oiio.ImageBuf(str(a / f)).get_pixels(oiio.UINT8).astype(int) -
                    oiio.ImageBuf(str(b / f)).get_pixels(oiio.UINT8).astype(int)).max()
             for f in files if f not in same]
    return text + (f" (others differ by at most {max(diffs)}/255)" if diffs else "")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scheduler", default="local", help="'local' or a Dask scheduler address")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--jobs", type=int, default=16, help="probe variants in the first table")
    ap.add_argument("--repeat", type=int, default=3, help="runs of each mode in the first table (best is shown)")
    ap.add_argument("--workdir", help="folder for probes/outputs/caches (must be shared with remote workers)")
    ap.add_argument("--serial-child", help=argparse.SUPPRESS)
    ap.add_argument("--batch-child", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.serial_child:
        serial_child(args.serial_child)
        return
    if args.batch_child:
        batch_child(args.batch_child)
        return
    missing = [s for s in STAGES if registry.get(s) is None]
    if missing:
        raise SystemExit(f"node types missing: {', '.join(missing)}")
    root = Path(args.workdir) if args.workdir else Path(tempfile.mkdtemp(prefix="nodeibl-bench-batch-"))
    root.mkdir(parents=True, exist_ok=True)
    try:
        probes = make_variants(root / "probes", args.jobs)
        graph = look_graph(root / "look.json")
        over = ["load.path=" + ",".join(str(p) for p in probes)]

        runs: dict[str, list[float]] = {"serial": [], "serial1": [], "total": [], "jobs": []}
        cores: dict[str, float] = {}
        n = 0
        for rep in range(args.repeat):  # alternate the modes, so load from elsewhere hits them alike
            for mode in ("serial", "serial1"):
                wall, cores[mode] = serial(plan(graph, over, root / f"out_{mode}{rep}", root / f"cache_{mode}{rep}"),
                                           one_thread=mode == "serial1")
                runs[mode].append(wall)
            t_total, t_jobs, n = batch_cold(graph, over, root / f"out_batch{rep}", root / f"cache_batch{rep}",
                                            args.scheduler, args.workers)
            runs["total"].append(t_total)
            runs["jobs"].append(t_jobs)
        best = {k: min(v) for k, v in runs.items()}
        print(f"\n{len(probes)} probe variants x (cube 256, irradiance, median cut 64, 512^2 lit teapot render, "
              f"S-curve); best of {args.repeat}\n")
        rows = [(f"serial, one process (default threads, {cores['serial']:.2f} cores busy)", "1", best["serial"]),
                (f"serial, one process, 1 thread ({cores['serial1']:.2f} cores busy)", "1", best["serial1"]),
                (f"nodeibl batch ({args.scheduler}), incl. cluster start", str(n), best["total"]),
                (f"nodeibl batch ({args.scheduler}), jobs only", str(n), best["jobs"])]
        print(f"{'mode':<56} {'workers':>7} {'seconds':>8} {'jobs/s':>7} {'vs serial':>9} {'vs 1-thread':>11}")
        for name, w, sec in rows:
            print(f"{name:<56} {w:>7} {sec:8.2f} {len(probes) / sec:7.2f} {best['serial'] / sec:8.2f}x "
                  f"{best['serial1'] / sec:10.2f}x")
        print(f"outputs vs the serial run: {compare_outputs(root / 'out_serial0', root / 'out_batch0')}")
        ratio = best["serial"] / best["total"]
        print(f"goal >= 1.70x vs serial (incl. cluster start): {'met' if ratio >= 1.7 else 'NOT met'} ({ratio:.2f}x)")

        # shared upstream: 4 probes x 4 camera angles; the cube/irradiance/lights of a probe are shared
        over2 = ["load.path=" + ",".join(str(p) for p in probes[:4]), "render.yaw=0,90,180,270"]
        tmpl = str(root / "{out}" / "{load.path.stem}_{render.yaw}.png")
        p_ord = batch.plan_batch(str(graph), over2, tmpl.replace("{out}", "out_ordered"),
                                 cache_dir=str(root / "cache_ordered"))
        _, t_ord, _ = on_cluster(p_ord, args.scheduler, args.workers)
        c_ord = computed_counts([j.timings for j in p_ord.jobs])
        p_naive = batch.plan_batch(str(graph), over2, tmpl.replace("{out}", "out_naive"),
                                   cache_dir=str(root / "cache_naive"))
        t_naive, results = naive(p_naive, args.scheduler, args.workers)
        c_naive = computed_counts([r["timings"] for r in results])
        print("\n4 probes x 4 camera angles (16 jobs), shared --cache-dir: times each shared node was computed "
              "(ideal 4 each)\n")
        print(f"{'submission':<44} {'cube':>5} {'irr':>5} {'lights':>6} {'seconds':>8}")
        print(f"{'nodeibl batch (ordered, just in time)':<44} {c_ord['cube']:>5} {c_ord['irr']:>5} "
              f"{c_ord['lights']:>6} {t_ord:8.2f}")
        print(f"{'client.map in file order (naive)':<44} {c_naive['cube']:>5} {c_naive['irr']:>5} "
              f"{c_naive['lights']:>6} {t_naive:8.2f}")
        print("(seconds: the jobs alone, cluster start excluded in both rows)")
    finally:
        if not args.workdir:
            shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()

"""Real-size probes: the whole chain from 1K to 16K half-float EXRs, per-node time and peak memory.

Synthetic probes: graphs/probes/uffizi.hdr resized with OpenImageIO to 1024x512 ... 16384x8192 plus
5 % multiplicative noise, written as half EXR to a temporary folder (never committed, removed at the
end unless --keep). For each size, interleaved round by round:

- `decode`: a bare OpenImageIO read of the file to float32 in a fresh process (the baseline), with
  numpy's default transparent-huge-page advice and without it (which `nodeibl run` turns off,
  nodeibl/pages.py), the faster of the two kinds over the rounds;
- `chain`: one `nodeibl run` of HDRLoad -> CrossToCube 512 -> DiffuseConvolve sh9 -> SpecularConvolve
  256 -> MedianCut 64 -> teapot pbr -> RenderToFBO 1024^2 (ground, 16 shadowed lights) -> SCurve ->
  Bloom, as a user runs it (default `--jobs`: independent nodes concurrently); per-node times come
  from its `--timings` table (nodes that overlap each count their own wall time), its peak RSS from
  the kernel (wait4). The goals: wall <= 3x the decode, peak RSS <= 3x the decoded float32 image;
- `serial` (with --serial): the same run with `--jobs 1`, interleaved, for the concurrency's gain.

Before the runs, nodeibl's modules are compiled to __pycache__ (`_common.ensure_bytecode`): with
PYTHONDONTWRITEBYTECODE set, each run would otherwise compile them from source, which no user pays.

Then, in this process, on the same arrays: CrossToCube `auto` to 512 (as a user gets it: geometry
caches cleared) against py360convert.e2c (warm: its sampler cached by two earlier calls), at every
size, with the floor of any exact `area` resampling (one read of every pixel on the same two
threads, `read_floor`); and MedianCut variance with 16 lights on a 256x128 probe at the node level against colour-hdri.
Baselines (benchmark only): pip install -e ".[bench]"  (py360convert, colour-hdri, matplotlib).

Prints tables; writes the plot (per-node seconds against megapixels, log-log) to --plot.
Usage: python benchmarks/bench_scale.py [--sizes 1024,2048,4096,8192,16384] [--rounds 2]
       [--plot docs/figures/scale.png] [--keep DIR] [--serial]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import ensure_bytecode  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PROBE = ROOT / "graphs" / "probes" / "uffizi.hdr"

_MAKE = """
import sys, numpy as np, OpenImageIO as oiio
src, out, w = sys.argv[1], sys.argv[2], int(sys.argv[3])
buf = oiio.ImageBuf(src)
big = oiio.ImageBufAlgo.resize(buf, roi=oiio.ROI(0, w, 0, w // 2, 0, 1, 0, 3))
px = big.get_pixels(oiio.FLOAT)
del big
rng = np.random.default_rng(w)
for r in range(0, px.shape[0], 256):  # 5 % multiplicative noise, a band at a time
    band = px[r:r + 256]
    band *= 1 + 0.05 * rng.standard_normal(band.shape, dtype=np.float32)
spec = oiio.ImageSpec(w, w // 2, 3, oiio.HALF)
spec.attribute("compression", "zip")
o = oiio.ImageOutput.create(out)
o.open(out, spec)
o.write_image(px)
o.close()
"""

_DECODE = """
import sys, time, OpenImageIO as oiio
t = time.perf_counter()
inp = oiio.ImageInput.open(sys.argv[1])
spec = inp.spec()
px = inp.read_image(0, 0, 0, spec.nchannels, oiio.FLOAT)
inp.close()
print(time.perf_counter() - t)
"""


def chain_graph() -> dict:
    """The issue's chain as a graph (the probe path is set per run with --set load.path=...)."""
    nodes = [
        ("load", "HDRLoad", {"path": "probe.exr"}),
        ("cube", "CrossToCube", {"layout": "latlong", "size": 512, "filter": "auto"}),
        ("irradiance", "DiffuseConvolve", {"method": "sh9", "size": 32}),
        ("specular", "SpecularConvolve", {"size": 256}),
        ("lights", "MedianCut", {"count": 64}),
        ("mesh", "Mesh", {"shape": "teapot", "normalize": True}),
        ("material", "MaterialShader", {"shader": "pbr", "roughness": 0.3, "metallic": 0.0}),
        ("render", "RenderToFBO", {"width": 1024, "height": 1024, "ground": True, "shadow_lights": 16}),
        ("tone", "SCurve", {"adapt": True}),
        ("bloom", "Bloom", {}),
    ]
    edges = [("load.image", "cube.image"), ("cube.cube", "irradiance.cube"), ("cube.cube", "specular.cube"),
             ("load.image", "lights.image"), ("mesh.mesh", "material.mesh"),
             ("irradiance.irradiance", "material.diffuse"), ("specular.prefiltered", "material.prefiltered"),
             ("lights.lights", "material.lights"), ("material.object", "render.objects"),
             ("cube.cube", "render.background"), ("lights.lights", "render.lights"),
             ("render.image", "tone.image"), ("tone.image", "bloom.image")]
    return {"format": "nodeibl-graph", "version": 1, "output": "bloom",
            "nodes": [{"id": i, "type": t, "params": p} for i, t, p in nodes],
            "edges": [{"from": a, "to": b} for a, b in edges]}


def run_measured(cmd: list[str]) -> tuple[float, int, str]:
    """(wall seconds, peak RSS bytes, stdout) of a child process: a wrapper reaps it with wait4, so
    the RSS is that child's alone."""
    wrapper = ("import os, sys, time, subprocess, json\n"
               "t = time.perf_counter()\n"
               "p = subprocess.Popen(sys.argv[1:], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)\n"
               "out, err = p.stdout.read(), p.stderr.read()\n"
               "_, st, ru = os.wait4(p.pid, 0)\n"
               "wall = time.perf_counter() - t\n"
               "print(json.dumps({'wall': wall, 'rss': ru.ru_maxrss * 1024, 'rc': st, 'out': out,\n"
               "                  'err': err[-3000:]}))\n")
    res = subprocess.run([sys.executable, "-c", wrapper, *cmd], capture_output=True, text=True, check=True)
    d = json.loads(res.stdout)
    if d["rc"]:
        raise SystemExit(f"failed: {' '.join(cmd)}\n{d['err']}")
    return d["wall"], d["rss"], d["out"]


def parse_timings(text: str, graph: dict) -> dict[str, float]:
    """Seconds per node id from `nodeibl run --timings`."""
    ids = {n["id"] for n in graph["nodes"]}
    out = {}
    for line in text.splitlines():
        parts = line.split()
        if len(parts) >= 4 and parts[0] in ids:
            try:
                out[parts[0]] = float(parts[3]) / 1000
            except ValueError:
                pass
    return out


def make_probes(sizes: list[int], folder: Path) -> dict[int, Path]:
    paths = {}
    for w in sizes:
        p = folder / f"probe_{w}.exr"
        if not p.exists():
            t = time.perf_counter()
            subprocess.run([sys.executable, "-c", _MAKE, str(PROBE), str(p), str(w)], check=True)
            print(f"  made {p.name} ({p.stat().st_size / 2**20:.0f} MiB) in {time.perf_counter() - t:.1f} s",
                  flush=True)
        paths[w] = p
    return paths


def bench_chain(paths: dict[int, Path], rounds: int, folder: Path, serial: bool = False) -> dict[int, dict]:
    graph = chain_graph()
    gpath = folder / "chain.json"
    gpath.write_text(json.dumps(graph, indent=1))
    nodeibl = [sys.executable, "-m", "nodeibl"]
    res: dict[int, dict] = {}
    for w, p in paths.items():
        r: dict[str, list] = {"decode": [], "chain": [], "rss": [], "decode_rss": [], "nodes": [],
                              "serial": [], "serial_rss": []}
        run = [*nodeibl, "run", str(gpath), "--set", f"load.path={p}", "--timings", "-o", str(folder / f"out_{w}.png")]
        for _ in range(rounds):
            # the baseline twice: numpy's default page advice and without it, as `nodeibl run` runs
            # (nodeibl/pages.py); the ratio uses the faster of all of them
            for env in ({}, {"NUMPY_MADVISE_HUGEPAGE": "0"}):
                wall, rss, out = run_measured(["env", *(f"{k}={v}" for k, v in env.items()), sys.executable, "-c",
                                               _DECODE, str(p)])
                r["decode"].append(float(out.strip().splitlines()[-1]))
                r["decode_rss"].append(rss)
            wall, rss, out = run_measured(run)
            r["chain"].append(wall)
            r["rss"].append(rss)
            r["nodes"].append(parse_timings(out, graph))
            if serial:
                wall, rss, _ = run_measured([*run, "--jobs", "1"])
                r["serial"].append(wall)
                r["serial_rss"].append(rss)
        res[w] = r
        image = w * (w // 2) * 3 * 4
        extra = (f"; --jobs 1 {min(r['serial']):.2f} s ({min(r['serial']) / min(r['decode']):.2f}x, "
                 f"{min(r['serial_rss']) / image:.2f}x memory)") if serial else ""
        print(f"  {w}x{w // 2}: decode {min(r['decode']):.2f} s, chain {min(r['chain']):.2f} s "
              f"({min(r['chain']) / min(r['decode']):.2f}x), peak RSS {min(r['rss']) / 2**30:.2f} GiB "
              f"({min(r['rss']) / image:.2f}x the float32 image){extra}", flush=True)
    return res


def read_floor(px: np.ndarray) -> float:
    """Seconds to read every pixel once on the node's two worker threads (a sum of each half of the
    rows): the memory-bound floor of any exact `area` resampling, which must read them all."""
    from nodeibl.algo.cube_sample import _pool

    half = px.shape[0] // 2
    t = time.perf_counter()
    list(_pool().map(lambda rows: np.add.reduce(px[rows], axis=0), (slice(0, half), slice(half, None))))
    return time.perf_counter() - t


def bench_cube(paths: dict[int, Path], rounds: int) -> dict[int, tuple[float, float | None, float]]:
    """CrossToCube auto -> 512 (caches cleared) vs py360convert.e2c warm, same array, min of rounds;
    and the read floor of the array."""
    from nodeibl import registry
    from nodeibl.algo import cubemap as cm
    from nodeibl.datatypes import Image
    from nodeibl.io.images import read_image
    from nodeibl.testing import run_node

    registry.catalogue()
    try:
        import py360convert
    except ImportError:
        py360convert = None
    out = {}
    for w, p in paths.items():
        px, _ = read_image(p, 1 << 40)
        image = Image(px)
        ours, theirs, floor = [], [], []
        if py360convert is not None:
            for _ in range(2):
                py360convert.e2c(px, face_w=512, mode="bilinear")
        for _ in range(rounds):
            cm.clear_caches()
            t = time.perf_counter()
            run_node("CrossToCube", {"image": image}, layout="latlong", size=512, filter="auto")
            ours.append(time.perf_counter() - t)
            floor.append(read_floor(px))
            if py360convert is not None:
                t = time.perf_counter()
                py360convert.e2c(px, face_w=512, mode="bilinear")
                theirs.append(time.perf_counter() - t)
        out[w] = (min(ours), min(theirs) if theirs else None, min(floor))
        del px, image
    return out


def bench_variance(rounds: int) -> tuple[float, float, float | None]:
    """MedianCut variance 16 lights, 256x128, at the node as `nodeibl run` computes it (no
    diagnostics), with diagnostics, and colour-hdri's Viriyothai 2009."""
    import warnings

    from nodeibl import registry
    from nodeibl.context import CancelToken, ComputeContext
    from nodeibl.datatypes import Image
    from nodeibl.io.images import read_image
    from nodeibl.testing import coerce_params

    registry.catalogue()
    img, _ = read_image(PROBE, 1 << 30)
    cls = registry.get("MedianCut")
    params = coerce_params("MedianCut", {"count": 16, "method": "variance"})

    def node(diag: bool) -> float:
        ctx = ComputeContext("bench", "MedianCut", ROOT, CancelToken(), diagnostics=diag)
        t = time.perf_counter()
        cls().compute(ctx, {"image": Image(img), "cube": None}, params)
        return time.perf_counter() - t

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            from colour_hdri import light_probe_sampling_variance_minimization_Viriyothai2009 as theirs
    except ImportError:
        theirs = None
    plain, diag, other = [], [], []
    for _ in range(max(5, rounds * 5)):
        plain.append(node(False))
        diag.append(node(True))
        if theirs is not None:
            t = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                theirs(img, 16)
            other.append(time.perf_counter() - t)
    return min(plain), min(diag), (min(other) if other else None)


def plot(res: dict[int, dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sizes = sorted(res)
    mp = np.array([w * (w // 2) / 1e6 for w in sizes])
    fig, ax = plt.subplots(figsize=(7.5, 4.8), dpi=110)
    ids = [k for k in res[sizes[0]]["nodes"][0]]
    for nid in ids:
        t = [min(n.get(nid, np.nan) for n in res[w]["nodes"]) for w in sizes]
        ax.plot(mp, t, marker="o", label=nid)
    ax.plot(mp, [min(res[w]["decode"]) for w in sizes], "k--", marker="s", label="bare OIIO decode")
    ax.plot(mp, [min(res[w]["chain"]) for w in sizes], "k-", lw=2, label="whole run (wall)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("probe megapixels (1K ... 16K lat-long, half EXR)")
    ax.set_ylabel("seconds (min of rounds)")
    ax.set_title("Per-node cost against probe size (2-core llvmpipe VM)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    print(f"wrote {path}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", default="1024,2048,4096,8192,16384")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--plot", default=str(ROOT / "docs" / "figures" / "scale.png"))
    ap.add_argument("--keep", help="folder for the synthetic probes (kept; default: a temporary one)")
    ap.add_argument("--skip-chain", action="store_true")
    ap.add_argument("--serial", action="store_true", help="also time each chain with --jobs 1 (interleaved)")
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    folder = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="nodeibl-scale-"))
    folder.mkdir(parents=True, exist_ok=True)
    print(f"load average {os.getloadavg()[0]:.2f}; probes in {folder}")
    ensure_bytecode()  # the runs read compiled modules, as a user's second run does
    try:
        paths = make_probes(sizes, folder)
        res = {} if args.skip_chain else bench_chain(paths, args.rounds, folder, args.serial)
        cube = bench_cube(paths, max(5, args.rounds))  # milliseconds each: more rounds, both sides
        var = bench_variance(args.rounds)
    finally:
        if not args.keep:
            shutil.rmtree(folder, ignore_errors=True)
    print(f"\nload average {os.getloadavg()[0]:.2f}")
    if res:
        ids = list(res[sizes[0]]["nodes"][0])
        ser = ["--jobs 1 s", "--jobs 1 / decode"] if args.serial else []
        print("\n| probe | decode s | chain s | chain / decode | " + "".join(f"{c} | " for c in ser)
              + "peak RSS GiB | RSS / float32 image | " + " | ".join(ids) + " |")
        print("|---" * (6 + len(ser) + len(ids)) + "|")
        for w in sizes:
            r = res[w]
            image = w * (w // 2) * 3 * 4
            d, c, m = min(r["decode"]), min(r["chain"]), min(r["rss"])
            per = [min(n.get(k, np.nan) for n in r["nodes"]) for k in ids]
            sc = f"{min(r['serial']):.2f} | {min(r['serial']) / d:.2f}x | " if args.serial else ""
            print(f"| {w}x{w // 2} | {d:.2f} | {c:.2f} | {c / d:.2f}x | {sc}{m / 2**30:.2f} | {m / image:.2f}x | "
                  + " | ".join(f"{t:.3f}" for t in per) + " |")
    print("\n| CrossToCube auto -> 512 | ours s (cold) | py360convert e2c s (warm) | speed-up | "
          "read floor s (2 threads) | ours / floor |")
    print("|---|---|---|---|---|---|")
    for w, (ours, theirs, floor) in cube.items():
        ratio = f"{theirs / ours:.2f}x" if theirs else "n/a (pip install py360convert)"
        print(f"| {w}x{w // 2} | {ours:.3f} | {theirs if theirs is None else f'{theirs:.3f}'} | {ratio} | "
              f"{floor:.3f} | {ours / floor:.2f}x |")
    plain, diag, other = var
    ratio = f"{other / plain:.0f}x (with diagnostics {other / diag:.0f}x)" if other else "n/a (pip install colour-hdri)"
    print(f"\nMedianCut variance 16 lights 256x128 at the node: {plain * 1e3:.2f} ms (diagnostics on: "
          f"{diag * 1e3:.2f} ms); colour-hdri {other if other is None else f'{other * 1e3:.0f} ms'}: {ratio}")
    if res:
        plot(res, Path(args.plot))


if __name__ == "__main__":
    main()

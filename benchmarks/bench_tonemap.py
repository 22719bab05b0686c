"""Tone-mapping passes on a 1024^2 float image: GL (this machine's driver, e.g. llvmpipe) vs the numpy
references, and the SCurve -> Bloom -> Retinex(4 scales) chain against the 100 ms goal.

GL times are wall clock up to ctx.finish(), median (and best) of several runs after a warm-up (shader
compilation excluded). "passes only" starts from a texture already on the GPU and ends with the result
in a texture; "+ sanitise/upload/readback" adds sanitising, upload and read-back of the full image,
which is what a node pays. The machine is shared: the load average is printed before and after, and
times under load are not comparable with idle ones (run old and new back to back to compare; with
LP_NUM_THREADS=0 llvmpipe renders on the calling thread, which is slower but steadier on a busy machine).
Run: /work/venv/bin/python benchmarks/bench_tonemap.py [size]
"""

from __future__ import annotations

import os
import statistics
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
from _common import run_times

from nodeibl.algo import tonemap as T
from nodeibl.algo import tonemap_gl as G
from nodeibl.algo.blur import bilinear_up
from nodeibl.algo.gpu_image import GpuPasses

REPO = Path(__file__).resolve().parent.parent
RUNS = 7
GOAL_MS = 100.0


def test_image(size: int) -> np.ndarray:
    """The grace probe upsampled to size x size (an HDR image with a 1e3:1 range)."""
    p = oiio.ImageBuf(str(REPO / "graphs" / "probes" / "grace.hdr")).get_pixels(oiio.FLOAT)[:, :, :3]
    a = bilinear_up(p, p.shape[0], size, p.shape[1] / size)
    return np.ascontiguousarray(bilinear_up(a, size, size, p.shape[0] / size))


def timed(fn: Callable[[], object], runs: int = RUNS) -> tuple[float, float]:
    """(median, best) wall time in ms after one warm-up call."""
    samples = run_times(fn, runs)
    return statistics.median(samples) * 1000.0, min(samples) * 1000.0


def load() -> str:
    return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg()) + f" on {os.cpu_count()} cores"


def row(name: str, gl_t: tuple[float, float], np_t: tuple[float, float], goal: str, ok: bool) -> str:
    return (f"{name:34s} {gl_t[0]:8.1f} {gl_t[1]:8.1f} {np_t[0]:9.1f} {np_t[0] / gl_t[0]:8.1f}x"
            f"  {goal:>17s}  {'ok' if ok else 'MISSED'}")


def main() -> None:
    size = int(sys.argv[1]) if len(sys.argv) > 1 else 1024
    rgb = test_image(size)
    g = GpuPasses()
    ctx = g.ctx
    src = g.upload(rgb)
    ctx.finish()

    def gl_pass(fn: Callable[[], object]) -> Callable[[], None]:
        def run() -> None:
            out = fn()
            ctx.finish()
            g.free(out[0] if isinstance(out, tuple) else out)
        return run

    sc = dict(n=0.9, sigma=0.5)
    bl = dict(threshold=0.8, knee=0.3, intensity=0.5)
    rx = dict(scales=4)
    cases = [
        ("SCurve", gl_pass(lambda: G.scurve_tex(g, src, sc["n"], sc["sigma"])),
         lambda: T.scurve(rgb, **sc)),
        ("Bloom multiscale (6 levels)", gl_pass(lambda: G.bloom_multiscale_tex(g, src, levels=6, **bl)),
         lambda: T.bloom_multiscale(rgb, levels=6, **bl)),
        ("Bloom seed (radius 10)", gl_pass(lambda: G.bloom_seed_tex(g, src, radius=10.0, **bl)),
         lambda: T.bloom_seed(rgb, radius=10.0, **bl)),
        ("Retinex (4 scales)", gl_pass(lambda: G.retinex_tex(g, src, **rx)), lambda: T.retinex(rgb, **rx)),
        ("Exposure + sRGB", gl_pass(lambda: G.display_tex(g, src, 0.5, "srgb", 2.2, False)),
         lambda: T.display(rgb, 0.5, "srgb")),
    ]
    print(f"image {size}x{size} RGB float32, GL renderer: {ctx.info['GL_RENDERER']}; {load()}")
    header = f"{'pass':34s} {'GL ms':>8s} {'GL best':>8s} {'numpy ms':>9s} {'numpy/GL':>9s}  {'goal':>17s}  status"
    print(header)
    for name, gl_fn, np_fn in cases:
        t_gl, t_np = timed(gl_fn), timed(np_fn, 3)
        print(row(name, t_gl, t_np, "faster than numpy", t_gl[0] < t_np[0]))

    def chain_tex(tex):
        a = G.scurve_tex(g, tex, sc["n"], sc["sigma"])
        b = G.bloom_multiscale_tex(g, a, levels=6, **bl)
        g.free(a)
        c, _ = G.retinex_tex(g, b, **rx)
        g.free(b)
        return c

    def chain_gpu() -> None:
        out = chain_tex(src)
        ctx.finish()
        g.free(out)

    def chain_gpu_transfer() -> None:
        clean, _ = T.sanitize(rgb)
        tex = g.upload(clean)
        out = chain_tex(tex)
        g.read(out, 3)
        g.free(out)
        tex.release()

    def chain_numpy() -> None:
        clean, _ = T.sanitize(rgb)
        a = T.scurve(clean, **sc)
        b = T.bloom_multiscale(a, levels=6, **bl)
        T.retinex(b, **rx)

    t_pass, t_xfer, t_np = timed(chain_gpu), timed(chain_gpu_transfer), timed(chain_numpy, 3)
    print()
    print(f"chain SCurve -> Bloom multiscale (6 levels) -> Retinex (4 scales), {size}x{size}")
    print(header)
    goal = f"< {GOAL_MS:.0f} ms"
    print(row("GL, passes only", t_pass, t_np, goal, t_pass[0] < GOAL_MS))
    print(row("GL, + sanitise/upload/readback", t_xfer, t_np, goal, t_xfer[0] < GOAL_MS))
    print(f"({load()})")
    g.release()


if __name__ == "__main__":
    main()

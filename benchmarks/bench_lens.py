"""DepthOfField and Glare: the GL passes (nodeibl.algo.lens_gl, this machine's driver, e.g. llvmpipe) vs
the numpy references (nodeibl.algo.dof, glare) on a 1024^2 render, ratio in one run.

Scenes:
- render: graphs/fig20_lens.json's RenderToFBO at SIZE^2 (the teapot and two chrome balls, grace probe
  sky at infinity), its depth, DepthOfField at the graph's focus 4.5 m, f/0.5, max_radius 16: the sky
  and the near ball blur at the full radius, the teapot is nearly in focus.
- worst: the same image with every pixel's radius 16 (one depth, out of focus): the whole frame
  pays the ring (pi (16.5^2 - 15.5^2) ~ 100 taps) plus 31 prefix-sum rows.
- glare: the render through Glare (6 streaks, length 20: 3 passes of 4 taps per ray).
Times are wall clock of the array-to-array functions (upload, passes, read-back included; shader
compilation excluded by a warm-up), the minimum over rounds that interleave GPU and numpy so a burst
of load from other processes hits both. The machine is shared: the load average is printed.

    python benchmarks/bench_lens.py [--size 1024] [--rounds 3]
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from nodeibl.algo import dof, glare, lens_gl
from nodeibl.graph import Graph
from nodeibl.scheduler import Engine

REPO = Path(__file__).resolve().parent.parent


def seconds(fn: Callable[[], object]) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min) on {os.cpu_count()} cores"


def render(size: int) -> tuple[np.ndarray, np.ndarray, dict]:
    g = Graph.load(REPO / "graphs" / "fig20_lens.json")
    g.set_param("render", "width", size)
    g.set_param("render", "height", size)
    res = Engine().evaluate(g, ["render"])
    img, depth = res.output("render", "image"), res.output("render", "depth")
    return img.rgb, depth.pixels[:, :, 0], dict(depth.meta.get("camera") or {})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds (numpy DOF: ~1 min each)")
    args = ap.parse_args()
    rgb, depth, cam = render(args.size)
    focal = dof.focal_length_from_fov(float(cam.get("fov", 30.0)), 24.0)
    coc = dof.coc_pixels(depth, 4.5, 0.5, focal, 24.0, args.size)
    worst_depth = np.full_like(depth, 1.0)
    worst_coc = np.full_like(coc, 33.0)
    cases = {
        "DOF render r16": (lambda: lens_gl.depth_of_field_gl(rgb, coc, depth, 16),
                           lambda: dof.depth_of_field(rgb, coc, depth, 16)),
        "DOF worst (all r16)": (lambda: lens_gl.depth_of_field_gl(rgb, worst_coc, worst_depth, 16),
                                lambda: dof.depth_of_field(rgb, worst_coc, worst_depth, 16)),
        "Glare 6 streaks": (lambda: lens_gl.glare_gl(rgb, 2.0, 0.15, 6, 15.0, 20.0),
                            lambda: glare.glare(rgb, 2.0, 0.15, 6, 15.0, 20.0)),
    }
    lens_gl.depth_of_field_gl(rgb[:64, :64], coc[:64, :64], depth[:64, :64], 16)  # compile the shaders
    lens_gl.glare_gl(rgb[:64, :64], 2.0, 0.15, 6, 15.0, 20.0)
    _, info = lens_gl.depth_of_field_gl(rgb, coc, depth, 16)
    print(f"{args.size}^2 render: CoC median {np.median(np.minimum(coc, 32)):.1f} px, max {coc.max():.1f} px "
          f"(clipped to 32); GPU reads ~{info['gpu_taps_per_pixel']:.0f} texels per pixel vs {info['taps']} taps")
    print(load())
    best: dict[str, list[float]] = {k: [np.inf, np.inf] for k in cases}
    for _ in range(args.rounds):
        for name, fns in cases.items():
            for i, fn in enumerate(fns):
                best[name][i] = min(best[name][i], seconds(fn))
    print(f"{'case':24s} {'GPU s':>8s} {'numpy s':>9s} {'numpy/GPU':>10s}")
    for name, (g, c) in best.items():
        print(f"{name:24s} {g:8.3f} {c:9.3f} {c / g:9.1f}x")
    print(load())


if __name__ == "__main__":
    main()

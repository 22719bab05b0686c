"""RenderToFBO frame times on this machine's GL (llvmpipe here), against the issue's goals and the numpy
reference renderer (the same scene traced on the CPU: what rendering without GL would cost).

Scenes (issue 4): Newell's teapot at 1024^2 with `refraction`, skybox and 4x MSAA (goal: frame < 50 ms), and
the shadowed scene: the teapot on the shadow-catching ground, `lit` + irradiance, the 64 median-cut lights of
the grace probe, the strongest `shadow_lights` of them with shadow maps (the node's default 16, and all 64),
4x MSAA (goal: frame < 300 ms).

What is timed (each the minimum over rounds that interleave all scenes, so a burst of load from other
processes hits every scene alike rather than one):
- frame:   `SceneRenderer.draw(camera)` + `ctx.finish()` of an uploaded scene whose shadow maps exist: what
           the viewport pays per orbit step before it shows the image. It includes the MSAA resolve, which
           is also the pass that draws the sky (resolve_sky.frag). The goals apply to this.
- read:    read-back of the resolved frame into a float32 numpy array (row 0 at the top).
- first:   the first frame of a fresh scene (includes rendering the shadow atlas), + finish.
- node:    `render_scene`: upload + shadow atlas + frame + read + release (what RenderToFBO pays).

    python benchmarks/bench_render.py [--size 1024] [--rounds 7]
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from nodeibl.algo import mesh as meshalgo
from nodeibl.algo import render_gl as rg
from nodeibl.algo import render_ref as rr
from nodeibl.algo import shapes
from nodeibl.algo.camera import OrbitCamera
from nodeibl.algo.cubemap import latlong_to_cube
from nodeibl.algo.irradiance import exact_latlong
from nodeibl.algo.mediancut import median_cut
from nodeibl.datatypes import Cube, Lights, Object
from nodeibl.gl import gl_context

REPO = Path(__file__).resolve().parent.parent


def ms(fn: Callable[[], object]) -> tuple[float, float]:
    """(wall ms, CPU ms of this process: every llvmpipe thread) of one call."""
    t, c = time.perf_counter(), time.process_time()
    fn()
    return (time.perf_counter() - t) * 1000, (time.process_time() - c) * 1000


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min) on {os.cpu_count()} cores"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--rounds", type=int, default=7, help="interleaved rounds; each time is the min over them")
    args = ap.parse_args()
    size, rounds = args.size, max(1, args.rounds)
    probe = oiio.ImageBuf(str(REPO / "graphs/probes/grace.hdr")).get_pixels(oiio.FLOAT)
    env = Cube(latlong_to_cube(probe, 256))
    irr = Cube(exact_latlong(probe, 32))  # E/pi, as DiffuseConvolve makes it
    mc = median_cut(probe, 64)
    lights = Lights(mc.directions, mc.colors)
    teapot = meshalgo.fit_unit_sphere(shapes.make("teapot", 16))
    ctx = gl_context()
    print(f"GL: {ctx.info['GL_RENDERER']} ({ctx.info['GL_VERSION']}); teapot {len(teapot.indices)} triangles; "
          f"{size}x{size}, rgba16f; min of {rounds} interleaved rounds")
    print(f"before: {load()}")

    refr = Object(teapot, "refraction", {}, specular=env)
    lit = Object(teapot, "lit", {"roughness": 0.5, "albedo": [0.8, 0.8, 0.8]}, diffuse=irr)
    cam = OrbitCamera(yaw=30.0, pitch=20.0, distance=3.0, fov=45.0)
    shadow_cam = OrbitCamera(30.0, 30.0, 4.0, 45.0)
    # (name, objects, lights, settings, goal ms of a frame or None)
    scenes = [(f"teapot refraction + skybox, {s}x MSAA", [refr], None,
               rg.RenderSettings(size, size, s, "rgba16f", cam), 50.0 if s == 4 else None) for s in (4, 0)]
    for k, s in ((16, 4), (64, 4), (16, 0)):
        scenes.append((f"shadowed: lit + ground, 64 lights, {k} shadowed (256^2 maps), {s}x MSAA", [lit], lights,
                       rg.RenderSettings(size, size, s, "rgba16f", shadow_cam, ground=True, shadow_lights=k,
                                         shadow_size=256), 300.0 if s == 4 else None))

    renderers = [rg.SceneRenderer(objs, env, lt, st) for _, objs, lt, st, _ in scenes]
    times: dict[tuple[int, str], list[tuple[float, float]]] = {}
    for i, r in enumerate(renderers):
        times[i, "first"] = [ms(lambda r=r: (r.draw(), ctx.finish()))]
        r.read()
    for _ in range(rounds):
        for i, r in enumerate(renderers):
            times.setdefault((i, "frame"), []).append(ms(lambda r=r: (r.draw(), ctx.finish())))
            times.setdefault((i, "read"), []).append(ms(r.read))
        for i, (_, objs, lt, st, _) in enumerate(scenes):
            if len(times.get((i, "node"), [])) < max(1, rounds // 3):
                times.setdefault((i, "node"), []).append(ms(lambda o=objs, lt=lt, st=st:
                                                            rg.render_scene(o, env, lt, st)))
    samples = [r.samples for r in renderers]
    for r in renderers:
        r.release()

    print(f"after:  {load()}")
    head = (f"{'scene':72s} {'measure':7s} {'min ms':>8s} {'median':>8s} {'cpu ms':>8s} {'fps':>6s} {'goal':>8s}"
            "  status")
    print(head)
    print("-" * len(head))
    for i, (name, _, _, _, goal) in enumerate(scenes):
        for what in ("frame", "read", "first", "node"):
            wall = [w for w, _ in times[i, what]]
            best, med, cpu = min(wall), float(np.median(wall)), min(c for _, c in times[i, what])
            fps = f"{1000 / best:6.1f}" if what == "frame" else " " * 6
            g = f"{goal:6.0f}ms" if goal is not None and what == "frame" else " " * 8
            status = ("ok" if best < goal else "MISSED") if goal is not None and what == "frame" else ""
            label = f"{name} (samples {samples[i]})" if what == "frame" else ""
            print(f"{label:72s} {what:7s} {best:8.1f} {med:8.1f} {cpu:8.1f} {fps} {g}  {status}")
    print("min ms: best wall time over the rounds (the goal's measure); cpu ms: least CPU time of the process "
          "(all llvmpipe threads) for the same call, which other processes' load inflates far less")

    # GL against the numpy reference renderer on the scene it can trace: a sphere (one-shot, node path)
    ref_size = min(size, 512)
    sphere = shapes.make("sphere", 64)
    sp = Object(sphere, "refraction", {}, specular=env)
    sr = rg.RenderSettings(ref_size, ref_size, 0, "rgba32f", cam)
    ds = rg.RenderSettings(ref_size, ref_size, 0, "rgba32f", cam, ground=True, shadow_lights=16)
    ds_obj = Object(sphere, "diffuse", {}, diffuse=irr)
    rows = [(f"sphere refraction {ref_size}^2", lambda: rg.render_scene([sp], env, None, sr),
             lambda: rr.render_reference([rr.Sphere((0, 0, 0), 1.0, sp)], cam, ref_size, ref_size, background=env)),
            (f"sphere diffuse + ground, 64 lights (16 shadowed) {ref_size}^2",
             lambda: rg.render_scene([ds_obj], env, lights, ds),
             lambda: rr.render_reference([rr.Sphere((0, 0, 0), 1.0, ds_obj)], cam, ref_size, ref_size, background=env,
                                         lights=lights, ground=True, shadow_lights=16))]
    print(f"\n{'node one-shot vs the numpy reference renderer':60s} {'GL ms':>8s} {'numpy ms':>9s} {'ratio':>7s}")
    for name, ours, ref in rows:
        ours()  # warm-up: shader compilation
        gl_ms = min(ms(ours)[0] for _ in range(3))
        ref_ms = ms(ref)[0]
        print(f"{name:60s} {gl_ms:8.1f} {ref_ms:9.1f} {ref_ms / gl_ms:6.1f}x")
    print("ratio = numpy / GL (> 1: GL is faster)")
    print(f"end:    {load()}")


if __name__ == "__main__":
    main()

"""RenderToFBO frame times on this machine's GL (llvmpipe here), against the issue's goals and the numpy
reference renderer (the same scene traced on the CPU: what rendering without GL would cost).

Scenes: Newell's teapot at 1024^2 with `refraction`, skybox and 4x MSAA (goal < 50 ms a frame), and a
shadowed scene (teapot on the shadow-catching ground, `lit` + irradiance, 64 median-cut lights of the
grace probe, 64 or the default 16 of them with shadow maps; goal < 300 ms). "frame" = render + resolve + readback of an
uploaded scene (what the viewport pays per orbit step); "one-shot" adds upload, the shadow atlas and
release (what the node pays).

    python benchmarks/bench_render.py [--size 1024] [--repeat 5]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from nodeibl.algo import mesh as meshalgo
from nodeibl.algo import render_gl as rg
from nodeibl.algo import render_ref as rr
from nodeibl.algo.camera import OrbitCamera
from nodeibl.algo.cubemap import latlong_to_cube
from nodeibl.algo.irradiance import exact_latlong
from nodeibl.algo.mediancut import median_cut
from nodeibl.datatypes import Cube, Lights, Object
from nodeibl.gl import gl_context

REPO = Path(__file__).resolve().parent.parent


def timed(fn, repeat: int) -> tuple[float, object]:
    out = fn()  # warm-up: shader compilation, first allocation
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best * 1000, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    size = args.size
    probe = oiio.ImageBuf(str(REPO / "graphs/probes/grace.hdr")).get_pixels(oiio.FLOAT)
    env = Cube(latlong_to_cube(probe, 256))
    irr = Cube(exact_latlong(probe, 32))  # E/pi, as DiffuseConvolve makes it
    mc = median_cut(probe, 64)
    lights = Lights(mc.directions, mc.colors)
    teapot = meshalgo.fit_unit_sphere(meshalgo.make("teapot", 16))
    cam = OrbitCamera(yaw=30.0, pitch=20.0, distance=3.0, fov=45.0)
    ctx = gl_context()
    print(f"GL: {ctx.info['GL_RENDERER']} ({ctx.info['GL_VERSION']}); teapot {len(teapot.indices)} triangles; "
          f"{size}x{size}")

    rows = []
    refr = Object(teapot, "refraction", {}, specular=env)
    s = rg.RenderSettings(size, size, 4, "rgba16f", cam)
    scene = rg.SceneRenderer([refr], env, None, s)
    frame_ms, _ = timed(scene.render, args.repeat)
    scene.release()
    rows.append((f"teapot refraction+skybox {s.samples}x MSAA (samples used {scene.samples}), frame",
                 frame_ms, 50.0, "goal"))
    one_ms, _ = timed(lambda: rg.render_scene([refr], env, None, s), max(1, args.repeat // 2))
    rows.append(("  same, one-shot (upload + render + release)", one_ms, 50.0, "goal"))

    lit = Object(teapot, "lit", {"roughness": 0.5, "albedo": [0.8, 0.8, 0.8]}, diffuse=irr)
    for k, samples in ((64, 4), (64, 0), (16, 4), (16, 0)):
        ss = rg.RenderSettings(size, size, samples, "rgba16f", OrbitCamera(30.0, 30.0, 4.0, 45.0),
                               ground=True, shadow_lights=k, shadow_size=256)
        scene = rg.SceneRenderer([lit], env, lights, ss)
        first = time.perf_counter()
        scene.render()  # includes the shadow atlas pass
        first_ms = (time.perf_counter() - first) * 1000
        frame_ms, _ = timed(scene.render, max(1, args.repeat // 2))
        scene.release()
        rows.append((f"shadowed: lit + ground, 64 lights, {k} shadow maps 256^2, {samples}x MSAA, frame",
                     frame_ms, 300.0, "goal"))
        rows.append(("  same, first frame (with the shadow atlas pass)", first_ms, 300.0, "goal"))

    # GL against the numpy reference renderer on the scene it can trace: a sphere
    ref_size = min(size, 512)
    sphere = meshalgo.make("sphere", 64)
    sp = Object(sphere, "refraction", {}, specular=env)
    sr = rg.RenderSettings(ref_size, ref_size, 0, "rgba32f", cam)
    gl_ms, _ = timed(lambda: rg.render_scene([sp], env, None, sr), args.repeat)
    ref_ms, _ = timed(lambda: rr.render_reference([rr.Sphere((0, 0, 0), 1.0, sp)], cam, ref_size, ref_size,
                                                  background=env), 1)
    rows.append((f"sphere refraction {ref_size}^2 one-shot, vs numpy reference", gl_ms, ref_ms, "numpy"))
    ds = rg.RenderSettings(ref_size, ref_size, 0, "rgba32f", cam, ground=True, shadow_lights=16)
    ds_obj = Object(sphere, "diffuse", {}, diffuse=irr)
    gl_ms, _ = timed(lambda: rg.render_scene([ds_obj], env, lights, ds), args.repeat)
    ref_ms, _ = timed(lambda: rr.render_reference([rr.Sphere((0, 0, 0), 1.0, ds_obj)], cam, ref_size, ref_size,
                                                  background=env, lights=lights, ground=True,
                                                  shadow_lights=16), 1)
    rows.append((f"sphere diffuse + ground, 64 lights (16 shadowed) {ref_size}^2, vs numpy", gl_ms, ref_ms,
                 "numpy"))

    print(f"{'scene':78s} {'ours ms':>9s} {'fps':>7s} {'baseline':>10s} {'ratio':>7s}")
    for name, ours, base, kind in rows:
        print(f"{name:78s} {ours:9.1f} {1000 / ours:7.1f} {base:8.1f}ms {base / ours:6.2f}x  ({kind})")
    print("ratio = baseline / ours (> 1: faster than the goal / the numpy reference)")


if __name__ == "__main__":
    main()

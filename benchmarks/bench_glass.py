"""Frame cost of the glass shaders (object.frag) against object.frag at another git revision, in one
interleaved run (minimum over rounds, so a burst of load from other processes hits both alike).

Scenes at 1024^2, 4x MSAA, grace probe: the teapot refraction + skybox of bench_render.py (an open mesh:
one interface, so the internal bounces do not run; goal < 50 ms a frame), a closed unit sphere with
`refraction` and `chromatic_dispersion` through two interfaces (the internal bounces), and through one,
and a glass cube (two interfaces: a flat-faced mesh follows total internal reflections, TIR_HOPS, and
draws a front-face pass too).
Timed: `SceneRenderer.draw()` + `ctx.finish()` of an uploaded scene (what the viewport pays per orbit step).

    python benchmarks/bench_glass.py [--baseline REV] [--rounds 9]
"""

from __future__ import annotations

import argparse
import os
import subprocess
from pathlib import Path

import OpenImageIO as oiio
from _common import interleaved_frame_ms

from nodeibl import gl
from nodeibl.algo import material as mat
from nodeibl.algo import mesh as meshalgo
from nodeibl.algo import render_gl as rg
from nodeibl.algo import shapes
from nodeibl.algo.camera import OrbitCamera
from nodeibl.algo.cubemap import latlong_to_cube
from nodeibl.datatypes import Cube, Object
from nodeibl.testing import run_node

REPO = Path(__file__).resolve().parent.parent


def shader_at(rev: str) -> str:
    """object.frag as committed at `rev`, includes expanded from the current package (benchmark only: it
    goes through gl's private source cache so the renderer compiles the old text)."""
    text = subprocess.run(["git", "-C", str(REPO), "show", f"{rev}:shaders/object.frag"], capture_output=True,
                          text=True, check=True).stdout
    return gl._INCLUDE.sub(lambda m: gl._expand(m.group(1), ("object.frag",)), text)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default="421abd2", help="git revision of the baseline object.frag")
    ap.add_argument("--rounds", type=int, default=9)
    args = ap.parse_args()
    probe = oiio.ImageBuf(str(REPO / "graphs/probes/grace.hdr")).get_pixels(oiio.FLOAT)
    env = Cube(latlong_to_cube(probe, 256))
    teapot = meshalgo.fit_unit_sphere(shapes.make("teapot", 16))
    sphere = run_node("Mesh", shape="sphere", subdivisions=64)[0]["mesh"]
    glass = {**mat.DEFAULTS, "fresnel": "dielectric"}
    scenes = {
        "teapot refraction + skybox (open: one)": Object(teapot, "refraction", {}, specular=env),
        "sphere refraction, two interfaces": Object(sphere, "refraction", glass, specular=env),
        "sphere dispersion, two interfaces": Object(sphere, "chromatic_dispersion", glass, specular=env),
        "sphere refraction, one interface": Object(sphere, "refraction", {**glass, "interfaces": "one"},
                                                   specular=env),
        "cube refraction, two (TIR hops)": Object(run_node("Mesh", shape="cube")[0]["mesh"], "refraction", glass,
                                                  specular=env),
    }
    settings = rg.RenderSettings(1024, 1024, 4, "rgba16f", OrbitCamera(yaw=30.0, pitch=20.0, distance=3.0, fov=45.0))
    ctx = gl.gl_context()
    renderers = {}
    for tag, source in (("baseline", shader_at(args.baseline)), ("now", None)):
        if source is None:
            gl._source_cache.pop("object.frag", None)
        else:
            gl._source_cache["object.frag"] = source
        gl._local.programs.clear()  # each renderer keeps the program it was built with
        for name, obj in scenes.items():
            r = rg.SceneRenderer([obj], env, None, settings)
            r.draw()  # compile, warm up
            ctx.finish()
            renderers[name, tag] = r
    gl._source_cache.pop("object.frag", None)
    gl._local.programs.clear()
    load0 = os.getloadavg()[0]
    best = interleaved_frame_ms(renderers, ctx, args.rounds)
    for r in renderers.values():
        r.release()
    print(f"{ctx.info.get('GL_RENDERER', '?')}, 1024^2, 4x MSAA; min of {args.rounds} interleaved rounds; load "
          f"average {load0:.2f} before, {os.getloadavg()[0]:.2f} after (1 min) on {os.cpu_count()} cores")
    print(f"{'scene':40s} {args.baseline + ' ms':>12s} {'now ms':>8s} {'now/base':>9s}")
    for name in scenes:
        b, n = best[name, "baseline"], best[name, "now"]
        print(f"{name:40s} {b:12.1f} {n:8.1f} {n / b:9.2f}")


if __name__ == "__main__":
    main()

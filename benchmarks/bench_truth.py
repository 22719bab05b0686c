"""Frame cost of the issue-13 shaders on this machine's GL (llvmpipe here), each against its baseline in one
interleaved run (minimum over rounds, so a burst of load from other processes hits every scene alike):

- pbr `quality = accurate` (per-pixel visible-normal filtered importance sampling plus the env lights;
  `accurate_samples` 64, the default, and 32) and `realtime` with its env lights against the plain split sum
  (`env_lights = 0`) on a unit sphere at 1024^2, 4x MSAA. Goal (issue 13): accurate <= 1 s a frame.
- refraction through two interfaces (back-face pass + march) against the single interface, same scene.

Timed: `SceneRenderer.draw()` + `ctx.finish()` of an uploaded scene (what the viewport pays per orbit step).

    python benchmarks/bench_truth.py [--size 1024] [--rounds 5]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from _common import interleaved_frame_ms

from nodeibl.algo import material as mat
from nodeibl.algo import render_gl as rg
from nodeibl.algo.camera import OrbitCamera
from nodeibl.algo.cubemap import latlong_to_cube
from nodeibl.algo.specular import prefilter
from nodeibl.datatypes import Cube, Object
from nodeibl.gl import gl_context
from nodeibl.testing import run_node

REPO = Path(__file__).resolve().parent.parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    probe = run_node("HDRLoad", path=str(REPO / "graphs" / "probes" / "uffizi.hdr"))[0]["image"]
    env = Cube(latlong_to_cube(probe.rgb, 128))
    levels, rough = prefilter(env.faces, 128, 6, 64)
    pre = Cube(levels[0], mips=tuple(levels[1:]), roughness=tuple(rough))
    sphere = run_node("Mesh", shape="sphere", subdivisions=64)[0]["mesh"]
    cam = OrbitCamera(0.0, 15.0, 3.0, 45.0)
    settings = rg.RenderSettings(width=args.size, height=args.size, samples=4, camera=cam)
    scenes = {
        "pbr realtime": {"shader": "pbr", "metallic": 1.0, "roughness": 0.3, "quality": "realtime"},
        "pbr split sum": {"shader": "pbr", "metallic": 1.0, "roughness": 0.3, "quality": "realtime",
                          "env_lights": 0},
        "pbr accurate": {"shader": "pbr", "metallic": 1.0, "roughness": 0.3, "quality": "accurate"},
        "pbr accurate 32": {"shader": "pbr", "metallic": 1.0, "roughness": 0.3, "quality": "accurate",
                            "accurate_samples": 32},
        "refraction one": {"shader": "refraction", "fresnel": "dielectric", "interfaces": "one"},
        "refraction two": {"shader": "refraction", "fresnel": "dielectric", "interfaces": "two"},
    }
    teapot = run_node("Mesh", shape="teapot", normalize=True)[0]["mesh"]
    renderers = {k: rg.SceneRenderer([Object(sphere, v["shader"], {**mat.DEFAULTS, **v}, specular=env,
                                             diffuse=env, prefiltered=pre)], env, None, settings)
                 for k, v in scenes.items()}
    for k in ("pbr realtime", "pbr split sum"):  # the teapot of bench_scale's chain (no ground here)
        scenes[f"{k} teapot"] = scenes[k]
        renderers[f"{k} teapot"] = rg.SceneRenderer([Object(teapot, "pbr", {**mat.DEFAULTS, **scenes[k]},
                                                           specular=env, diffuse=env, prefiltered=pre)],
                                                    env, None, settings)
    ctx = gl_context()
    for r in renderers.values():  # warm up: compile, shadow pass
        r.draw()
        ctx.finish()
    best = interleaved_frame_ms(renderers, ctx, args.rounds)
    for r in renderers.values():
        r.release()
    print(f"unit sphere, {args.size}^2, 4x MSAA, {ctx.info.get('GL_RENDERER', '?')}; min of {args.rounds} rounds")
    print(f"{'scene':20s} {'frame ms':>9s}  {'vs baseline':>11s}  goal")
    for k in scenes:
        base = ("pbr split sum teapot" if k.endswith("teapot") else "pbr split sum") if k.startswith("pbr") \
            else "refraction one"
        goal = "<= 1000 ms" if k.startswith("pbr accurate") else ""
        print(f"{k:20s} {best[k]:9.1f}  {best[k] / best[base]:10.2f}x  {goal}")


if __name__ == "__main__":
    main()

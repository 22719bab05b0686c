"""Glass (refraction, two interfaces) on closed meshes other than the sphere against the path tracer.

    python docs/glass_meshes.py [--shapes sphere cube ...] [--probe uffizi] [--size 48] [--spp 1024]
                                [--pictures DIR]

Same camera and comparison as docs/make_accuracy.py (yaw 0, pitch 15, distance 3, fov 45; RenderToFBO
at 8x box-filtered; Compare's per-pixel relative luminance RMS and luminance ratio over the covered pixels).
With --pictures: real-time | path traced | error map (+-25 % saturated) per mesh as PNGs.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from docs.make_accuracy import _exposure, display, realtime, traced  # noqa: E402
from nodeibl.algo import compare as cmp  # noqa: E402
from nodeibl.algo import pathtrace as pt  # noqa: E402
from nodeibl.datatypes import Image  # noqa: E402
from nodeibl.io.images import linear_to_srgb  # noqa: E402
from nodeibl.nodes.compose import grid  # noqa: E402
from nodeibl.testing import run_node  # noqa: E402
from nodeibl.writers import write_value  # noqa: E402

SHAPES = ["sphere", "cube", "icosahedron", "dodecahedron", "torus"]
GLASS = {"shader": "refraction", "eta": 1 / 1.5, "fresnel": "dielectric"}


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shapes", nargs="*", default=SHAPES)
    ap.add_argument("--probe", default="uffizi")
    ap.add_argument("--size", type=int, default=48)
    ap.add_argument("--spp", type=int, default=1024)
    ap.add_argument("--interfaces", default="two")
    ap.add_argument("--variant", default="llvm_ad_rgb" if pt.find_libllvm() else "scalar_rgb")
    ap.add_argument("--pictures", default="")
    args = ap.parse_args(argv)
    image = run_node("HDRLoad", path=str(ROOT / "graphs" / "probes" / f"{args.probe}.hdr"))[0]["image"]
    cube = run_node("CrossToCube", {"image": image}, layout="latlong", size=128)[0]["cube"]
    print(f"probe {args.probe}, {args.size}^2, {args.spp} spp ({args.variant}), interfaces {args.interfaces}")
    print(f"{'mesh':14s} {'lum ratio':>9s} {'RMS':>8s} {'PT noise':>8s}")
    for shape in args.shapes:
        t0 = time.perf_counter()
        mesh = run_node("Mesh", shape=shape, subdivisions=64 if shape in ("sphere", "torus") else 16)[0]["mesh"]
        obj = run_node("MaterialShader", {"mesh": mesh, "specular": cube},
                       **GLASS, interfaces=args.interfaces)[0]["object"]
        rt = realtime([obj], cube, args.size)
        truth, noise = traced([obj], cube, args.size, args.spp, args.variant)
        err, s = cmp.compare(rt, truth)
        print(f"{shape:14s} {s['luminance_ratio']:9.3f} {100 * s['rms']:7.1f}% {100 * noise:7.1f}%"
              f"   ({time.perf_counter() - t0:.0f} s)", flush=True)
        if args.pictures:
            out = Path(args.pictures)
            out.mkdir(parents=True, exist_ok=True)
            e = _exposure(truth)
            tiles = [(shape, display(rt, e)), ("path traced", display(truth, e)),
                     (f"RMS {100 * s['rms']:.0f} %", linear_to_srgb(cmp.heat_map(err, 0.25)))]
            write_value(Image(grid(tiles, 3, 1, 11, [0.02, 0.02, 0.02]), {"encoding": "display"}),
                        out / f"{shape}_{args.interfaces}.png")
            np.save(out / f"{shape}_{args.interfaces}_rt.npy", rt)
            np.save(out / f"{shape}_{args.interfaces}_pt.npy", truth)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))

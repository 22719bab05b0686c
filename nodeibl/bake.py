"""`nodeibl bake PROBE -o DIR`: the engine-ready IBL bundle (what cmgen / cmft produce), from one graph.

Why a graph: the bundle is HDRLoad -> CrossToCube -> SpecularConvolve + DiffuseConvolve evaluated by
the normal engine (same nodes, same cache, same errors), so bake costs what those nodes cost plus
the file writes. The graph is saved next to the files (`bake.json`) so any output can be re-made
with `nodeibl run`. Files:

    skybox.ktx2      the environment cube (level 0 only), RGBA16F (RGBA32F if half would overflow)
    specular.ktx2    GGX prefiltered cube, full mip chain, level i = roughness i / (levels - 1); with
                     `--target filament` r_i = 1 - sqrt(1 - i / (levels - 1)), so Filament's
                     lod = r (2 - r) (levels - 1) finds the lobe (the mapping is in the KTX2 metadata)
    irradiance.ktx2  E/pi cube (diffuse colour units)
    sh.json          nine SH coefficients: raw L_lm (R&H) and pre-scaled for a polynomial shader
    sh.glsl          the pre-scaled coefficients in a GLSL function (cmgen's --sh-shader style)
    brdf_lut.exr/png split-sum DFG table (R = scale, G = bias; row 0 = roughness 0, column = n.v)
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from .algo import sh as shm
from .errors import InputError, NodeiblError
from .graph import Graph
from .io.atomic import atomic_write_text

#: bake targets: the SpecularConvolve level mapping each one's shaders expect
TARGETS = {"generic": "linear", "filament": "filament"}
FILES = ("skybox.ktx2", "specular.ktx2", "irradiance.ktx2", "sh.json", "sh.glsl", "brdf_lut.exr", "brdf_lut.png",
         "bake.json")
#: polynomial P_i(n) of every SH row, so that Y_i = C_i * P_i (R&H eq. 3, `sh.ORDER`)
POLY = ("1.0", "n.y", "n.z", "n.x", "n.y * n.x", "n.y * n.z", "3.0 * n.z * n.z - 1.0", "n.z * n.x",
        "n.x * n.x - n.y * n.y")
_C = [math.sqrt(k / (4.0 * math.pi)) for k in (1.0, 3.0, 15.0, 5.0 / 4.0, 15.0 / 4.0)]
BASIS_CONST = np.array([_C[0], _C[1], _C[1], _C[1], _C[2], _C[2], _C[3], _C[2], _C[4]])


def build_graph(probe: str | Path, skybox_size: int = 0, specular_size: int = 256, irradiance_size: int = 32,
                samples: int = 128, base_dir: str | Path = ".", target: str = "generic") -> Graph:
    """The bake graph: load -> sky (CrossToCube) -> spec (SpecularConvolve, full chain) + diff."""
    if specular_size < 1:
        raise InputError(f"bake: specular size must be at least 1, got {specular_size}")
    if target not in TARGETS:
        raise InputError(f"bake: target '{target}': expected one of {', '.join(TARGETS)}")
    g = Graph(base_dir)
    levels = min(12, int(math.log2(specular_size)) + 1)
    g.add_node("HDRLoad", "load", {"path": str(Path(probe).resolve())})
    g.add_node("CrossToCube", "sky", {"size": skybox_size})
    g.add_node("SpecularConvolve", "spec", {"size": specular_size, "levels": levels, "samples": samples,
                                            "level_mapping": TARGETS[target]})
    g.add_node("DiffuseConvolve", "diff", {"size": irradiance_size})
    g.connect("load", "image", "sky", "image")
    g.connect("sky", "cube", "spec", "cube")
    g.connect("sky", "cube", "diff", "cube")
    return g


def prescaled_sh(coefficients: np.ndarray) -> np.ndarray:
    """(9, 3) c_i with E(n)/pi = sum c_i P_i(n): L_lm times A_l / pi times the basis constant.

    The same folding as Filament's cmgen (its sh.txt / IndirectLight::irradiance), so sh[0] is the
    mean radiance and the shader needs no constants (and no Lambertian 1/pi)."""
    c = np.asarray(coefficients, np.float64)
    return c * (shm.A_L[shm.BAND] / math.pi * BASIS_CONST)[:, None]


def sh_glsl(prescaled: np.ndarray) -> str:
    rows = ",\n".join(f"    vec3({r:.9g}, {g:.9g}, {b:.9g})" for r, g, b in prescaled)
    terms = "\n".join(f"        {'+ ' if i else '  '}sh[{i}] * ({p})" for i, p in enumerate(POLY))
    return (
        "// nodeibl bake: irradiance / pi from 9 SH coefficients (pre-scaled, cmgen style).\n"
        "// World axes: right-handed, +Y up, -Z forward. Multiply by the diffuse albedo.\n"
        f"const vec3 sh[9] = vec3[9](\n{rows}\n);\n\n"
        "vec3 irradianceSH(vec3 n) {\n"
        f"    return max(\n{terms},\n        vec3(0.0));\n}}\n"
    )


def sh_document(coefficients: np.ndarray) -> dict:
    doc = shm.sh_to_json(coefficients)
    pre = prescaled_sh(coefficients)
    doc["prescaled"] = [[float(v) for v in row] for row in pre]
    doc["prescaled_use"] = ("E(n)/pi = sum prescaled[i] * P[i](n), P = " + ", ".join(POLY) +
                            " (cmgen / Filament IndirectLight::irradiance(3, sh) convention)")
    return doc


def bake(probe: str | Path, out_dir: str | Path, skybox_size: int = 0, specular_size: int = 256,
         irradiance_size: int = 32, samples: int = 128, cache_dir: str | None = None,
         memory_limit: int = 2 * 2**30, orientation: str = "gl", target: str = "generic") -> dict[str, Any]:
    """Run the bake graph and write the bundle into `out_dir`; returns a summary (files, seconds).
    `orientation` "threejs" mirrors the KTX2 cubes for three.js's CubeTexture (see io/ktx2.py);
    `target` "filament" spaces the specular levels as Filament's shaders read them (TARGETS)."""
    from .io.images import write_image
    from .io.ktx2 import write_cube
    from .scheduler import Engine

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a folder")
    if orientation not in ("gl", "threejs"):
        raise InputError(f"bake: orientation '{orientation}': expected gl or threejs")
    if not Path(probe).is_file():
        raise InputError(f"{probe}: no such probe file")
    graph = build_graph(probe, skybox_size, specular_size, irradiance_size, samples, target=target)
    t0 = time.perf_counter()
    result = Engine(cache_dir=cache_dir, memory_limit=memory_limit).evaluate(graph, ["sky", "spec", "diff"])
    for nid, rep in result.errors():
        raise NodeiblError(f"bake: node '{nid}' ({graph.nodes[nid].type}): {rep.error}")
    t_nodes = time.perf_counter() - t0
    sky, spec = result.output("sky", "cube"), result.output("spec", "prefiltered")
    irr, coeffs = result.output("diff", "irradiance"), result.output("diff", "sh")
    lut = result.output("spec", "brdf_lut").pixels
    out.mkdir(parents=True, exist_ok=True)
    write_cube(out / "skybox.ktx2", sky, orientation=orientation)
    write_cube(out / "specular.ktx2", spec, orientation=orientation)
    write_cube(out / "irradiance.ktx2", irr, orientation=orientation)
    atomic_write_text(out / "sh.json", json.dumps(sh_document(coeffs.coefficients), indent=2) + "\n")
    atomic_write_text(out / "sh.glsl", sh_glsl(prescaled_sh(coeffs.coefficients)))
    lut3 = np.concatenate([lut[:, :, :2], np.zeros_like(lut[:, :, :1])], axis=2)
    write_image(out / "brdf_lut.exr", lut3)
    write_image(out / "brdf_lut.png", lut3, display_referred=True)  # raw values, no sRGB curve
    graph.output = "spec.prefiltered"
    atomic_write_text(out / "bake.json", graph.dumps())
    notes = [f"node '{nid}' ({graph.nodes[nid].type}): {m}" for nid, rep in result.reports.items()
             for m in rep.messages]
    return {"files": [str(out / f) for f in FILES], "nodes_seconds": t_nodes, "notes": notes,
            "total_seconds": time.perf_counter() - t0, "levels": len(spec.levels), "target": target,
            "roughness": list(spec.roughness),
            "sizes": {"skybox": sky.size, "specular": spec.size, "irradiance": irr.size}}


def add_bake_parser(sub: Any) -> None:
    """Register `nodeibl bake` on the command-line parser."""
    p = sub.add_parser("bake", help="write an engine-ready IBL bundle (KTX2 cubes, SH, DFG LUT) for a probe",
                       description="Bake PROBE into DIR: " + ", ".join(FILES[:-1]) + " (and bake.json, the graph).")
    p.add_argument("probe", help="light probe (.hdr/.exr; lat-long, cross, angular or strip)")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="folder for the bundle")
    p.add_argument("--skybox-size", type=int, default=0,
                   help="skybox face size (default 0: the probe's own resolution, no resampling loss or bloat)")
    p.add_argument("--specular-size", type=int, default=256, help="specular level-0 face size (default 256)")
    p.add_argument("--irradiance-size", type=int, default=32, help="irradiance face size (default 32)")
    p.add_argument("--samples", type=int, default=128, help="GGX samples per texel (default 128)")
    p.add_argument("--orientation", choices=("gl", "threejs"), default="gl",
                   help="KTX2 cube faces: gl (as GL samples nodeibl's right-handed world; default) or threejs "
                        "(mirrored for three.js CubeTexture, which samples at (-x, y, z))")
    p.add_argument("--target", choices=tuple(TARGETS), default="generic",
                   help="engine the specular mips are for: generic (level i = roughness i / (levels - 1), lod = "
                        "r (levels - 1), e.g. three.js-style shaders; default) or filament (Filament's "
                        "perceptualRoughnessToLod: lod = r (2 - r) (levels - 1))")
    p.add_argument("--cache-dir", help="on-disk cache shared between runs")
    p.add_argument("--memory-limit", type=float, default=2.0, metavar="GIB",
                   help="refuse probes whose pixels would need more than this (default 2 GiB)")
    p.add_argument("--debug", action="store_true", help=argparse.SUPPRESS)


def cmd_bake(args: argparse.Namespace) -> int:
    if args.memory_limit <= 0:
        raise InputError("bake: --memory-limit must be positive")
    summary = bake(args.probe, args.output, args.skybox_size, args.specular_size, args.irradiance_size,
                   args.samples, args.cache_dir, int(args.memory_limit * 2**30), args.orientation, args.target)
    for note in summary["notes"]:
        print(f"note: {note}", file=sys.stderr)
    for f in summary["files"]:
        print(f"wrote {f}", file=sys.stderr)
    print(f"baked in {summary['total_seconds']:.2f} s (nodes {summary['nodes_seconds']:.2f} s); specular "
          f"{summary['sizes']['specular']}^2 x {summary['levels']} levels", file=sys.stderr)
    return 0

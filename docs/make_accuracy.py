"""Regenerate docs/accuracy.md: the real-time shaders (RenderToFBO) against the path tracer (PathTrace).

    python docs/make_accuracy.py                 # all five probes, 96 px, 4096 spp (ennis 32768, grace 8192)
    python docs/make_accuracy.py --quick         # two probes, 48 px, 256 spp (a smoke run, noisier)
    python docs/make_accuracy.py --probes uffizi --size 128 --spp 4096
    python docs/make_accuracy.py --only pbr --spp 1024 --out /tmp/pbr.md   # pbr rows only (no shadows, no figure)
    python docs/make_accuracy.py --only pbr --cache /tmp/pt-cache --out /tmp/pbr.md  # keep the path-traced
                                                 # references between runs (.npy, never committed)

Each scene is a unit sphere (Mesh, 64 rings) lit by a probe, camera yaw 0, pitch 15, distance 3,
fov 45. RenderToFBO renders 8x the size without MSAA and is box-filtered (pixel-area averages, as the
path tracer's box filter gives). Numbers are Compare's, over the fully covered sphere pixels:
per-pixel relative luminance error RMS and mean, the luminance ratio (sum test / sum truth) and the
path tracer's own noise (two half-spp renders with distinct seeds: RMS of their relative difference / 2).
The shadow row is the integrated darkening of the ground (background minus catcher luminance summed
over the ground pixels next to no sphere pixel) of RenderToFBO's defaults over the path tracer's (whose
catcher treats the objects as pure occluders, as RenderToFBO's does).
Pictures (real-time | path traced | error map, +-10 % saturated) are written for the first probe.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from nodeibl.algo import compare as cmp  # noqa: E402
from nodeibl.algo import material as mat  # noqa: E402
from nodeibl.algo import pathtrace as pt  # noqa: E402
from nodeibl.algo import render_ref as rr  # noqa: E402
from nodeibl.algo.camera import OrbitCamera  # noqa: E402
from nodeibl.datatypes import Image  # noqa: E402
from nodeibl.io.images import linear_to_srgb  # noqa: E402
from nodeibl.nodes.compose import grid  # noqa: E402
from nodeibl.testing import run_node  # noqa: E402
from nodeibl.writers import write_value  # noqa: E402

SUPER = 8  # RenderToFBO renders SUPER x the size, box-filtered: 64 samples a pixel (4x leaves ~1 % on a mirror)
PROBES = ["ennis", "grace", "pisa", "uffizi", "wells"]
CAMERA = {"yaw": 0.0, "pitch": 15.0, "distance": 3.0, "fov": 45.0}
# (row name, MaterialShader params, diffuse method, issue-13 goal as text, goal check on (rms, ratio))
SCENES = [
    ("mirror (reflection)", {"shader": "reflection"}, "exact", "RMS <= 3.5 %",
     lambda r, q: r <= 0.035),
    ("diffuse exact", {"shader": "diffuse"}, "exact", "RMS <= 2.5 %, luminance within 1 %",
     lambda r, q: r <= 0.025 and abs(q - 1) <= 0.01),
    ("diffuse sh9", {"shader": "diffuse"}, "sh9", "(no goal)", None),
    ("diffuse sh9 windowed", {"shader": "diffuse"}, "sh9w", "(no goal: removes negative irradiance)", None),
    ("glass (refraction, eta 1/1.5, dielectric)", {"shader": "refraction", "eta": 1 / 1.5, "fresnel": "dielectric"},
     "exact", "RMS <= 30 %, luminance within 15 %", lambda r, q: r <= 0.30 and abs(q - 1) <= 0.15),
    ("pbr metal r 0.3 (realtime)", {"shader": "pbr", "metallic": 1.0, "roughness": 0.3}, "exact", "RMS <= 15 %",
     lambda r, q: r <= 0.15),
    ("pbr metal r 0.6 (realtime)", {"shader": "pbr", "metallic": 1.0, "roughness": 0.6}, "exact", "RMS <= 15 %",
     lambda r, q: r <= 0.15),
    ("pbr metal r 0.3 (accurate)", {"shader": "pbr", "metallic": 1.0, "roughness": 0.3, "quality": "accurate"},
     "exact", "RMS <= 6 %", lambda r, q: r <= 0.06),
    ("pbr metal r 0.6 (accurate)", {"shader": "pbr", "metallic": 1.0, "roughness": 0.6, "quality": "accurate"},
     "exact", "RMS <= 6 %", lambda r, q: r <= 0.06),
]


SHORT = {"mirror (reflection)": "mirror", "diffuse exact": "diffuse exact", "diffuse sh9": "diffuse sh9",
         "diffuse sh9 windowed": "sh9 windowed", "glass (refraction, eta 1/1.5, dielectric)": "glass",
         "pbr metal r 0.3 (realtime)": "metal 0.3", "pbr metal r 0.6 (realtime)": "metal 0.6",
         "pbr metal r 0.3 (accurate)": "metal 0.3 acc.", "pbr metal r 0.6 (accurate)": "metal 0.6 acc."}


def box_down(img: np.ndarray, k: int) -> np.ndarray:
    h, w, c = img.shape
    return img.reshape(h // k, k, w // k, k, c).mean(axis=(1, 3))


def realtime(objects, background, size, lights=None, ground=False) -> np.ndarray:
    inputs = {"objects": objects, "background": background}
    if lights is not None:
        inputs["lights"] = lights
    out, _ = run_node("RenderToFBO", inputs, width=SUPER * size, height=SUPER * size, samples=0,
                      format="rgba32f", ground=ground, **CAMERA)
    return box_down(out["image"].pixels.astype(np.float64), SUPER)


def set_super(k: int) -> None:
    """RenderToFBO's supersampling (`--super`): 1 shows what one sample a pixel leaves (the noise of
    `accurate` pbr's per-pixel sample sets that 8x averages out)."""
    global SUPER
    SUPER = k


def _cache_key(objects, probe: str, size: int, spp: int, seed: int, variant: str, ground: bool) -> str:
    """What a path-traced half depends on: the probe, the objects' Mitsuba BSDFs and mesh sizes, the render."""
    desc = {"probe": probe, "size": size, "spp": spp, "seed": seed, "variant": variant, "ground": ground,
            "camera": CAMERA, "bsdfs": [pt.bsdf_for(o) for o in objects],
            "meshes": [int(len(o.mesh.positions)) for o in objects]}
    return hashlib.sha1(json.dumps(desc, sort_keys=True).encode()).hexdigest()[:16]


def traced(objects, background, size, spp, variant, ground=False, cache: Path | None = None,
           probe: str = "") -> tuple[np.ndarray, float]:
    """(mean of two half-spp renders, their noise estimate at the full spp). With `cache`, each half is
    kept there as .npy under a key of what it depends on (so realtime and accurate rows share one truth)."""
    halves = []
    for seed in (1, 2):
        path = None
        if cache is not None:
            path = cache / f"{probe}-{_cache_key(objects, probe, size, spp, seed, variant, ground)}.npy"
            if path.exists():
                halves.append(np.load(path, allow_pickle=False).astype(np.float64))
                continue
        out, _ = run_node("PathTrace", {"objects": objects, "background": background}, width=size, height=size,
                          spp=max(1, spp // 2), seed=seed, max_depth=16, variant=variant, ground=ground, **CAMERA)
        halves.append(out["image"].pixels.astype(np.float64))
        if path is not None:
            cache.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(".tmp.npy")
            np.save(tmp, halves[-1].astype(np.float32), allow_pickle=False)
            tmp.replace(path)
    a, b = halves
    err, _ = cmp.compare(a, b)
    noise = float(np.sqrt(np.nanmean(err**2)) / 2) if np.isfinite(err).any() else float("nan")
    return (a + b) / 2, noise


def display(rgb: np.ndarray, exposure: float) -> np.ndarray:
    return linear_to_srgb(np.clip(rgb[..., :3] * 2.0**exposure, 0.0, 1.0)).astype(np.float32)


def _exposure(img: np.ndarray, covered: bool = True) -> float:
    """Stops that put the 95th-percentile luminance of the sphere's pixels (or the frame's) at 0.8."""
    y = img[..., :3] @ mat.LUMINANCE
    sel = img[..., 3] > 0.999 if covered and (img[..., 3] > 0.999).any() else np.ones(y.shape, bool)
    return float(np.log2(0.8 / max(float(np.percentile(y[sel], 95)), 1e-6)))


def darkening(img: np.ndarray, sky: np.ndarray, keep: np.ndarray) -> float:
    """Integrated shadow: background minus catcher luminance summed over the ground pixels kept (the
    path tracer's noise averages out here; its alpha, clipped at 0, would not)."""
    return float(((sky - img[..., :3]) @ mat.LUMINANCE)[keep].sum())


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--probes", nargs="*", default=PROBES)
    ap.add_argument("--size", type=int, default=96)
    ap.add_argument("--spp", type=int, default=4096)
    ap.add_argument("--probe-spp", nargs="*", default=["ennis=32768", "grace=8192"], metavar="PROBE=SPP",
                    help="per-probe spp overriding --spp (default ennis=32768 grace=8192: their small bright "
                    "windows keep 4096 spp at 1.6-3.4 %% noise on pbr, ennis 1.3-1.7 %% at 16384; issue 13 wants "
                    "the reference under 1.5 %%); --probe-spp with nothing after it: --spp everywhere")
    ap.add_argument("--scene-spp", nargs="*", default=["glass=32768"], metavar="WORD=SPP",
                    help="a lower bound on the spp of the scenes whose name contains WORD (default glass=32768: "
                    "refraction paths keep pisa, uffizi and wells at 1.6-2.5 %% noise at 4096 spp, grace 1.7 %% at "
                    "16384); --scene-spp with nothing after it: none")
    ap.add_argument("--cache", default="", help="folder keeping the path-traced halves (.npy) between runs "
                    "(e.g. /tmp/pt-cache; never committed)")
    ap.add_argument("--variant", default="llvm_ad_rgb" if pt.find_libllvm() else "scalar_rgb")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--levels", type=int, default=None, help="SpecularConvolve levels (default: the node's)")
    ap.add_argument("--specular-size", type=int, default=None,
                    help="SpecularConvolve size (default: the node's; the issue-10 chain takes 256)")
    ap.add_argument("--only", default="", help="run only the scenes whose name contains this (e.g. pbr); "
                    "skips the shadow scene and the figure unless it matches 'shadows'")
    ap.add_argument("--pictures", default="uffizi", help="the probe whose pictures go into the document")
    ap.add_argument("--super", type=int, default=SUPER, help="RenderToFBO supersampling (box-filtered)")
    ap.add_argument("--out", default=str(ROOT / "docs" / "accuracy.md"))
    args = ap.parse_args(argv)
    set_super(args.super)
    if args.quick:
        args.probes, args.size, args.spp = args.probes[:2] if args.probes != PROBES else ["uffizi", "grace"], 48, 256
    probe_spp = {k: int(v) for k, v in (e.split("=", 1) for e in args.probe_spp)}
    scene_spp = {k: int(v) for k, v in (e.split("=", 1) for e in args.scene_spp)}
    if args.quick:
        probe_spp, scene_spp = {}, {}
    cache = Path(args.cache) if args.cache else None
    if args.pictures not in args.probes:
        args.pictures = args.probes[0]
    t0 = time.perf_counter()
    fig_dir = ROOT / "docs" / "figures" / "accuracy"
    sphere = run_node("Mesh", shape="sphere", subdivisions=64)[0]["mesh"]
    scenes = [sc for sc in SCENES if args.only in sc[0]]
    shadows = args.only in "shadows (RenderToFBO defaults)"
    rows: dict[str, list[dict]] = {name: [] for name, *_ in scenes}
    rows["shadows (RenderToFBO defaults)"] = []
    tiles: list[tuple[str, np.ndarray]] = []
    for probe in args.probes:
        image = run_node("HDRLoad", path=str(ROOT / "graphs" / "probes" / f"{probe}.hdr"))[0]["image"]
        cube = run_node("CrossToCube", {"image": image}, layout="latlong", size=128)[0]["cube"]
        irr = {m: run_node("DiffuseConvolve", {"cube": cube}, method=m[:3] if m != "exact" else m, size=32,
                           window="auto" if m == "sh9w" else "off")[0]["irradiance"]
               for m in ("exact", "sh9", "sh9w")}
        spec = {k: v for k, v in (("levels", args.levels), ("size", args.specular_size)) if v is not None}
        pre = run_node("SpecularConvolve", {"cube": cube}, **spec)[0]["prefiltered"]
        for name, params, method, _, _ in scenes:
            obj = run_node("MaterialShader", {"mesh": sphere, "specular": cube, "diffuse": irr[method],
                                              "prefiltered": pre}, **params)[0]["object"]
            rt = realtime([obj], cube, args.size)
            spp = max([probe_spp.get(probe, args.spp)] + [v for k, v in scene_spp.items() if k in name])
            truth, noise = traced([obj], cube, args.size, spp, args.variant, cache=cache, probe=probe)
            err, s = cmp.compare(rt, truth)
            rows[name].append({"probe": probe, "rms": s["rms"], "mean": s["mean"], "nrms": s["rms_normalized"],
                               "ratio": s["luminance_ratio"], "noise": noise})
            print(f"{probe:7s} {name:42s} rms {100 * s['rms']:6.2f} %  mean {100 * s['mean']:+6.2f} %  "
                  f"lum ratio {s['luminance_ratio']:.3f}  noise {100 * noise:.2f} %", flush=True)
            if probe == args.pictures:
                exposure = _exposure(truth)
                tiles += [(SHORT[name], display(rt, exposure)), ("path traced", display(truth, exposure)),
                          (f"RMS {100 * s['rms']:.0f} %", linear_to_srgb(cmp.heat_map(err, 0.1)))]
        if not shadows:
            continue
        # shadows: a diffuse sphere on the catcher, 64 median-cut lights, RenderToFBO's shadow defaults
        obj = run_node("MaterialShader", {"mesh": sphere, "diffuse": irr["exact"]}, shader="diffuse")[0]["object"]
        lights = run_node("MedianCut", {"image": image}, count=64)[0]["lights"]
        rt = realtime([obj], cube, args.size, lights, ground=True)
        truth, noise = traced([obj], cube, args.size, probe_spp.get(probe, args.spp), args.variant, ground=True,
                              cache=cache, probe=probe)
        cam = OrbitCamera(**CAMERA)
        cov = rr.render_reference([rr.Sphere((0, 0, 0), 1.0, obj)], cam, args.size, args.size, supersample=4)[..., 3]
        near = cov > 0
        for ax in (0, 1):
            near |= np.roll(near, 1, ax) | np.roll(near, -1, ax)
        keep = ~near & (pt.ground_coverage(cam, args.size, args.size, *sphere.bounds.astype(np.float64)) > 0.999)
        sky = pt.sky(cube, cam, args.size, args.size)
        d_rt, d_pt = darkening(rt, sky, keep), darkening(truth, sky, keep)
        q = d_rt / d_pt if d_pt > 0 else float("nan")
        rows["shadows (RenderToFBO defaults)"].append({"probe": probe, "ratio": q, "noise": noise})
        print(f"{probe:7s} shadows: darkening real-time {d_rt:.1f} / path traced {d_pt:.1f} = {q:.3f}", flush=True)
        if probe == args.pictures:
            exposure = _exposure(truth, covered=False)
            tiles += [("shadows", display(rt, exposure)), ("path traced", display(truth, exposure)),
                      ("difference", linear_to_srgb(cmp.heat_map(
                          np.where(keep, rt[..., 3] - truth[..., 3], np.nan), 0.1)))]
    if len(scenes) == len(SCENES) and shadows:
        fig_dir.mkdir(parents=True, exist_ok=True)
        sheet = grid(tiles, 3, 4, 11, [0.02, 0.02, 0.02])
        write_value(Image(sheet, {"encoding": "display"}), fig_dir / "accuracy.png")
    write_markdown(Path(args.out), rows, args, time.perf_counter() - t0)
    print(f"wrote {args.out} (and the figure unless --only) in {time.perf_counter() - t0:.0f} s")
    return 0


def _spp_note(args) -> str:
    extra = [e.replace("=", " ") for e in args.probe_spp if e.split("=", 1)[0] in args.probes] if not args.quick else []
    if not args.quick:
        extra += [f"{w} scenes at least {n}" for w, n in (e.split("=", 1) for e in args.scene_spp)]
    return f" ({', '.join(extra)})" if extra else ""


def _pct(v: float) -> str:
    return f"{100 * v:.1f} %"


def write_markdown(path: Path, rows: dict, args, seconds: float) -> None:
    goals = {name: (goal, check) for name, _, _, goal, check in SCENES}
    lines = ["# Accuracy: real-time shaders against the path tracer", "",
             "Generated by `python docs/make_accuracy.py` (do not edit by hand). Unit sphere (64 rings), "
             f"probes {', '.join(args.probes)}, {args.size}x{args.size} pixels, "
             f"PathTrace {args.spp} spp{_spp_note(args)} "
             f"({args.variant}), RenderToFBO at {SUPER}x box-filtered. Per-pixel relative luminance error over "
             "the fully covered sphere pixels; `noise` is the path tracer's own (the floor below which no number means "
             f"anything). Run time {seconds:.0f} s on a shared 2-core machine.", "",
             "| scene | probe | RMS | mean | luminance ratio | RGB RMS / mean | PT noise | goal | met |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, entries in rows.items():
        if name.startswith("shadows"):
            continue
        goal, check = goals[name]
        for e in entries:
            met = "" if check is None else ("yes" if check(e["rms"], e["ratio"]) else "**no**")
            lines.append(f"| {name} | {e['probe']} | {_pct(e['rms'])} | {100 * e['mean']:+.1f} % | "
                         f"{e['ratio']:.3f} | {_pct(e['nrms'])} | {_pct(e['noise'])} | {goal} | {met} |")
    lines += ["", "RMS is the per-pixel relative luminance error (Compare's `rms`, which dark pixels inflate); "
              "RGB RMS / mean is Compare's `rms_normalized` (which bright, aliased pixels dominate). Goals are "
              "judged on the first.", "",
              "Shadows: a diffuse unit sphere on the shadow catcher, 64 median-cut lights, RenderToFBO's "
              "defaults (16 shadowed, `shadow_rest = cluster`). Integrated darkening = background minus catcher "
              "luminance summed over the ground pixels not next to the sphere; real-time over path traced, goal "
              "within +-10 %.", "", "| probe | darkening ratio | met |", "|---|---|---|"]
    for e in rows["shadows (RenderToFBO defaults)"]:
        met = "yes" if abs(e["ratio"] - 1) <= 0.10 else "**no**"
        lines.append(f"| {e['probe']} | {e['ratio']:.3f} | {met} |")
    lines += ["", f"Pictures for {args.pictures} (real-time | path traced | error map, white = equal, "
              "red = brighter, blue = darker, saturated at +-10 %):", "",
              "![accuracy](figures/accuracy/accuracy.png)", "",
              "How the path tracer maps each shader to a material, and which mappings are approximations, is in "
              "the PathTrace node's doc ([nodes.md](nodes.md)).", ""]
    from nodeibl.io.atomic import atomic_write_text

    atomic_write_text(path, "\n".join(lines))


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))

"""DiffuseConvolve timings: sh9 on a 2048x1024 probe and `exact` at 32^2 faces, against the seed
report's HDRShop diffuse convolution (1536 s for a 252x127 map, section 4.1); SpecularConvolve at
256^2 (default levels and samples) on its GPU pass and on the numpy reference, interleaved (goal:
the GPU pass <= 1 s on llvmpipe), and the GPU pass with one sample count at every level (the chain
before issue 13's `specular.level_samples`). One run prints a table.

    /work/venv/bin/python benchmarks/bench_convolve.py
"""

from __future__ import annotations

import statistics
from pathlib import Path

import numpy as np
from _common import run_times, upsampled_probe

from nodeibl.algo import cubemap, irradiance, sh, specular

PROBE = Path(__file__).resolve().parent.parent / "graphs" / "probes" / "grace.hdr"
SEED_SECONDS = 1536.0


def best_of(fn, repeat: int) -> float:
    """Median of `repeat` timed calls after a warm-up."""
    return statistics.median(run_times(fn, repeat))


def big_probe() -> np.ndarray:
    """The bundled 256x128 probe up-sampled (bilinear) to 2048x1024: real content at benchmark size."""
    return upsampled_probe(PROBE)[1]


def main() -> None:
    img = big_probe()
    cube128 = cubemap.latlong_to_cube(img, 128, "auto")

    def sh9() -> None:
        sh.irradiance_cube(sh.project_latlong(img), 32)

    def exact_ll() -> None:
        d, p = irradiance.latlong_source(img, 64)
        irradiance.irradiance(d, p, cubemap.face_directions(32))

    def exact_cube() -> None:
        irradiance.exact_cube(cube128, 32, 32)

    def spec() -> None:
        specular.prefilter(cube128, 128, 6, 128)

    from nodeibl import registry
    from nodeibl.context import CancelToken, ComputeContext
    from nodeibl.datatypes import Cube
    from nodeibl.testing import coerce_params

    registry.catalogue()
    cube512 = Cube(cubemap.latlong_to_cube(img, 512, "bilinear"))

    def spec_node(backend: str) -> None:  # as `nodeibl run` computes it: default levels and samples
        ctx = ComputeContext("bench", "SpecularConvolve", Path("."), CancelToken(), diagnostics=False)
        registry.get("SpecularConvolve")().compute(
            ctx, {"cube": cube512}, coerce_params("SpecularConvolve", {"size": 256, "backend": backend}))

    def flat_gpu() -> None:  # the chain before issue 13's per-level schedule: `samples` at every level
        keep = specular.level_samples
        specular.level_samples = lambda samples, level: samples
        try:
            spec_node("gpu")
        finally:
            specular.level_samples = keep

    gpu, cpu, flat = [], [], []
    spec_node("gpu")
    for _ in range(3):  # interleaved
        gpu.append(best_of(lambda: spec_node("gpu"), 1))
        flat.append(best_of(flat_gpu, 1))
        cpu.append(best_of(lambda: spec_node("numpy"), 1))

    rows = [
        ("sh9, 2048x1024 lat-long -> 32^2 faces", best_of(sh9, 9), 0.050, True),
        ("exact, 2048x1024 lat-long -> 32^2 faces", best_of(exact_ll, 3), 1.0, True),
        ("exact, 128^2 cube -> 32^2 faces", best_of(exact_cube, 3), 1.0, True),
        ("GGX prefilter 128^2, 6 levels, 128 samples", best_of(spec, 1), None, False),
        ("SpecularConvolve 256^2 from 512^2, GPU pass", min(gpu), 1.0, False),
        ("SpecularConvolve 256^2 from 512^2, numpy", min(cpu), None, False),
        ("  same, GPU, 128 samples at every level", min(flat), None, False),
    ]
    print(f"{'case':46s} {'ours':>10s} {'goal':>8s} {'vs seed 1536 s':>16s}")
    for name, t, goal, diffuse in rows:
        g = f"{goal * 1e3:.0f} ms" if goal is not None else "-"
        ok = "" if goal is None else ("  ok" if t < goal else "  MISSED")
        ratio = f"{SEED_SECONDS / t:14.0f}x" if diffuse else f"{'(not in seed)':>15s}"
        print(f"{name:46s} {t * 1e3:8.1f} ms {g:>8s} {ratio}{ok}")
    err = irradiance.relative_rms(sh.irradiance_cube(sh.project_latlong(img), 32),
                                  irradiance.exact_latlong(img, 32), cubemap.texel_solid_angles(32))
    print(f"sh9 vs exact relative RMS on this probe: {err:.4f}")
    print(f"SpecularConvolve GPU vs numpy, same run: {min(cpu) / min(gpu):.1f}x faster")
    print(f"SpecularConvolve GPU, per-level samples vs one count for all levels: {min(gpu) / min(flat):.2f}x the time")


if __name__ == "__main__":
    main()

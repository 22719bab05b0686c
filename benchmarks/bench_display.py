"""DisplayTransform (ACES 2.0 SDR view of OCIO's built-in config) on a 2048x1024 probe against the bare
OpenColorIO CPU processor applied to the same pixels in one call (one thread). Interleaved, one run.

    python benchmarks/bench_display.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from nodeibl.algo import ocio
from nodeibl.datatypes import Image
from nodeibl.testing import run_node

PROBE = Path(__file__).resolve().parent.parent / "graphs" / "probes" / "grace.hdr"
VIEW = "ACES 2.0 - SDR 100 nits (Rec.709)"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    src = oiio.ImageBuf(str(PROBE))
    big = oiio.ImageBufAlgo.resize(src, roi=oiio.ROI(0, 2048, 0, 1024, 0, 1, 0, 3))
    px = np.ascontiguousarray(big.get_pixels(oiio.FLOAT)[:, :, :3], np.float32)
    img = Image(px)
    sel = ocio.resolve("ocio://default", view=VIEW)
    cpu = ocio.processor(sel).getDefaultCPUProcessor()
    ours, bare = [], []
    out = None
    for _ in range(args.repeat):
        t = time.perf_counter()
        out, _ = run_node("DisplayTransform", {"image": img}, config="ocio://default", view=VIEW)
        ours.append(time.perf_counter() - t)
        ref = px.copy()
        t = time.perf_counter()
        cpu.applyRGB(ref)
        bare.append(time.perf_counter() - t)
    exact = ocio.apply(sel, px, exact=True)
    err = float(np.abs(out["image"].pixels - exact).max())
    a, b = statistics.median(ours), statistics.median(bare)
    print(f"2048x1024 {PROBE.name} (OIIO resize), {VIEW}; median of {args.repeat}; {os.cpu_count()} CPUs")
    print(f"{'case':<48}{'ms':>10}")
    print(f"{'DisplayTransform node (threaded, + checks)':<48}{a * 1e3:>10.1f}")
    print(f"{'bare OCIO CPU processor, one applyRGB call':<48}{b * 1e3:>10.1f}")
    print(f"{'ratio node / bare':<48}{a / b:>10.2f}")
    print(f"{'max |node - exact OCIO processor| (goal 2e-3)':<48}{err:>10.2e}")


if __name__ == "__main__":
    main()

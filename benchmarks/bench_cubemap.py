"""CrossToCube speed and round-trip accuracy against py360convert (pip install py360convert).

Prints one table: lat-long 2048x1024 -> 512^2 faces (ours cold = first call with the geometry plan
built, warm = plan cached, as in an interactive session) vs `py360convert.e2c(face_w=512,
mode="bilinear")` on the same data; then the lat-long -> cube -> lat-long round trip on every bundled
probe (mean luminance sMAPE), ours vs py360convert's e2c + c2e.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from nodeibl import registry
from nodeibl.algo import cubemap as cm
from nodeibl.datatypes import Image
from nodeibl.testing import run_node

PROBES = Path(__file__).resolve().parents[1] / "graphs" / "probes"


def _best(fn, repeat: int = 5) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def _smape(a: np.ndarray, b: np.ndarray) -> float:
    w = np.array([0.2125, 0.7154, 0.0721])
    la, lb = a[..., :3] @ w, b[..., :3] @ w
    den = np.abs(la) + np.abs(lb)
    return float(np.mean(np.where(den > 0, 2 * np.abs(la - lb) / np.where(den > 0, den, 1), 0)))


def main() -> None:
    import py360convert

    rng = np.random.default_rng(0)
    probe = oiio.ImageBuf(str(PROBES / "uffizi.hdr")).get_pixels(oiio.FLOAT)
    # a 2048x1024 probe: the bundled one upsampled, plus noise so nothing is flat
    big = cm.sample_latlong(probe, cm.latlong_directions(2048, 1024, np.float32))
    big = (big * (1 + 0.1 * rng.standard_normal(big.shape))).astype(np.float32)
    image = Image(big)
    registry.catalogue()  # import the node modules outside the timings

    t0 = time.perf_counter()
    run_node("CrossToCube", {"image": image}, layout="latlong", size=512, filter="bilinear")
    cold = time.perf_counter() - t0
    warm = _best(lambda: run_node("CrossToCube", {"image": image}, layout="latlong", size=512,
                                  filter="bilinear"))
    theirs = _best(lambda: py360convert.e2c(big, face_w=512, mode="bilinear"), repeat=3)
    print("CrossToCube lat-long 2048x1024 -> 6 x 512^2, bilinear (best of runs, seconds)")
    print(f"{'':28s}{'ours':>10s}{'py360convert':>14s}{'speed-up':>10s}")
    print(f"{'cold (plan built)':28s}{cold:10.4f}{theirs:14.4f}{theirs / cold:9.1f}x")
    print(f"{'warm (plan cached)':28s}{warm:10.4f}{theirs:14.4f}{theirs / warm:9.1f}x   goal >= 5x")
    area = _best(lambda: cm.latlong_to_cube(big, 32, "area"), repeat=3)
    print(f"{'area filter -> 6 x 32^2':28s}{area:10.4f}")

    print("\nRound trip lat-long -> cube (face = width/4) -> lat-long, mean luminance sMAPE (lower is better)")
    print(f"{'probe':12s}{'ours':>10s}{'py360convert':>14s}")
    for path in sorted(PROBES.glob("*.hdr")):
        if "angular" in path.name:
            continue
        img = oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT)
        h, w = img.shape[:2]
        ours = cm.cube_to_latlong(cm.latlong_to_cube(img, w // 4), w)
        dice = py360convert.e2c(img, face_w=w // 4, mode="bilinear", cube_format="dice")
        back = py360convert.c2e(dice, h, w, mode="bilinear", cube_format="dice")
        print(f"{path.stem:12s}{_smape(img, ours):10.4f}{_smape(img, back):14.4f}")


if __name__ == "__main__":
    main()

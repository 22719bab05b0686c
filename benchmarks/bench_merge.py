"""MergeExposures against OpenCV's createCalibrateDebevec + createMergeDebevec (and Robertson).

For every bundled lat-long probe: seven synthetic 8-bit brackets two stops apart through a non-sRGB
camera curve (`merge.filmic_response`), merged by ours and by OpenCV. Accuracy: RMS of the
ln-luminance error after the best global scale, over the pixels some bracket exposes (both
methods see the same pixels), and over all pixels. Time: calibrate + merge, ours and OpenCV
interleaved round by round (min over rounds; the machine is shared), as a ratio from this run.

Usage: python benchmarks/bench_merge.py [rounds]   (default 3; needs opencv-python-headless)
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from nodeibl.algo import merge as mg
from nodeibl.io.images import read_image

PROBES = Path(__file__).resolve().parents[1] / "graphs" / "probes"
TIMES = [2.0 ** (2 * j) for j in range(-3, 4)]


log_rms = mg.log_luminance_rms


def ours(shots: list[np.ndarray], response: str) -> np.ndarray:
    return mg.merge_exposures([s / 255.0 for s in shots], TIMES, response)[0]


def opencv(shots: list[np.ndarray], response: str) -> np.ndarray:
    bgr = [np.ascontiguousarray(s[:, :, ::-1]) for s in shots]
    t = np.array(TIMES, np.float32)
    if response == "debevec":
        curve = cv2.createCalibrateDebevec().process(bgr, t)
        return cv2.createMergeDebevec().process(bgr, t, curve)[:, :, ::-1]
    curve = cv2.createCalibrateRobertson().process(bgr, t)
    return cv2.createMergeRobertson().process(bgr, t, curve)[:, :, ::-1]


def main(rounds: int) -> None:
    print(f"load average {os.getloadavg()[0]:.1f}; {rounds} rounds; 7 brackets 2 stops apart, 8-bit")
    print(f"{'probe':8} {'response':9} {'ours rms':>9} {'cv rms':>9} {'ours all':>9} {'cv all':>9} "
          f"{'ours ms':>8} {'cv ms':>8} {'time ratio':>10}")
    for path in sorted(PROBES.glob("*.hdr")):
        if "angular" in path.stem:
            continue
        radiance = read_image(path, 1 << 30)[0][:, :, :3]
        shots = mg.synthetic_brackets(radiance, TIMES)
        zi = np.stack([s.reshape(-1, 3) for s in shots])
        seen = ((zi > 0) & (zi < 255)).any(axis=0).all(axis=1).reshape(radiance.shape[:2])
        everything = np.ones_like(seen)
        for response in ("debevec", "robertson"):
            best = {"ours": np.inf, "cv": np.inf}
            result = {}
            for _ in range(rounds):
                for name, fn in (("ours", ours), ("cv", opencv)):
                    t0 = time.perf_counter()
                    result[name] = fn(shots, response)
                    best[name] = min(best[name], time.perf_counter() - t0)
            print(f"{path.stem:8} {response:9} {log_rms(result['ours'], radiance, seen):9.4f} "
                  f"{log_rms(result['cv'], radiance, seen):9.4f} {log_rms(result['ours'], radiance, everything):9.4f} "
                  f"{log_rms(result['cv'], radiance, everything):9.4f} {best['ours'] * 1e3:8.1f} "
                  f"{best['cv'] * 1e3:8.1f} {best['ours'] / best['cv']:10.2f}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3)

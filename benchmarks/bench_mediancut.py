"""MedianCut timings: 256 median-cut lights on a 2048x1024 probe (goal < 50 ms), and 16 variance-cut
lights on a 256x128 probe against colour-hdri's Viriyothai 2009 implementation (goal >= 50x faster).

colour-hdri is only this benchmark's baseline (`/work/venv/bin/pip install colour-hdri`). Note that
its version has no cos(latitude) weighting (pixels near the poles count as much as at the equator)
and tries every cut by recomputing each half's variance from scratch; ours weights by solid angle
and evaluates all cuts of a region at once from summed-area tables.

    /work/venv/bin/python benchmarks/bench_mediancut.py
"""

from __future__ import annotations

import statistics
import time
import warnings
from pathlib import Path

from _common import run_times, upsampled_probe

from nodeibl.algo import mediancut

PROBE = Path(__file__).resolve().parent.parent / "graphs" / "probes" / "grace.hdr"


def timed(fn, repeat: int) -> float:
    """Median of `repeat` timed calls after a warm-up."""
    return statistics.median(run_times(fn, repeat))


def main() -> None:
    small, big = upsampled_probe(PROBE)

    t_med = timed(lambda: mediancut.median_cut(big, 256, "median"), 7)
    t_var_big = timed(lambda: mediancut.median_cut(big, 256, "variance"), 3)
    t_var = timed(lambda: mediancut.median_cut(small, 16, "variance"), 7)

    print(f"{'case':52s} {'ours':>10s} {'baseline':>11s} {'ratio':>9s}  goal")
    print(f"{'median, 256 lights, 2048x1024':52s} {t_med * 1e3:7.1f} ms {'-':>11s} {'-':>9s}  < 50 ms "
          f"{'ok' if t_med < 0.05 else 'MISSED'}")
    print(f"{'variance, 256 lights, 2048x1024 (no goal)':52s} {t_var_big * 1e3:7.1f} ms {'-':>11s} {'-':>9s}")
    try:
        with warnings.catch_warnings():  # colour warns that matplotlib is missing; irrelevant here
            warnings.simplefilter("ignore")
            from colour_hdri import light_probe_sampling_variance_minimization_Viriyothai2009 as theirs
    except ImportError:
        print(f"{'variance, 16 lights, 256x128':52s} {t_var * 1e3:7.1f} ms   (colour-hdri not installed)")
        return
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t = time.perf_counter()
        lights = theirs(small, 16)
        t_theirs = time.perf_counter() - t
    ratio = t_theirs / t_var
    print(f"{'variance, 16 lights, 256x128 vs colour-hdri':52s} {t_var * 1e3:7.1f} ms {t_theirs:9.2f} s "
          f"{ratio:8.0f}x  >= 50x {'ok' if ratio >= 50 else 'MISSED'}")
    print(f"(colour-hdri returned {len(lights)} lights; it has no cos-latitude weighting)")


if __name__ == "__main__":
    main()

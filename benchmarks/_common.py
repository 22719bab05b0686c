"""What the benchmark scripts share: the timing loop and the benchmark-size probe.

Imported by bare name (`python benchmarks/bench_x.py` puts this folder on `sys.path`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np


def run_times(fn: Callable[[], object], repeat: int) -> list[float]:
    """Wall times in seconds of `repeat` calls of `fn`, after one warm-up call (geometry tables, BLAS
    threads, shader compiles are paid there)."""
    fn()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return times


def upsampled_probe(path: Path, width: int = 2048) -> tuple[np.ndarray, np.ndarray]:
    """(the bundled probe's RGB, it up-sampled bilinearly to width x width/2): real content at benchmark size."""
    import OpenImageIO as oiio

    from nodeibl.algo import cubemap

    small = oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT)[:, :, :3]
    return small, cubemap.sample_latlong(small, cubemap.latlong_directions(width, width // 2, np.float32))


def interleaved_frame_ms(renderers: dict, ctx, rounds: int) -> dict:
    """Best frame time in ms of each renderer (`draw()` + `ctx.finish()`), drawn round by round in
    turn so that every one sees the same machine load."""
    best = {key: float("inf") for key in renderers}
    for _ in range(max(1, rounds)):
        for key, r in renderers.items():
            t = time.perf_counter()
            r.draw()
            ctx.finish()
            best[key] = min(best[key], (time.perf_counter() - t) * 1000)
    return best

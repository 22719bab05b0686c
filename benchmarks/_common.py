"""What the benchmark scripts share: the timing loop and the benchmark-size probe.

Imported by bare name (`python benchmarks/bench_x.py` puts this folder on `sys.path`).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def ensure_bytecode() -> None:
    """Compile nodeibl's modules to __pycache__ once, as a user's first run (or `pip install`) does.

    Why: an environment with PYTHONDONTWRITEBYTECODE=1 (the development VM sets it) never writes
    .pyc files, so every `nodeibl` process timed here would compile ~60 modules from source first
    (0.1-0.2 s a run) — a cost no user pays after their first run. Children inherit the variable; it
    only stops writing, so compiled files written here are then read."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(ROOT / "nodeibl"), str(ROOT / "nodes")],
                   env=env, check=True, stdout=subprocess.DEVNULL)


def idle_fraction(dt: float = 1.0) -> float:
    """Share of all CPUs' time idle over dt seconds (/proc/stat), to start a timed run on idle cores."""
    def read() -> tuple[int, int]:
        with open("/proc/stat") as fh:
            v = [int(x) for x in fh.readline().split()[1:]]
        return v[3] + v[4], sum(v)

    i0, t0 = read()
    time.sleep(dt)
    i1, t1 = read()
    return (i1 - i0) / max(1, t1 - t0)


def wait_quiet(max_wait: float, dt: float = 1.0) -> bool:
    """Wait until the machine is >= 90 % idle over dt seconds (other sessions' work), at most max_wait
    seconds; returns whether it was."""
    end = time.monotonic() + max_wait
    while time.monotonic() < end:
        if idle_fraction(dt) >= 0.9:
            return True
    return False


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

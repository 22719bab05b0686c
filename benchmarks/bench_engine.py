"""Engine benchmarks (issue 2), one run, ratios printed.

1. Scheduler overhead: a 1,000-node chain of trivial nodes, full cached re-evaluation (goal < 20 ms).
2. HDRLoad of a 2048x1024 RLE .hdr vs a bare OpenImageIO read of the same file (goal <= 1.1x), as
   `nodeibl run` computes it (luminance stats only with --report: also timed, for reference).

    python benchmarks/bench_engine.py
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from _common import run_times  # noqa: E402  (benchmarks/ is on sys.path when run as a script)

from nodeibl.datatypes import Image  # noqa: E402
from nodeibl.graph import Graph  # noqa: E402
from nodeibl.io.images import write_image  # noqa: E402
from nodeibl.params import Float  # noqa: E402
from nodeibl.registry import BUILTINS, Input, NodeType, Output  # noqa: E402
from nodeibl.scheduler import Engine  # noqa: E402
from nodeibl.testing import run_node  # noqa: E402


class BenchPass(NodeType):
    type_name = "BenchPass"
    doc = "trivial node for the scheduler benchmark"
    inputs = (Input("a", "image", optional=True),)
    outputs = (Output("image", "image"),)
    params = (Float("k", 0.0, "unused"),)
    _tiny = Image(np.zeros((1, 1, 3), np.float32))

    def compute(self, ctx: Any, inputs: dict, params: dict) -> dict:
        return {"image": inputs["a"] if inputs["a"] is not None else self._tiny}


REGISTRY = BUILTINS.extended(BenchPass)  # the built-ins plus BenchPass (nothing added to BUILTINS)


def best(fn, repeat: int = 7) -> float:
    return min(run_times(fn, repeat))


def bench_scheduler(n: int = 1000) -> tuple[float, float, float]:
    g = Graph(registry=REGISTRY)
    g.add_node("BenchPass", "n0")
    for i in range(1, n):
        g.add_node("BenchPass", f"n{i}")
        g.connect(f"n{i - 1}", "image", f"n{i}", "a")
    eng = Engine()
    t = time.perf_counter()
    eng.evaluate(g, f"n{n - 1}")
    first = time.perf_counter() - t
    cached = best(lambda: eng.evaluate(g, f"n{n - 1}"))
    g.set_param(f"n{n - 1}", "k", 1.0)
    last_changed = best(lambda: (g.set_param(f"n{n - 1}", "k", time.perf_counter()), eng.evaluate(g, f"n{n - 1}")))
    return first, cached, last_changed


def bench_hdr() -> tuple[float, float, float]:
    import OpenImageIO as oiio

    src, _ = run_node("HDRLoad", path=str(ROOT / "graphs" / "probes" / "uffizi.hdr"))
    px = src["image"].pixels
    big = np.repeat(np.repeat(px, 8, axis=0), 8, axis=1)  # 2048 x 1024
    big = big * np.random.default_rng(0).uniform(0.9, 1.1, big.shape).astype(np.float32)
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "big.hdr"
        write_image(path, big)

        def bare() -> None:
            inp = oiio.ImageInput.open(str(path))
            inp.read_image(0, 0, 0, 3, oiio.FLOAT)
            inp.close()

        from nodeibl import registry
        from nodeibl.context import CancelToken, ComputeContext
        from nodeibl.testing import coerce_params

        cls = registry.get("HDRLoad")
        params = coerce_params("HDRLoad", {"path": str(path)})

        def ours(diagnostics: bool = False) -> None:  # as `nodeibl run` computes it (no --report)
            ctx = ComputeContext("bench", "HDRLoad", ROOT, CancelToken(), diagnostics=diagnostics)
            cls().compute(ctx, {}, params)

        ours(), bare()
        t_ours, t_bare, t_diag = [], [], []
        for _ in range(15):  # interleaved, so load from other processes hits both alike
            t_ours.append(best(ours, 1))
            t_bare.append(best(bare, 1))
            t_diag.append(best(lambda: ours(True), 1))
        return min(t_ours), min(t_bare), min(t_diag)


def main() -> None:
    first, cached, last = bench_scheduler()
    ours, bare, diag = bench_hdr()
    rows = [
        ("1,000-node chain, first evaluation", f"{first * 1000:.1f} ms", "", ""),
        ("1,000-node chain, fully cached re-evaluation", f"{cached * 1000:.1f} ms", "goal < 20 ms",
         "ok" if cached < 0.020 else "MISSED"),
        ("1,000-node chain, last node's param changed", f"{last * 1000:.1f} ms", "", ""),
        ("HDRLoad 2048x1024 RLE .hdr", f"{ours * 1000:.1f} ms", "", ""),
        ("bare OpenImageIO read, same file", f"{bare * 1000:.1f} ms", "", ""),
        ("HDRLoad / OpenImageIO", f"{ours / bare:.2f}x", "goal <= 1.1x", "ok" if ours / bare <= 1.1 else "MISSED"),
        ("HDRLoad with diagnostics (--report) / OIIO", f"{diag / bare:.2f}x", "", ""),
    ]
    w = max(len(r[0]) for r in rows)
    print(f"{'benchmark'.ljust(w)}  {'result':>10}  {'goal':<14} status")
    print("-" * (w + 36))
    for name, val, goal, status in rows:
        print(f"{name.ljust(w)}  {val:>10}  {goal:<14} {status}")


if __name__ == "__main__":
    main()

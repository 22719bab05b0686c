"""Issue 12 benchmarks: what the trust checks cost, ours vs the pre-issue-12 behaviour, interleaved
in one run (the machine's speed drifts), printed as ratios.

1. Cached re-evaluation of a probe graph (HDRLoad -> Exposure, 20 loads): node keys now digest file
   content (BLAKE3, memoised by dev/inode/size/mtime/ctime) and include the code fingerprint;
   baseline: the old size+mtime key (monkeypatched back in).
2. HDRLoad of a 2048x1024 probe vs its old compute body (read + stats): the non-finite check rides
   on the stats' luminance pass, so it should cost nothing.
3. Writing a 2048x1024 EXR: `auto` precision (half-exactness check, float32 when needed) vs the old
   forced half.
4. A first (unmemoised) digest of a 64 MiB file: BLAKE3 throughput.

    python benchmarks/bench_trust.py
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from nodeibl import cache, scheduler  # noqa: E402
from nodeibl.graph import Graph  # noqa: E402
from nodeibl.io.images import write_image  # noqa: E402
from nodeibl.scheduler import Engine  # noqa: E402


def old_digest(path: Path) -> str:
    try:
        st = os.stat(path)
    except OSError:
        return "missing"
    return f"{st.st_size}:{st.st_mtime_ns}"


def interleave(a, b, repeat: int = 9) -> tuple[float, float]:
    ta, tb = [], []
    for _ in range(repeat):
        t = time.perf_counter()
        a()
        ta.append(time.perf_counter() - t)
        t = time.perf_counter()
        b()
        tb.append(time.perf_counter() - t)
    return min(ta), min(tb)


def main() -> None:
    tmp = Path(tempfile.mkdtemp(prefix="nodeibl-bench-trust-"))
    rng = np.random.default_rng(0)
    probe = (rng.random((1024, 2048, 3), dtype=np.float32) * 4).astype(np.float32)
    write_image(tmp / "p.hdr", probe)
    rows = []

    # 1. cached re-evaluation
    g = Graph(tmp)
    for i in range(20):
        g.add_node("HDRLoad", f"l{i}", {"path": "p.hdr"})
        g.add_node("Exposure", f"e{i}", {"backend": "numpy"})
        g.connect(f"l{i}", "image", f"e{i}", "image")
    targets = [f"e{i}" for i in range(20)]
    eng = Engine()
    eng.evaluate(g, targets)

    def ours() -> None:
        eng.evaluate(g, targets)

    def base() -> None:
        saved = scheduler.file_digest, scheduler.code_fingerprint
        scheduler.file_digest, scheduler.code_fingerprint = old_digest, (lambda: "")
        try:
            eng.evaluate(g, targets)
        finally:
            scheduler.file_digest, scheduler.code_fingerprint = saved

    base()
    t_ours, t_base = interleave(ours, base)
    rows.append(("cached re-eval, 40 nodes", t_ours, t_base))

    # 2. HDRLoad (stat check, non-finite detection from the stats' luminance pass) vs the old
    #    compute body: read_image + image_stats
    from nodeibl.datatypes import Image
    from nodeibl.io.images import read_image
    from nodeibl.stats import image_stats
    from nodeibl.testing import run_node

    def load_ours() -> None:
        run_node("HDRLoad", path=str(tmp / "p.hdr"))

    def load_base() -> None:
        px, meta = read_image(tmp / "p.hdr", 2**31)
        Image(px, {**meta, "stats": image_stats(px, dynamic_range=False)})

    t_ours, t_base = interleave(load_ours, load_base, 9)
    rows.append(("HDRLoad 2048x1024", t_ours, t_base))

    # 3. EXR write, auto vs forced half: on values half keeps (the check's cost) and on values it does
    # not (auto then writes float32: the price of fidelity)
    fits = np.clip(probe, 0.01, None)
    t_ours, t_base = interleave(lambda: write_image(tmp / "a.exr", fits),
                                lambda: write_image(tmp / "h.exr", fits, precision="half"), 5)
    rows.append(("EXR write, half-safe values", t_ours, t_base))
    sun = probe.copy()
    sun[10, 10] = 1e5
    t_ours, t_base = interleave(lambda: write_image(tmp / "a.exr", sun),
                                lambda: write_image(tmp / "h.exr", sun, precision="half"), 5)
    rows.append(("EXR write, a 1e5 sun (float32 file)", t_ours, t_base))

    # 4. first digest of a 64 MiB file (no memo), vs the stat-only digest
    big = tmp / "big.bin"
    big.write_bytes(os.urandom(64 * 2**20))

    def digest_fresh() -> None:
        cache._digests.clear()
        cache.file_digest(big)

    t_ours, t_base = interleave(digest_fresh, lambda: old_digest(big), 5)
    rows.append(("first digest, 64 MiB file", t_ours, t_base))

    print(f"{'case':40s} {'ours ms':>10s} {'baseline ms':>12s} {'ratio':>7s}")
    for name, a, b in rows:
        print(f"{name:40s} {a * 1e3:10.2f} {b * 1e3:12.2f} {a / b:7.2f}")
    print(f"BLAKE3: {64 / rows[-1][1]:.0f} MiB/s on first read (then memoised)")
    for f in tmp.iterdir():
        f.unlink()
    tmp.rmdir()


if __name__ == "__main__":
    main()

"""CrossToCube speed and round-trip accuracy against py360convert (pip install py360convert).

Lat-long 2048x1024 -> 6 x 512^2 faces, bilinear: the CrossToCube node against
`py360convert.e2c(face_w=512, mode="bilinear")` on the same data. Both libraries cache their
sampling geometry (ours: `cubemap._latlong_side_plan`, `_latlong_cap_plan`; theirs: `EquirecSampler.from_cubemap`),
so each is timed cold (caches cleared: what converting one probe costs) and warm (geometry cached,
as in an interactive session). The machine is shared, so the kinds are interleaved round by round
and each ratio is formed from numbers of this run (min over rounds; the load average is printed).
A second table times the very first call in fresh processes (imports done, thread pool not yet
started, no page of the plan touched). Then the lat-long -> cube -> lat-long round trip on every
bundled probe (mean luminance sMAPE), ours vs py360convert's e2c + c2e.

Usage: python benchmarks/bench_cubemap.py [rounds]   (default 9)
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from nodeibl import registry
from nodeibl.algo import cubemap as cm
from nodeibl.color import REC709_WEIGHTS
from nodeibl.datatypes import Image
from nodeibl.testing import run_node

PROBES = Path(__file__).resolve().parents[1] / "graphs" / "probes"
GOAL = 5.0

_FRESH = """
import sys, time, numpy as np
big = np.load(sys.argv[2])
if sys.argv[1] == "ours":
    from nodeibl import registry
    from nodeibl.datatypes import Image
    from nodeibl.testing import run_node
    registry.catalogue()
    image = Image(big)
    t0 = time.perf_counter()
    run_node("CrossToCube", {"image": image}, layout="latlong", size=512, filter="bilinear")
else:
    import py360convert
    t0 = time.perf_counter()
    py360convert.e2c(big, face_w=512, mode="bilinear")
print(time.perf_counter() - t0)
"""


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _smape(a: np.ndarray, b: np.ndarray) -> float:
    w = np.array(REC709_WEIGHTS)  # luminance SMAPE, Rec. 709 weights as everywhere (nodeibl.color)
    la, lb = a[..., :3] @ w, b[..., :3] @ w
    den = np.abs(la) + np.abs(lb)
    return float(np.mean(np.where(den > 0, 2 * np.abs(la - lb) / np.where(den > 0, den, 1), 0)))


def _load() -> str:
    return "/".join(f"{x:.2f}" for x in os.getloadavg())


def _big_probe() -> np.ndarray:
    """A 2048x1024 probe: the bundled one upsampled, plus noise so nothing is flat."""
    rng = np.random.default_rng(0)
    probe = oiio.ImageBuf(str(PROBES / "uffizi.hdr")).get_pixels(oiio.FLOAT)
    big = cm.sample_latlong(probe, cm.latlong_directions(2048, 1024, np.float32))
    return (big * (1 + 0.1 * rng.standard_normal(big.shape))).astype(np.float32)


def speed(big: np.ndarray, rounds: int) -> None:
    import py360convert
    from py360convert import utils as p360

    image = Image(big)
    registry.catalogue()  # import the node modules outside the timings

    def ours() -> None:
        run_node("CrossToCube", {"image": image}, layout="latlong", size=512, filter="bilinear")

    def theirs() -> None:
        py360convert.e2c(big, face_w=512, mode="bilinear")

    def clear_theirs() -> None:
        p360.EquirecSampler.__dict__["from_cubemap"].__func__.cache_clear()
        p360.xyzcube.cache_clear()

    ours()  # first use of the thread pool and allocator, outside the timings (fresh processes below)
    theirs()
    times: dict[str, list[float]] = {"ours cold": [], "ours warm": [], "theirs cold": [], "theirs warm": []}
    load_before = _load()
    for _ in range(rounds):
        cm.clear_caches()
        times["ours cold"].append(_timed(ours))
        clear_theirs()
        times["theirs cold"].append(_timed(theirs))
        times["ours warm"].append(_timed(ours))
        times["theirs warm"].append(_timed(theirs))
    best = {k: min(v) for k, v in times.items()}
    med = {k: float(np.median(v)) for k, v in times.items()}
    print(f"CrossToCube lat-long 2048x1024 -> 6 x 512^2, bilinear; {rounds} interleaved rounds, "
          f"load average {load_before} -> {_load()} (1/5/15 min, {os.cpu_count()} cores)")
    print(f"{'seconds':24s}{'ours min':>10s}{'(median)':>10s}{'py360 min':>11s}{'(median)':>10s}{'speed-up':>10s}")
    rows = (("cold vs their warm", "ours cold", "theirs warm"), ("cold vs their cold", "ours cold", "theirs cold"),
            ("warm vs their warm", "ours warm", "theirs warm"))
    for label, a, b in rows:
        goal = f"   goal >= {GOAL:.0f}x: {'met' if best[b] / best[a] >= GOAL else 'NOT met'}" if a == "ours cold" \
            and b == "theirs warm" else ""
        print(f"{label:24s}{best[a]:10.4f}{med[a]:10.4f}{best[b]:11.4f}{med[b]:10.4f}"
              f"{best[b] / best[a]:9.1f}x{goal}")
    area = min(_timed(lambda: cm.latlong_to_cube(big, 32, "area")) for _ in range(3))
    print(f"{'area filter -> 6 x 32^2':24s}{area:10.4f}")


def fresh_processes(big: np.ndarray, runs: int = 3) -> None:
    """The first call in a new process: the number a one-shot `nodeibl run` pays."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "probe.npy"
        np.save(path, big)
        got: dict[str, list[float]] = {"ours": [], "theirs": []}
        for _ in range(runs):
            for who in got:
                out = subprocess.run([sys.executable, "-c", _FRESH, who, str(path)], check=True,
                                     capture_output=True, text=True)
                got[who].append(float(out.stdout.split()[-1]))
    a, b = min(got["ours"]), min(got["theirs"])
    print(f"\nFirst call in a fresh process (min of {runs} interleaved), load average {_load()}")
    print(f"{'seconds':24s}{'ours':>10s}{'py360':>11s}{'speed-up':>10s}")
    print(f"{'first call':24s}{a:10.4f}{b:11.4f}{b / a:9.1f}x")


def round_trips() -> None:
    import py360convert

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


def main() -> None:
    rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 9
    big = _big_probe()
    speed(big, rounds)
    fresh_processes(big)
    round_trips()


if __name__ == "__main__":
    main()

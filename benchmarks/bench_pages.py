"""The issue-10 chain's process costs: wall, user, kernel time, peak RSS and page faults, interleaved.

Per round, each a fresh process, in turn: a bare OpenImageIO decode of the probe (the goal's
baseline: its own read time, the faster of numpy's huge-page advice on and off, as bench_scale
times it), the chain as `nodeibl run` runs it, the same without the malloc reuse policy
(NODEIBL_MALLOC_REUSE=0, nodeibl/pages.py), and with `--baseline-commit REV` the chain as it ran at
that commit (a `git archive` of its package, with this checkout's compiled kernels when its
_kernels.c is the same, run by this interpreter: before/after in one run), or with `--baseline
PYTHON` under another checkout's interpreter (`PYTHON -m nodeibl`).
Every chain variant's row gives medians and minima over the rounds and its ratios to the first
chain variant and to the decode; `--idle` waits (up to 20 s) for both cores to be idle before each
process. The chain graph is bench_scale's (`chain_graph`).

`--prefault` first times, in this process, the first touch of a fresh 384 MiB anonymous mapping
(the 8K probe's float32 size) page by page against one `pages.prefault` call (MADV_POPULATE_WRITE).

Usage: python benchmarks/bench_pages.py --probe /tmp/big/probe_8192.exr [--rounds 4]
       [--baseline-commit REV | --baseline PYTHON] [--idle] [--prefault]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import wait_quiet  # noqa: E402
from bench_scale import _DECODE, chain_graph  # noqa: E402


def _run(cmd: list[str], env: dict[str, str], cwd: Path) -> dict[str, float]:
    """Wall, user, sys seconds, peak RSS (GiB), minor faults of one child process (wait4: its own
    usage alone), and the last line it printed."""
    t = time.perf_counter()
    p = subprocess.Popen(cmd, env=env, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out = p.stdout.read() if p.stdout else ""
    err = p.stderr.read() if p.stderr else ""
    _, status, ru = os.wait4(p.pid, 0)
    p.returncode = status
    wall = time.perf_counter() - t
    if status:
        raise SystemExit(f"failed: {' '.join(cmd)}\n{err[-2000:]}")
    return {"wall": wall, "user": ru.ru_utime, "sys": ru.ru_stime, "rss": ru.ru_maxrss / 2**20,
            "faults": ru.ru_minflt, "out": (out.strip().splitlines() or [""])[-1]}


ROOT = Path(__file__).resolve().parents[1]


def export_commit(rev: str, folder: Path) -> Path:
    """The package as it was at `rev`, laid out as installed (nodeibl/, nodeibl/nodes, ui, shaders),
    with this checkout's compiled kernels (refused if _kernels.c changed since) and bytecode."""
    import io
    import shutil
    import tarfile

    def git(*args: str) -> bytes:
        return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, check=True).stdout

    if git("rev-parse", f"{rev}:nodeibl/_kernels.c") != git("rev-parse", "HEAD:nodeibl/_kernels.c"):
        raise SystemExit(f"{rev}: nodeibl/_kernels.c differs from HEAD's; build that checkout instead (--baseline)")
    src = folder / "src"
    with tarfile.open(fileobj=io.BytesIO(git("archive", rev, "nodeibl", "nodes", "ui", "shaders"))) as tar:
        tar.extractall(src, filter="data")
    pkg = folder / "pkg" / "nodeibl"
    shutil.move(src / "nodeibl", pkg)
    for sub in ("nodes", "ui", "shaders"):
        shutil.move(src / sub, pkg / sub)
    for so in (ROOT / "nodeibl").glob("_kernels*.so"):
        shutil.copy(so, pkg)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(pkg)], check=True, env=env)
    return pkg.parent


def bench_prefault(rounds: int, size: int = 384 << 20) -> None:
    """Fresh anonymous mappings of `size` bytes: written one byte per page (a fault each) against
    mapped by one prefault call, interleaved; best of `rounds`."""
    import mmap

    import numpy as np

    from nodeibl.pages import prefault

    best = {"touch": float("inf"), "prefault": float("inf")}
    for _ in range(rounds):
        for kind in best:
            m = mmap.mmap(-1, size, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS)
            a = np.frombuffer(m, np.uint8)
            t = time.perf_counter()
            if kind == "touch":
                a[::4096] = 1
            elif not prefault(a):
                print("  prefault: not supported here (Linux < 5.14 or not glibc)")
                return
            best[kind] = min(best[kind], time.perf_counter() - t)
            del a
            m.close()
    print(f"| {size >> 20} MiB first touch | page by page {best['touch'] * 1e3:.0f} ms | one prefault call "
          f"{best['prefault'] * 1e3:.0f} ms | {best['touch'] / best['prefault']:.2f}x |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--probe", required=True, help="a half EXR lat-long (bench_scale --keep makes them)")
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--baseline", help="another checkout's python, run as `PYTHON -m nodeibl`")
    ap.add_argument("--baseline-commit", metavar="REV", help="this repository's package at REV")
    ap.add_argument("--idle", action="store_true", help="wait for idle cores before each process")
    ap.add_argument("--prefault", action="store_true", help="also time pages.prefault against faults")
    args = ap.parse_args()
    if args.prefault:
        bench_prefault(max(3, args.rounds))
    probe = Path(args.probe)
    folder = Path(tempfile.mkdtemp(prefix="bench_pages_"))
    gpath = folder / "chain.json"
    gpath.write_text(json.dumps(chain_graph(), indent=1))
    base_env = dict(os.environ)
    run_args = ["run", str(gpath), "--set", f"load.path={probe}", "-o", str(folder / "out.png")]
    variants: dict[str, tuple[list[str], dict[str, str]]] = {}
    if args.baseline_commit:
        pkg = export_commit(args.baseline_commit, folder)
        variants[f"baseline {args.baseline_commit}"] = ([sys.executable, "-m", "nodeibl", *run_args],
                                                        {**base_env, "PYTHONPATH": str(pkg)})
    elif args.baseline:
        variants["baseline"] = ([args.baseline, "-m", "nodeibl", *run_args], base_env)
    variants["chain"] = ([sys.executable, "-m", "nodeibl", *run_args], base_env)
    variants["chain, no reuse"] = ([sys.executable, "-m", "nodeibl", *run_args],
                                   {**base_env, "NODEIBL_MALLOC_REUSE": "0"})
    rows: dict[str, list[dict[str, float]]] = {k: [] for k in variants}
    decode: list[float] = []
    for r in range(args.rounds):
        for env in ({}, {"NUMPY_MADVISE_HUGEPAGE": "0"}):
            if args.idle:
                wait_quiet(20.0, 0.5)
            decode.append(float(_run([sys.executable, "-c", _DECODE, str(probe)], {**base_env, **env}, folder)["out"]))
        for name, (cmd, env) in variants.items():
            if args.idle:
                wait_quiet(20.0, 0.5)
            m = _run(cmd, env, folder)  # not from a checkout: `-m nodeibl` would import that one
            rows[name].append(m)
            print(f"  round {r + 1} {name:16s} wall {m['wall']:.2f} user {m['user']:.2f} sys {m['sys']:.2f} "
                  f"rss {m['rss']:.3f} GiB faults {m['faults']:.0f} (load {os.getloadavg()[0]:.2f})", flush=True)
    import shutil

    shutil.rmtree(folder, ignore_errors=True)
    dec = min(decode)
    first = next(iter(rows))
    ref = statistics.median(m["wall"] for m in rows[first])
    print(f"\n{probe.name}: bare decode {dec:.2f} s (min of {len(decode)}), {args.rounds} rounds, "
          f"load at the end {os.getloadavg()[0]:.2f}")
    print("| variant | wall s median (min) | vs " + first + " | / decode (min) | user s | sys s | user+sys s "
          "| peak RSS GiB | minor faults |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, ms in rows.items():
        med = {k: statistics.median(m[k] for m in ms) for k in ("wall", "user", "sys", "rss", "faults")}
        low = min(m["wall"] for m in ms)
        print(f"| {name} | {med['wall']:.2f} ({low:.2f}) | {med['wall'] / ref:.2f}x | {low / dec:.2f}x "
              f"| {med['user']:.2f} | {med['sys']:.2f} | {med['user'] + med['sys']:.2f} | {med['rss']:.3f} "
              f"| {med['faults']:.0f} |")


if __name__ == "__main__":
    main()

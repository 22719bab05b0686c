"""ui/heap.py: after `return_big_frees`, freed buffers of a few MiB leave the resident set at once
(in glibc's heap, under a small buffer still in use, they stayed resident). In a fresh process: in
this one earlier tests left free heap chunks that would serve the buffers instead."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

CODE = """
import os, sys
import numpy as np
from nodeibl.ui import heap

def rss():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")

if sys.argv[1] == "on" and not heap.return_big_frees():
    print("not glibc"); sys.exit(0)
np.ones(6 << 20, np.float32).sum()  # grows glibc's dynamic threshold the way a freed 24 MiB band does
before = rss()
bands, kept = [], []
for _ in range(8):  # 8 bands of 8 MiB, each touched, each followed by a small buffer that stays
    bands.append(np.ones(2 << 20, np.float32))
    kept.append(np.ones(16 << 10, np.float32))
grown = rss() - before
del bands
print(grown >> 20, (rss() - before) >> 20)
"""


def _grown_and_left(mode: str) -> tuple[int, int] | None:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("MALLOC_", "GLIBC_TUNABLES"))}
    out = subprocess.run([sys.executable, "-c", CODE, mode], capture_output=True, text=True, check=True,
                         env=env).stdout  # (Dask, imported by other tests, sets MALLOC_TRIM_THRESHOLD_)
    return None if "not glibc" in out else tuple(int(x) for x in out.split())


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_freed_buffers_leave_the_resident_set():
    got = _grown_and_left("on")
    if got is None:
        pytest.skip("not glibc")
    grown, left = got
    assert grown >= 60 and left < 8  # all 64 MiB returned
    grown, left = _grown_and_left("off")  # glibc's default: they stay resident
    assert grown >= 60 and left >= 56

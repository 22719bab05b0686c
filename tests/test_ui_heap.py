"""ui/heap.py: after `return_big_frees`, a freed buffer of a few MiB leaves the resident set at once
(glibc kept such buffers in its arenas once its dynamic mmap threshold had grown)."""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

from nodeibl.ui import heap


def _rss() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_freed_buffers_leave_the_resident_set():
    if not heap.return_big_frees():
        pytest.skip("not glibc")
    # grow glibc's dynamic threshold the way the editor does (a freed 24 MiB band): it stays fixed now
    np.ones(6 << 20, np.float32).sum()
    before = _rss()
    bands, kept = [], []
    for _ in range(8):  # 8 bands of 8 MiB, each touched, each followed by a small buffer that stays
        bands.append(np.ones(2 << 20, np.float32))
        kept.append(np.ones(16 << 10, np.float32))
    assert _rss() - before > 60 << 20
    del bands
    assert _rss() - before < 8 << 20  # all returned (in the heap, under the kept ones, 64 MiB stayed)
    assert len(kept) == 8

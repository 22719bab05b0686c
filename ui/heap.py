"""The editor process's heap policy: freed big buffers go back to the system at once.

glibc serves an allocation below its mmap threshold from a heap arena, and raises that threshold to
the size of each mmap-ed block freed (up to 32 MiB). The editor frees many 1-32 MiB buffers (GL
upload bands, row bands of the viewer's half-float conversion, numpy temporaries of a node on the
worker thread); in the arenas they stayed resident after use, so the RSS at 1:1 on an 8K probe
crept up a stage at a time (2.96x the decoded image during moves, 3.00x after zooming back out).
A fixed 1 MiB threshold mmaps every such buffer and unmaps it when freed: 2.80x / 2.82x in the same
runs (README, bench_gui.py). Small objects (Python's, Qt's) are untouched. No-op off glibc.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

M_MMAP_THRESHOLD = -3  # glibc's mallopt parameter (malloc.h); setting it also stops the dynamic raise
MMAP_THRESHOLD_BYTES = 1 << 20


def return_big_frees(threshold: int = MMAP_THRESHOLD_BYTES) -> bool:
    """Serve allocations of `threshold` bytes and more by mmap from now on (so freeing them returns
    the memory); True when the C library took it (glibc), False elsewhere."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # musl and others: no mallopt, nothing to do
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(mallopt(M_MMAP_THRESHOLD, int(threshold)))

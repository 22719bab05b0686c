"""How nodeibl's processes get memory pages: numpy's huge-page advice, glibc's reuse of freed big
blocks, and prefaulting a buffer in one call.

Huge pages. numpy madvises every array of 4 MiB or more for transparent huge pages. With the common
THP setting `defrag=madvise` the kernel then compacts memory synchronously at the first touch of each
such array, which on a machine whose memory is fragmented costs far more than the page faults it
saves: the issue-10 chain on an 8K probe spent 1.3-2.0 s of kernel time with it and 0.6-0.7 s without
(wall 2.9-3.3 s against 2.5-2.8 s, interleaved runs on the 2-core development VM). Our big arrays are
written once, front to back, so the TLB gain of huge pages is small. NODEIBL_HUGEPAGES=1 keeps
numpy's default.

Reuse of freed blocks (`run` only). glibc serves every block over its mmap threshold (128 KiB,
raised to at most 32 MiB as such blocks are freed) with a fresh mmap and gives it back with munmap
when freed, and a thread's arena does the same for anything over 64 MiB: every big array of a run is
faulted in 4 KiB page by page, zeroed by the kernel, and unmapped again, even when an array of the
same size was freed a moment before. A one-shot `nodeibl run` therefore takes its blocks from one
heap that it never trims (`configure_malloc_reuse`): a freed block is handed out again with its
pages still mapped. The 8K chain faults 170 000-190 000 pages instead of ~330 000 (kernel time ~1.0
-> ~0.5 s, README). The heap only grows to the run's high-water mark, so the peak RSS stays about
the same (8K 0.73-0.81 against 0.70-0.81 GiB, 16K 2.24-2.34 against 2.30-2.36 GiB), but nothing
freed goes back to the kernel before the process ends. So the editor, a long-lived process, keeps
the opposite policy (`ui/heap.py`: a 1 MiB mmap threshold, so every big buffer it frees leaves the
RSS at once), and programs that call `cli.main([...])` or the library keep theirs.
NODEIBL_MALLOC_REUSE=0 turns it off.

Prefaulting (`prefault`): MADV_POPULATE_WRITE (Linux 5.14) maps a whole range in one system call,
1.3-1.9x faster than taking the same page faults one by one (384 MiB: 85-136 against 132-180 ms
here, `bench_pages.py --prefault`); HDRLoad asks it for each band of its result just before
decoding into it (a result nothing freed can serve: it is the run's first big block).
"""

from __future__ import annotations

import ctypes
import os
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

# glibc's mallopt parameters (malloc.h)
_M_TRIM_THRESHOLD = -1
_M_MMAP_MAX = -4
_M_ARENA_MAX = -8
_MADV_POPULATE_WRITE = 23
_PAGE = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096

_libc: Any = None
_reuse_on = False


def configure_numpy_hugepages() -> bool:
    """Apply the huge-page policy above (the CLI and the editor call it at start); returns whether numpy
    may madvise huge pages from now on. A numpy without the switch is left as it is."""
    wanted = os.environ.get("NODEIBL_HUGEPAGES", "0") == "1"
    try:
        from numpy._core import multiarray
    except ImportError:  # numpy < 2
        from numpy.core import multiarray  # type: ignore[no-redef]
    setter = getattr(multiarray, "_set_madvise_hugepage", None)
    if setter is None:
        return bool(getattr(multiarray, "_get_madvise_hugepage", lambda: False)())
    setter(wanted)
    return wanted


def _glibc() -> Any:
    """The C library of this process when it is glibc (mallopt's parameters are glibc's), else None."""
    global _libc
    if _libc is None:
        try:
            lib = ctypes.CDLL(None, use_errno=True)
            lib.gnu_get_libc_version  # noqa: B018 - only glibc has it
            lib.mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
            lib.madvise.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
            _libc = lib
        except (OSError, AttributeError):
            _libc = False
    return _libc or None


def configure_malloc_reuse() -> bool:
    """Make freed big blocks reusable without new page faults for the rest of this process (see the
    module doc: one-shot `run` processes only; call it before the worker threads start, since a
    thread that already has an arena keeps it). Returns whether the settings are in force."""
    global _reuse_on
    if _reuse_on:
        return True
    lib = _glibc()
    if lib is None or os.environ.get("NODEIBL_MALLOC_REUSE", "1") == "0":
        return False
    # one arena, so a block freed by one thread serves the next thread's request; no mmap'd blocks;
    # never trim the heap's top (mallopt takes an int: 2 GiB is its largest threshold)
    ok = lib.mallopt(_M_ARENA_MAX, 1) == 1 and lib.mallopt(_M_MMAP_MAX, 0) == 1
    ok = lib.mallopt(_M_TRIM_THRESHOLD, 2**31 - 1) == 1 and ok
    _reuse_on = ok
    return ok


def malloc_reuse_active() -> bool:
    """Whether `configure_malloc_reuse` is in force in this process."""
    return _reuse_on


def prefault(array: np.ndarray) -> bool:
    """Map the whole pages inside a writable C-contiguous array's buffer in one call
    (MADV_POPULATE_WRITE) instead of one fault per 4 KiB page as it is first written; pages already
    mapped are left as they are and the contents never change. Returns False where the kernel or C
    library cannot (the array is then faulted in as usual)."""
    lib = _glibc()
    if lib is None or not array.flags.c_contiguous or not array.flags.writeable or array.nbytes < _PAGE:
        return False
    start = array.ctypes.data
    first = -(-start // _PAGE) * _PAGE
    last = (start + array.nbytes) // _PAGE * _PAGE
    if last <= first:
        return False
    return lib.madvise(ctypes.c_void_p(first), last - first, _MADV_POPULATE_WRITE) == 0

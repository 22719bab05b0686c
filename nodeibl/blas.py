"""One BLAS thread while the engine runs nodes side by side (what threadpoolctl does, for OpenBLAS).

Why: numpy's OpenBLAS starts its own threads (one per core) for every large matrix product and
spins them while waiting. When two nodes already run on the cores (`run --jobs 2`: MedianCut's
products next to CrossToCube's bands, then next to llvmpipe), those extra threads oversubscribe
the machine: on the 2-core development VM MedianCut took 2-3.4 s next to CrossToCube instead of
0.8 s alone, and the concurrent 8K chain was slower than the serial one; with one BLAS thread it
took 1.0-1.9 s and the chain was faster than serial (benchmarks/bench_scale.py --serial).

Found through the loaded library's own symbols (Linux: /proc/self/maps); anywhere else, or with
another BLAS, `single_blas_thread` does nothing.
"""

from __future__ import annotations

import ctypes
import threading
from collections.abc import Iterator
from contextlib import contextmanager

_NAMES = (("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
          ("openblas_get_num_threads64_", "openblas_set_num_threads64_"),
          ("openblas_get_num_threads", "openblas_set_num_threads"))
_lock = threading.Lock()
_found: tuple | None = None
_searched = False
_depth = 0
_saved = 0


def _openblas() -> tuple | None:
    """(get, set) of the OpenBLAS numpy loaded, or None."""
    global _found, _searched
    if _searched:
        return _found
    _searched = True
    try:
        import numpy  # noqa: F401 - loads its BLAS
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as fh:
            paths = sorted({ln.split()[-1] for ln in fh if "openblas" in ln.lower() and "/" in ln})
    except OSError:
        return None
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for get_name, set_name in _NAMES:
            get, put = getattr(lib, get_name, None), getattr(lib, set_name, None)
            if get is not None and put is not None:
                get.restype, get.argtypes = ctypes.c_int, []
                put.restype, put.argtypes = None, [ctypes.c_int]
                _found = (get, put)
                return _found
    return None


def blas_threads() -> int | None:
    """OpenBLAS's current thread count (None when not found)."""
    fns = _openblas()
    return None if fns is None else int(fns[0]())


@contextmanager
def single_blas_thread() -> Iterator[None]:
    """OpenBLAS on one thread inside the block (nested blocks: the outermost restores)."""
    global _depth, _saved
    fns = _openblas()
    if fns is None:
        yield
        return
    with _lock:
        if _depth == 0:
            _saved = int(fns[0]())
            fns[1](1)
        _depth += 1
    try:
        yield
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0:
                fns[1](_saved)

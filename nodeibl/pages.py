"""Whether numpy asks the kernel for transparent huge pages: off in nodeibl's own processes.

Why: numpy madvises every array of 4 MiB or more for huge pages. With the common THP setting
`defrag=madvise` the kernel then compacts memory synchronously at the first touch of each such
array, which on a machine whose memory is fragmented costs far more than the page faults it saves:
the issue-10 chain on an 8K probe spent 1.3-2.0 s of kernel time with it and 0.6-0.7 s without
(wall 2.9-3.3 s against 2.5-2.8 s, interleaved runs on the 2-core development VM). Our big arrays are
written once, front to back, so the TLB gain of huge pages is small. NODEIBL_HUGEPAGES=1 keeps
numpy's default.
"""

from __future__ import annotations

import os


def configure_numpy_hugepages() -> bool:
    """Apply the policy above (the CLI and the editor call it at start); returns whether numpy may
    madvise huge pages from now on. A numpy without the switch is left as it is."""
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

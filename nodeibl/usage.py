"""Checks of command-line option values shared by `run`, `batch`, `bake` and `gui` (usage errors, exit 2)."""

from __future__ import annotations

import math
import re

from .errors import UsageError

MAX_EXPOSURE = 64.0  # stops; 2^64 already turns any real radiance into white


def check_number(name: str, value: float, lo: float | None = None, hi: float | None = None,
                 positive: bool = False) -> None:
    """Usage error unless `value` is a finite number within [lo, hi] (and > 0 if `positive`)."""
    if not math.isfinite(value) or (positive and value <= 0) or (lo is not None and value < lo) or \
            (hi is not None and value > hi):
        rng = f" between {lo:g} and {hi:g}" if lo is not None and hi is not None else ""
        kind = "a positive" if positive else "a finite"
        raise UsageError(f"{name} must be {kind} number{rng}, got {value}")


_SIZE = re.compile(r"^\s*(\d+(?:\.\d*)?|\.\d+)\s*(?:([KMGT]?)(?:I?B)?)?\s*$", re.IGNORECASE)
_UNITS = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}


def memory_size(text: str, option: str = "size") -> int:
    """Bytes from '512M', '2G', '1.5GiB', '1048576B' (binary units); a plain number is GiB.
    A bad size is a one-line UsageError naming `option`."""
    m = _SIZE.match(str(text))
    if not m:
        raise UsageError(f"{option}: bad size {text!r}: use e.g. 512M, 2G, 1048576B, or a number of GiB")
    has_unit = str(text).strip()[-1:].isalpha()
    value = float(m.group(1)) * (_UNITS[(m.group(2) or "").upper()] if has_unit else 2**30)
    if not value <= 2.0**60:  # also catches inf from a 400-digit number
        raise UsageError(f"{option}: {text!r} is more than any machine has")
    return int(value)

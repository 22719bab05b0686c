"""Strict JSON out: never `NaN`/`Infinity` (which strict parsers reject).

Data files (SH coefficients, light lists) refuse non-finite numbers with an error naming the file;
reports and stats write them as `null`, so a report is always readable."""

from __future__ import annotations

import json
import math
from typing import Any

from ..errors import InputError


def nulled(value: Any) -> Any:
    """`value` with every non-finite float replaced by None (JSON null)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: nulled(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [nulled(v) for v in value]
    return value


def report_dumps(value: Any, indent: int | None = 2) -> str:
    """A report or stats document as strict JSON (non-finite numbers become null)."""
    return json.dumps(nulled(value), indent=indent, allow_nan=False)


def data_dumps(value: Any, where: str, indent: int | None = 2) -> str:
    """A data document as strict JSON; raises InputError naming `where` if it holds NaN/Infinity."""
    try:
        return json.dumps(value, indent=indent, allow_nan=False)
    except ValueError:
        raise InputError(f"{where}: holds non-finite numbers (NaN/Infinity); refusing to write "
                         "invalid JSON (check the input for non-finite pixels)") from None

"""Strict JSON in and out: never `NaN`/`Infinity` (which strict parsers reject).

Graph files are read with `parse_json_text` (UTF-8 only, no NaN/Infinity, bounded nesting).

Data files (SH coefficients, light lists) refuse non-finite numbers with an error naming the file;
reports and stats write them as `null`, so a report is always readable."""

from __future__ import annotations

import json
import math
from typing import Any

from ..errors import GraphError, InputError, Problem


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


MAX_DEPTH = 64  # a graph document nests ~6 levels; deeper is not a graph (and would recurse)


def _refuse_constant(name: str) -> Any:
    raise ValueError(f"{name} is not allowed in strict JSON")


def _finite_float(text: str) -> float:
    v = float(text)
    if v in (float("inf"), float("-inf")):
        raise ValueError(f"number {text[:20]} is out of range")
    return v


def _depth_ok(doc: Any, limit: int = MAX_DEPTH) -> bool:
    stack = [(doc, 1)]
    while stack:
        v, d = stack.pop()
        if isinstance(v, (dict, list)):
            if d > limit:
                return False
            stack.extend((x, d + 1) for x in (v.values() if isinstance(v, dict) else v))
    return True


def parse_json_text(data: bytes, where: str) -> Any:
    """Strict JSON from UTF-8 bytes: no NaN/Infinity, no out-of-range numbers, bounded nesting.
    Raises GraphError naming `where` (with line:column for syntax errors)."""
    if data.startswith((b"\xff\xfe", b"\xfe\xff")) or (len(data) > 1 and (data[0] == 0 or data[1] == 0)):
        raise GraphError(Problem(where, "the file is UTF-16; save it as UTF-8"))
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise GraphError(Problem(where, f"not UTF-8 text (bad byte at offset {exc.start})")) from None
    try:
        doc = json.loads(text, parse_constant=_refuse_constant, parse_float=_finite_float)
    except json.JSONDecodeError as exc:
        raise GraphError(Problem(f"{where}:{exc.lineno}:{exc.colno}", f"invalid JSON: {exc.msg}")) from None
    except RecursionError:
        raise GraphError(Problem(where, f"invalid JSON: nested more than {MAX_DEPTH} levels deep")) from None
    except ValueError as exc:  # NaN/Infinity, 1e400, integers over 4300 digits
        raise GraphError(Problem(where, f"invalid JSON: {exc}")) from None
    if not _depth_ok(doc):
        raise GraphError(Problem(where, f"invalid JSON: nested more than {MAX_DEPTH} levels deep"))
    return doc

"""Typed node parameters: kind, default, range and a one-line doc, with validation that names the field.

The editor builds its parameter panel from these specs and the CLI coerces `--set` strings with them,
so a spec is the single source of truth for what a parameter accepts.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

KINDS = ("float", "int", "bool", "enum", "string", "path", "vec3", "color")
MAX_INT = 2**53  # larger integers are no image size or count; they would overflow numpy later


def _short(value: object) -> str:
    """repr of a value, cut to one short line (a 310-digit integer is not echoed whole)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**30:
        return f"an integer of {value.bit_length()} bits"
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _finite(x: float) -> bool:
    try:
        return math.isfinite(float(x))
    except OverflowError:
        return False


def _refuse_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number")


class ParamValueError(ValueError):
    """A parameter value is of the wrong kind or out of range."""


@dataclass(frozen=True)
class Param:
    """Specification of one parameter.

    `min`/`max` are hard limits (validation); `soft_min`/`soft_max` only narrow the editor's slider.
    For `path`, `filters` lists accepted extensions (e.g. (".hdr", ".exr")) for the file picker.
    """

    name: str
    kind: str
    default: Any
    doc: str
    min: float | None = None
    max: float | None = None
    soft_min: float | None = None
    soft_max: float | None = None
    choices: tuple[str, ...] = ()
    filters: tuple[str, ...] = ()
    #: a path the node writes (not reads): not digested into the cache key, checked by the write policy
    output: bool = False

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"param '{self.name}': unknown kind '{self.kind}'")
        if self.kind == "enum" and self.default not in self.choices:
            raise ValueError(f"param '{self.name}': default '{self.default}' not among {self.choices}")
        self.coerce(self.default)  # a spec whose default is invalid is a programming error

    @property
    def slider_range(self) -> tuple[float, float] | None:
        lo = self.soft_min if self.soft_min is not None else self.min
        hi = self.soft_max if self.soft_max is not None else self.max
        if lo is None or hi is None:
            return None
        return float(lo), float(hi)

    def coerce(self, value: Any) -> Any:
        """Return the canonical form of `value` or raise ParamValueError (message without the name)."""
        k = self.kind
        if k == "float":
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParamValueError(f"expected a number, got {_short(value)}")
            try:
                v = float(value)
            except OverflowError:
                raise ParamValueError(f"expected a finite number, got {_short(value)}") from None
            if not math.isfinite(v):
                raise ParamValueError(f"expected a finite number, got {_short(value)}")
            self._check_range(v)
            return v
        if k == "int":
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParamValueError(f"expected an integer, got {_short(value)}")
            if isinstance(value, float) and not (math.isfinite(value) and value.is_integer()):
                raise ParamValueError(f"expected an integer, got {_short(value)}")
            v = int(value)
            if abs(v) > MAX_INT:
                raise ParamValueError(f"{_short(v)} is out of range (|n| <= 2^53)")
            self._check_range(v)
            return v
        if k == "bool":
            if not isinstance(value, bool):
                raise ParamValueError(f"expected true or false, got {_short(value)}")
            return value
        if k == "enum":
            if value not in self.choices:
                raise ParamValueError(f"expected one of {', '.join(self.choices)}; got {_short(value)}")
            return value
        if k in ("string", "path"):
            if not isinstance(value, str):
                raise ParamValueError(f"expected a string, got {_short(value)}")
            if "\0" in value:
                raise ParamValueError("a NUL byte is not allowed")
            return value
        # vec3 / color
        if not isinstance(value, (list, tuple)) or len(value) != 3:
            raise ParamValueError(f"expected a list of 3 numbers, got {_short(value)}")
        out = []
        for x in value:
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not _finite(x):
                raise ParamValueError(f"expected a list of 3 finite numbers, got {_short(value)}")
            self._check_range(float(x))
            out.append(float(x))
        return out

    def parse(self, text: str) -> Any:
        """Parse a command-line string (`--set id.param=TEXT`) into a canonical value."""
        k = self.kind
        if k in ("string", "path", "enum"):
            return self.coerce(text)
        if k == "bool":
            low = text.strip().lower()
            if low in ("1", "true", "yes", "on"):
                return True
            if low in ("0", "false", "no", "off"):
                return False
            raise ParamValueError(f"expected true or false, got {_short(text)}")
        if k in ("vec3", "color"):
            parts = text.strip().strip("[]()").replace(",", " ").split()
            try:
                return self.coerce([float(p) for p in parts])
            except (ValueError, OverflowError) as exc:
                raise ParamValueError(f"expected 3 numbers like 1,0.5,0; got {_short(text)}") from exc
        try:
            number = json.loads(text.strip(), parse_constant=_refuse_constant)
        except (ValueError, RecursionError):  # JSONDecodeError, NaN/Infinity, > 4300 digits, deep nesting
            raise ParamValueError(f"expected a number, got {_short(text)}") from None
        return self.coerce(number)

    def _check_range(self, v: float) -> None:
        if self.min is not None and v < self.min:
            raise ParamValueError(f"{v:g} is below the minimum {self.min:g}")
        if self.max is not None and v > self.max:
            raise ParamValueError(f"{v:g} is above the maximum {self.max:g}")

    def describe(self) -> dict:
        """JSON description for `nodeibl nodes --json` and the editor."""
        d: dict[str, Any] = {"name": self.name, "type": self.kind, "default": self.default, "doc": self.doc}
        if self.min is not None or self.max is not None:
            d["range"] = [self.min, self.max]
        if self.slider_range is not None:
            d["slider"] = list(self.slider_range)
        if self.choices:
            d["choices"] = list(self.choices)
        if self.filters:
            d["filters"] = list(self.filters)
        return d


# Small constructors that read like a schema in node definitions.


def Float(name: str, default: float, doc: str, min: float | None = None, max: float | None = None,
          soft_min: float | None = None, soft_max: float | None = None) -> Param:
    return Param(name, "float", float(default), doc, min, max, soft_min, soft_max)


def Int(name: str, default: int, doc: str, min: int | None = None, max: int | None = None,
        soft_min: int | None = None, soft_max: int | None = None) -> Param:
    return Param(name, "int", int(default), doc, min, max, soft_min, soft_max)


def Bool(name: str, default: bool, doc: str) -> Param:
    return Param(name, "bool", bool(default), doc)


def Enum(name: str, default: str, choices: tuple[str, ...] | list[str], doc: str) -> Param:
    return Param(name, "enum", default, doc, choices=tuple(choices))


def String(name: str, default: str, doc: str) -> Param:
    return Param(name, "string", default, doc)


def Path(name: str, default: str, doc: str, filters: tuple[str, ...] = (), output: bool = False) -> Param:
    return Param(name, "path", default, doc, filters=tuple(filters), output=output)


def Vec3(name: str, default: tuple[float, float, float] | list[float], doc: str,
         min: float | None = None, max: float | None = None,
         soft_min: float | None = None, soft_max: float | None = None) -> Param:
    return Param(name, "vec3", [float(x) for x in default], doc, min, max, soft_min, soft_max)


def Color(name: str, default: tuple[float, float, float] | list[float], doc: str,
          min: float | None = 0.0, max: float | None = None, soft_max: float | None = 1.0) -> Param:
    return Param(name, "color", [float(x) for x in default], doc, min, max, None, soft_max)

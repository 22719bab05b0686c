"""Node types and the one registry they live in.

A node type is a class with declarative ports and params and a `compute` method:

    @register
    class SCurve(NodeType):
        type_name = "SCurve"
        category = "Tone"
        doc = "Naka-Rushton S-curve tone mapping."
        inputs = (Input("image", "image"),)
        outputs = (Output("image", "image"),)
        params = (Float("n", 0.9, "contrast exponent", min=0.2, max=2.0),)

        def compute(self, ctx, inputs, params):
            return {"image": ...}

`version` is the implementation version: bump it when results change, it is part of the cache key.
Node logic never imports Qt.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

from .datatypes import is_known_type
from .params import Param

if TYPE_CHECKING:
    from .context import ComputeContext


@dataclass(frozen=True)
class Port:
    """A typed input or output. `multi` inputs take several edges (a list, in edge order)."""

    name: str
    type: str
    doc: str = ""
    optional: bool = False
    multi: bool = False

    def describe(self) -> dict:
        d: dict[str, Any] = {"name": self.name, "type": self.type, "doc": self.doc}
        if self.optional:
            d["optional"] = True
        if self.multi:
            d["multi"] = True
        return d


def Input(name: str, type: str, doc: str = "", optional: bool = False, multi: bool = False) -> Port:
    return Port(name, type, doc, optional, multi)


def Output(name: str, type: str, doc: str = "") -> Port:
    return Port(name, type, doc)


class NodeType:
    """Base class of every node type; subclasses are stateless and registered with `@register`."""

    type_name: ClassVar[str] = ""
    version: ClassVar[int] = 1
    category: ClassVar[str] = "Other"
    doc: ClassVar[str] = ""
    inputs: ClassVar[tuple[Port, ...]] = ()
    outputs: ClassVar[tuple[Port, ...]] = ()
    params: ClassVar[tuple[Param, ...]] = ()
    uses_gl: ClassVar[bool] = False
    #: name of an input that a muted (bypassed) node passes through to its first output
    bypass_input: ClassVar[str | None] = None

    def compute(self, ctx: ComputeContext, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        raise NotImplementedError  # abstract: every registered type overrides it

    def check(self, params: dict[str, Any], connected: set[str]) -> list[str]:
        """Cross-field validation at load time (e.g. 'connect cube or image, not both'). Messages only."""
        return []

    @classmethod
    def migrate(cls, params: dict[str, Any], from_version: int) -> dict[str, Any]:
        """Upgrade params saved by an older implementation version. Default: unchanged."""
        return params

    # ------------------------------------------------------------------ introspection helpers
    @classmethod
    def param(cls, name: str) -> Param | None:
        return cls._param_map().get(name)

    @classmethod
    def _param_map(cls) -> dict[str, Param]:
        cached = cls.__dict__.get("_params_by_name")
        if cached is None:
            cached = {p.name: p for p in cls.params}
            cls._params_by_name = cached  # type: ignore[attr-defined]
        return cached

    @classmethod
    def input(cls, name: str) -> Port | None:
        return next((p for p in cls.inputs if p.name == name), None)

    @classmethod
    def output(cls, name: str) -> Port | None:
        return next((p for p in cls.outputs if p.name == name), None)

    @classmethod
    def defaults(cls) -> dict[str, Any]:
        return {p.name: _copy(p.default) for p in cls.params}

    @classmethod
    def describe(cls) -> dict:
        return {
            "type": cls.type_name,
            "version": cls.version,
            "category": cls.category,
            "doc": cls.doc,
            "inputs": [p.describe() for p in cls.inputs],
            "outputs": [p.describe() for p in cls.outputs],
            "params": [p.describe() for p in cls.params],
        }


def _copy(v: Any) -> Any:
    return list(v) if isinstance(v, list) else v


_REGISTRY: dict[str, type[NodeType]] = {}


def register(cls: type[NodeType]) -> type[NodeType]:
    """Class decorator: add a node type to the catalogue (checks its declaration once, here)."""
    name = cls.type_name
    if not name:
        raise ValueError(f"{cls.__name__} has no type_name")
    if name in _REGISTRY and _REGISTRY[name] is not cls:
        raise ValueError(f"node type '{name}' registered twice")
    if cls.compute is NodeType.compute:
        raise TypeError(f"node type '{name}' ({cls.__name__}) does not define compute()")
    seen: set[str] = set()
    for port in (*cls.inputs, *cls.outputs):
        if not is_known_type(port.type):
            raise ValueError(f"{name}.{port.name}: unknown port type '{port.type}'")
    for p in cls.params:
        if p.name in seen:
            raise ValueError(f"{name}: duplicate param '{p.name}'")
        seen.add(p.name)
    _REGISTRY[name] = cls
    return cls


_builtins_loaded = False


def _load_builtin_nodes() -> None:
    global _builtins_loaded
    if not _builtins_loaded:
        _builtins_loaded = True
        from . import nodes  # noqa: F401  (importing registers every built-in family)


def get(type_name: str) -> type[NodeType] | None:
    _load_builtin_nodes()
    return _REGISTRY.get(type_name)


def catalogue() -> dict[str, type[NodeType]]:
    """All registered node types by name (built-ins loaded on first use)."""
    _load_builtin_nodes()
    return dict(sorted(_REGISTRY.items()))

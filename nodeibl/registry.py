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

import importlib
import importlib.util
import re
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

from .datatypes import is_known_type
from .errors import Problem
from .params import Param, ParamValueError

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
    """Base class of every node type; subclasses are stateless and registered with `@register`
    (or into a test's own catalogue with `Registry.register` / `BUILTINS.extended(...)`).

    Attributes
    ----------
    type_name : str
        The name graph files use (public interface).
    version : int
        Implementation version, part of the cache key: bump it when results change.
    category, doc : str
        Where the editor's menus put it, and its one-line description.
    inputs, outputs : tuple of Port
        Typed ports, in declaration order: the first output is "the node's output" everywhere.
    params : tuple of Param
        Typed params; each spec is the single source of what its param accepts.
    cacheable : bool
        False for side-effect nodes (Save): never served from a cache.
    uses_gl : bool
        True when `compute` needs the engine's OpenGL context (shown by `nodeibl nodes --json`).
    bypass_input : str or None
        The input a muted node passes through to its first output.

    The engine calls `check(params, connected)` and then `compute(ctx, inputs, params)`:
    `compute` need not repeat what `check` refuses, nor test that required inputs are connected.
    """

    type_name: ClassVar[str] = ""
    version: ClassVar[int] = 1
    category: ClassVar[str] = "Other"
    doc: ClassVar[str] = ""
    inputs: ClassVar[tuple[Port, ...]] = ()
    outputs: ClassVar[tuple[Port, ...]] = ()
    params: ClassVar[tuple[Param, ...]] = ()
    #: False for nodes whose point is a side effect (Save writes a file): never served from a cache
    cacheable: ClassVar[bool] = True
    #: True for nodes that need the engine's OpenGL context (the editor evaluates them on its GL thread)
    uses_gl: ClassVar[bool] = False
    #: name of an input that a muted (bypassed) node passes through to its first output
    bypass_input: ClassVar[str | None] = None

    def compute(self, ctx: ComputeContext, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        """Compute the node's outputs.

        Parameters
        ----------
        ctx : ComputeContext
            The node id, its graph's folder (`ctx.resolve_path`), progress and cancellation
            (`ctx.progress`), stats and notes for the report (`ctx.stats`, `ctx.warn`), limits.
        inputs : dict
            By input name: the upstream value; None for an unconnected optional input; a list for a
            multi input.
        params : dict
            Every param by name, validated and canonical (defaults filled in).

        Returns
        -------
        dict
            A value for every declared output, by name, of the declared type (the engine checks).
        """
        raise NotImplementedError  # abstract: every registered type overrides it

    def check(self, params: dict[str, Any], connected: set[str]) -> list[str]:
        """Cross-field rules (e.g. 'connect cube or image, not both'), as messages; [] when fine.

        Run at load (`Graph.problems`, `connected` = inputs with edges) and again by the engine right
        before `compute` (`connected` = inputs that received a value), whose failure is an InputError.
        """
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
    def first_output(cls, outs: dict[str, Any]) -> Any:
        """The value of the first *declared* output present in `outs` (None if none is): what "the
        node's output" means everywhere (a muted node may pass only its first output)."""
        return next((outs[p.name] for p in cls.outputs if p.name in outs), None)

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
            "cacheable": cls.cacheable,
            "uses_gl": cls.uses_gl,
        }


def coerce_param(cls: type[NodeType], name: str, value: Any, where: str,
                 parse: bool = False) -> tuple[Any, Problem | None]:
    """The one place a param value is checked: (canonical value, None) or (None, the Problem at `where`).

    `parse=True` reads `value` as command-line text (`--set`, `--over`) with the spec's own parser.
    The loader, `Graph.set_param`, `--set`, batch `--over`, the editor's commands and
    `nodeibl.testing` all come through here, so they accept and refuse exactly the same values.
    """
    spec = cls.param(name)
    if spec is None:
        known = ", ".join(p.name for p in cls.params) or "none"
        return None, Problem(where, f"unknown parameter: {cls.type_name} has no param '{name}' (its params: {known})")
    try:
        return (spec.parse(value) if parse else spec.coerce(value)), None
    except ParamValueError as exc:
        return None, Problem(where, str(exc))


def coerce_params(cls: type[NodeType], params: dict[str, Any], where: str) -> tuple[dict[str, Any], list[Problem]]:
    """Every value of `params` through `coerce_param` (each Problem names `where` and the param)."""
    values: dict[str, Any] = {}
    problems: list[Problem] = []
    for name, value in params.items():
        v, problem = coerce_param(cls, name, value, f"{where} param '{name}'")
        if problem is not None:
            problems.append(problem)
        else:
            values[name] = v
    return values, problems


def _copy(v: Any) -> Any:
    return list(v) if isinstance(v, list) else v


class Registry:
    """A catalogue of node types by name. Graphs and engines look types up in one of these.

    `BUILTINS` holds the built-in node families (a family is imported on the first lookup of one of
    its types, all of them for the catalogue or an unknown name). A test or a plug-in
    host makes its own with `BUILTINS.extended()`: types registered there are visible through it
    (and its children) only, so nothing leaks into the process-wide catalogue.
    """

    def __init__(self, parent: Registry | None = None, loader: Callable[[], None] | None = None,
                 finder: Callable[[str], None] | None = None) -> None:
        self._types: dict[str, type[NodeType]] = {}
        self._parent = parent
        self._loader = loader
        self._finder = finder  # registers one type by name (its module only) before `loader` runs

    def _load(self) -> None:
        if self._loader is not None:
            loader, self._loader = self._loader, None
            loader()

    def register(self, cls: type[NodeType]) -> type[NodeType]:
        """Add a node type (checks its declaration once, here); usable as a class decorator."""
        name = cls.type_name
        if not name:
            raise ValueError(f"{cls.__name__} has no type_name")
        known = self._types.get(name) or (self._parent.get(name) if self._parent else None)
        if known is not None and known is not cls:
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
        self._types[name] = cls
        return cls

    def get(self, type_name: str) -> type[NodeType] | None:
        cls = self._types.get(type_name)
        if cls is None and self._loader is not None:
            if self._finder is not None:
                self._finder(type_name)
                cls = self._types.get(type_name)
            if cls is None:
                self._load()
                cls = self._types.get(type_name)
        if cls is None and self._parent is not None:
            cls = self._parent.get(type_name)
        return cls

    def catalogue(self) -> dict[str, type[NodeType]]:
        """All node types visible here by name, sorted (a parent's first, overlaid by this one's)."""
        self._load()
        types = self._parent.catalogue() if self._parent is not None else {}
        types.update(self._types)
        return dict(sorted(types.items()))

    def extended(self, *types: type[NodeType]) -> Registry:
        """A child catalogue: everything here plus `types` (and whatever is registered on it later)."""
        child = Registry(parent=self)
        for cls in types:
            child.register(cls)
        return child


def _load_builtin_nodes() -> None:
    from .nodes import load_all

    with registering_into(BUILTINS):
        load_all()


_TYPE_NAME = re.compile(r'^\s+type_name\s*=\s*"([^"]+)"', re.MULTILINE)
_index: dict[str, str] | None = None


def builtin_index() -> dict[str, str]:
    """Built-in type name -> its module in `nodeibl.nodes`, read from the modules' sources (their
    `type_name = "..."` lines) without importing any: a graph then imports only the families it
    uses (a run of a small graph skipped ~0.1 s of node and algorithm modules). A type the scan
    misses is still found: `get` falls back to importing every family."""
    global _index
    if _index is None:
        index: dict[str, str] = {}
        spec = importlib.util.find_spec("nodeibl.nodes")  # the package's folder, not executed
        for folder in (spec.submodule_search_locations or []) if spec is not None else []:
            for path in sorted(Path(folder).glob("*.py")):
                if path.name.startswith("_"):
                    continue
                try:
                    text = path.read_text(encoding="utf-8")
                except OSError:
                    continue
                for name in _TYPE_NAME.findall(text):
                    index.setdefault(name, path.stem)
        _index = index
    return _index


def _find_builtin(type_name: str) -> None:
    module = builtin_index().get(type_name)
    if module is not None:
        with registering_into(BUILTINS):
            importlib.import_module(f"nodeibl.nodes.{module}")


#: The built-in node types; the default catalogue of `Graph` and `Engine`.
BUILTINS = Registry(loader=_load_builtin_nodes, finder=_find_builtin)


_target: list[Registry] = [BUILTINS]  # where `@register` puts types: BUILTINS unless redirected


def register(cls: type[NodeType]) -> type[NodeType]:
    """Class decorator: add a node type to the built-in catalogue (`BUILTINS`), or to the catalogue
    `registering_into` names while a plug-in module is imported."""
    return _target[-1].register(cls)


@contextmanager
def registering_into(catalogue: Registry) -> Iterator[Registry]:
    """While this is active, `@register` adds to `catalogue` instead of `BUILTINS`: the batch client
    imports `--preload` modules this way, so its own process-wide catalogue stays the built-ins."""
    _target.append(catalogue)
    try:
        yield catalogue
    finally:
        _target.pop()


def get(type_name: str) -> type[NodeType] | None:
    return BUILTINS.get(type_name)


def catalogue() -> dict[str, type[NodeType]]:
    """All built-in node types by name (loaded on first use)."""
    return BUILTINS.catalogue()

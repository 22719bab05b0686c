"""Drop-down choices for string params, asked of the node type (the editor offers, the model decides).

Why a UI-side provider: which strings are sensible can depend on the node's other params and on
files (DisplayTransform's displays come from its OCIO config), which the static param specs cannot
say. A node class that defines `choices(param_name, params) -> list[str] | None` (a classmethod)
gets an editable drop-down for each string param it answers; a param it answers None for, or any
failure (a bad config, OCIO missing), keeps the plain text field. The value is still free text:
the list is a menu, and the node's own check() judges what is typed.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

Provider = Callable[[dict[str, Any]], "list[str] | None"]


def provider(cls: type, name: str) -> Provider | None:
    """A function params -> the choices for `cls`'s param `name`, or None if the type offers none."""
    ask = getattr(cls, "choices", None)
    if not callable(ask):
        return None

    def get(params: dict[str, Any]) -> list[str] | None:
        try:
            got = ask(name, params)
        except Exception:  # noqa: BLE001 - a bad config or a missing library: no menu, the text field stays
            return None
        return None if got is None else [str(x) for x in got]

    return get if get(_probe(cls)) is not None else None


def _probe(cls: type) -> dict[str, Any]:
    """The type's default params (to ask once whether a param has choices at all)."""
    return {p.name: p.default for p in getattr(cls, "params", ())}

"""Built-in node families (installed as `nodeibl.nodes`). Every module here registers its node types
on import; they are discovered automatically, so a new family is just a new module.

Importing the package imports no family: the registry imports a family when a graph first names
one of its types (`registry.builtin_index`), and every family (`load_all`) for the catalogue."""

from __future__ import annotations

import importlib
import pkgutil


def load_all() -> None:
    """Import (and so register) every family, in name order."""
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if not info.name.startswith("_"):
            importlib.import_module(f"{__name__}.{info.name}")

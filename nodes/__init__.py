"""Built-in node families (installed as `nodeibl.nodes`). Every module here registers its node types
on import; they are discovered automatically, so a new family is just a new module."""

from __future__ import annotations

import importlib
import pkgutil

for _info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
    if not _info.name.startswith("_"):
        importlib.import_module(f"{__name__}.{_info.name}")

"""What a node sees while it computes: paths, cancellation, progress, stats, warnings, GL."""

from __future__ import annotations

import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .errors import Cancelled

DEFAULT_MEMORY_LIMIT = 2 * 1024**3


class CancelToken:
    """Cooperative cancellation: the scheduler checks it between nodes, long loops inside nodes."""

    def __init__(self) -> None:
        self._event = threading.Event()

    def cancel(self) -> None:
        self._event.set()

    @property
    def cancelled(self) -> bool:
        return self._event.is_set()

    def check(self) -> None:
        if self._event.is_set():
            raise Cancelled("evaluation cancelled")


ProgressCallback = Callable[[str, float, str], None]
"""progress(node_id, fraction of the whole evaluation done, message)."""


class ComputeContext:
    """Per-node services handed to `NodeType.compute`."""

    def __init__(self, node_id: str, node_type: str, base_dir: Path, cancel: CancelToken,
                 progress: Callable[[float, str], None] | None = None,
                 memory_limit: int = DEFAULT_MEMORY_LIMIT, diagnostics: bool = True) -> None:
        self.node_id = node_id
        self.node_type = node_type
        self.base_dir = base_dir
        self.cancel = cancel
        self._progress = progress
        self.memory_limit = memory_limit
        #: compute the optional accuracy checks in `stats` (they cost extra passes): on in the editor
        #: and with `nodeibl run --report`, off for a plain `run`, where nobody reads them
        self.diagnostics = diagnostics
        self.stats: dict[str, Any] = {}
        self.messages: list[str] = []
        #: False in the editor: Save passes its image through without writing (explicit Write only)
        self.write_outputs = True
        #: where writes may go (nodeibl.io.paths.WritePolicy); None = anywhere (library use)
        self.write_policy: Any = None

    def resolve_path(self, path: str) -> Path:
        """`~` expanded, relative paths against the graph file's folder, symlinks resolved: the very
        path the scheduler keys (nodeibl.io.paths.resolve_param_path)."""
        from .io.paths import resolve_param_path

        return resolve_param_path(self.base_dir, path)

    def check_cancelled(self) -> None:
        self.cancel.check()

    def progress(self, fraction: float, message: str = "") -> None:
        """Report progress inside this node (0..1); also a cancellation point."""
        self.cancel.check()
        if self._progress is not None:
            self._progress(min(max(fraction, 0.0), 1.0), message)

    def warn(self, message: str) -> None:
        """A note for the user (shown in the report, the CLI and on the node in the editor)."""
        self.messages.append(message)

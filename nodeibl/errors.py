"""Error types that carry *where* a problem is, so every message names its node, param, edge or file."""

from __future__ import annotations

from dataclasses import dataclass


class NodeiblError(Exception):
    """Base class: an error a user can act on (printed as one line, no traceback)."""


@dataclass(frozen=True)
class Problem:
    """One problem found in a graph or input: `where` names the node/param/edge/file."""

    where: str
    message: str

    def __str__(self) -> str:
        return f"{self.where}: {self.message}" if self.where else self.message


class GraphError(NodeiblError):
    """A graph failed validation; holds every problem found, not just the first."""

    def __init__(self, problems: list[Problem] | Problem | str, source: str = "") -> None:
        if isinstance(problems, str):
            problems = [Problem("", problems)]
        elif isinstance(problems, Problem):
            problems = [problems]
        self.problems = list(problems)
        self.source = source
        prefix = f"{source}: " if source else ""
        super().__init__("\n".join(prefix + str(p) for p in self.problems))


class InputError(NodeiblError):
    """A file or value given to a node is unusable (truncated, corrupt, too large, wrong kind)."""


class NodeError(NodeiblError):
    """A node failed while computing; names the node id and type."""

    def __init__(self, node_id: str, node_type: str, message: str) -> None:
        self.node_id = node_id
        self.node_type = node_type
        self.message = message
        super().__init__(f"node '{node_id}' ({node_type}): {message}")


class Cancelled(NodeiblError):
    """An evaluation was cancelled through its CancelToken."""

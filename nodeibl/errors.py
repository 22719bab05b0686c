"""Error types that carry *where* a problem is, so every message names its node, param, edge or file."""

from __future__ import annotations

from dataclasses import dataclass

#: process exit codes of every `nodeibl` command: ok, a graph or input error, a usage error
EXIT_OK, EXIT_ERROR, EXIT_USAGE = 0, 1, 2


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


class Cancelled(NodeiblError):
    """An evaluation was cancelled through its CancelToken."""


class UsageError(Exception):
    """Bad command-line usage (exit 2): an option's value, not the graph, is wrong."""

"""One path resolution for reading and for cache keys, and the checks every input path passes.

A path param is resolved the same way by the node that reads it and by the scheduler that keys it:
`~` expanded, relative paths joined to the graph's folder, symlinks resolved. Input files must be
regular files, checked with `stat` before any `open`, so a FIFO, a device or a folder is refused
instead of hanging a run (or `validate` saying ok).
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from ..errors import InputError


def resolve_param_path(base_dir: str | Path, value: str) -> Path:
    """`value` as the absolute, symlink-free path a node reads (never raises for odd names)."""
    if "\0" in value:
        raise InputError(f"{value!r}: a path cannot contain a NUL byte")
    p = Path(value).expanduser()
    if not p.is_absolute():
        p = Path(base_dir) / p
    try:
        return p.resolve()
    except (OSError, RuntimeError):  # a symlink loop: keep the lexical path, stat() reports it
        return Path(os.path.abspath(p))


def input_file_problem(path: str | Path) -> str | None:
    """Why `path` cannot be read as an input file, or None when it is a regular file."""
    try:
        st = os.stat(path)
    except ValueError:
        return "a path cannot contain a NUL byte"
    except OSError as exc:
        if exc.errno == 40:  # ELOOP
            return "symlink loop"
        return "no such file" if isinstance(exc, FileNotFoundError) else f"cannot read: {exc.strerror or exc}"
    mode = st.st_mode
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "is a folder, not a file"
    if stat.S_ISFIFO(mode):
        return "is a FIFO (named pipe), not a regular file"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "is a device, not a regular file"
    if stat.S_ISSOCK(mode):
        return "is a socket, not a regular file"
    return "is not a regular file"


def check_input_file(path: str | Path) -> Path:
    """Raise InputError naming the file unless it is a regular file."""
    why = input_file_problem(path)
    if why is not None:
        raise InputError(f"{_show(path)}: {why}")
    return Path(path)


def _show(path: str | Path) -> str:
    """A file name safe to print on one line (non-UTF-8 bytes and control characters escaped)."""
    text = os.fsdecode(path) if not isinstance(path, str) else path
    return text.encode("utf-8", "backslashreplace").decode("utf-8").replace("\n", "\\n")


def is_under(path: Path, folder: Path) -> bool:
    """True when the resolved `path` lies inside the resolved `folder`."""
    try:
        path.relative_to(folder)
    except ValueError:
        return False
    return True


class WritePolicy:
    """Where a graph may write: its own folder, the folders it is given (the current folder in
    `run`/`batch`, each `--allow-write DIR`), nothing else. A graph file received from someone else
    thus cannot overwrite `../victim/holiday.jpg` or an absolute path."""

    def __init__(self, graph_dir: str | Path, allowed: list[str | Path] | tuple = ()) -> None:
        self.graph_dir = Path(graph_dir).resolve()
        self.allowed = [self.graph_dir] + [resolve_param_path(".", os.fspath(a)) for a in allowed]

    def allows(self, target: str | Path) -> bool:
        t = resolve_param_path(self.graph_dir, os.fspath(target))
        return any(is_under(t, a) for a in self.allowed)

    def check(self, target: str | Path, what: str = "output") -> Path:
        """The resolved target, or InputError naming it and the way to allow it."""
        t = resolve_param_path(self.graph_dir, os.fspath(target))
        if not any(is_under(t, a) for a in self.allowed):
            raise InputError(f"{what} {_show(t)} is outside the graph's folder ({_show(self.graph_dir)}); "
                             f"pass --allow-write {_show(t.parent)} to allow it")
        return t


def check_output_target(path: str | Path, what: str) -> None:
    """Refuse, before any work, an output path that names a folder (or an existing non-file)."""
    try:
        st = os.stat(path)
    except ValueError:
        raise InputError(f"{what} {_show(path)}: a path cannot contain a NUL byte") from None
    except OSError:
        return  # not there yet: it will be created (the write itself reports a bad folder)
    if stat.S_ISDIR(st.st_mode):
        raise InputError(f"{what} {_show(path)}: is a folder; name a file")
    if not stat.S_ISREG(st.st_mode):
        raise InputError(f"{what} {_show(path)}: is not a regular file")

"""Atomic file writes: write a temp file beside the target, fsync, then rename over it.

A crash or a failing encoder never leaves a partial file at the target path.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

_UMASK = os.umask(0)
os.umask(_UMASK)  # read once: mkstemp makes 0600 files, the result should get the usual permissions


_TAG = "tmp"


def _remove_orphans(target: Path, suffix: str) -> None:
    """Remove temp files an earlier writer of `target` left when it was SIGKILLed: their name holds
    the writer's pid, and a pid that is no longer running on this machine cannot finish its write."""
    prefix = f".{target.stem}.{_TAG}"
    try:
        names = [n for n in os.listdir(target.parent) if n.startswith(prefix) and n.endswith(suffix)]
    except OSError:
        return
    for name in names:
        pid_text = name[len(prefix):].split(".", 1)[0]
        if not pid_text.isdigit() or int(pid_text) == os.getpid() or _alive(int(pid_text)):
            continue
        try:
            os.unlink(target.parent / name)
        except OSError:
            pass


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True
    return True


@contextmanager
def atomic_path(target: str | Path, suffix: str | None = None, durable: bool = True) -> Iterator[Path]:
    """Yield a temp path in the target's folder (same extension, for encoders that need it);
    on success it replaces the target, on error it is removed. `durable=False` skips the fsync: for
    cache entries, which are re-computed if a crash leaves them unreadable."""
    target = Path(target)
    if target.is_dir():  # the rename would fail with the temp file's name in the message
        raise IsADirectoryError(21, "is a folder, not a file", str(target))
    target.parent.mkdir(parents=True, exist_ok=True)
    suffix = suffix or target.suffix
    _remove_orphans(target, suffix)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.stem}.{_TAG}{os.getpid()}.", suffix=suffix, dir=target.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        if durable:
            with open(tmp_path, "rb+") as fh:
                os.fsync(fh.fileno())
        os.chmod(tmp_path, 0o666 & ~_UMASK)
        os.replace(tmp_path, target)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def atomic_write_bytes(target: str | Path, data: bytes) -> None:
    with atomic_path(target) as tmp:
        tmp.write_bytes(data)


def atomic_write_text(target: str | Path, text: str, durable: bool = True) -> None:
    with atomic_path(target, durable=durable) as tmp:
        tmp.write_bytes(text.encode("utf-8"))


"""One way of owning moderngl objects: a `with` scope that releases what it was given.

GL objects (buffers, textures, framebuffers, vertex arrays) are not freed by Python's garbage
collector on time (the driver keeps them until the context dies), so every module that makes them
releases them at the end of a `with` block: `GpuPasses`, `ChainTexture`, `DisplayRenderer` are
context managers, and short-lived objects go into a `GLOwner`.
"""

from __future__ import annotations

from typing import Any, Protocol, TypeVar


class _Releasable(Protocol):
    def release(self) -> Any: ...


T = TypeVar("T", bound=_Releasable)


class GLOwner:
    """Releases the GL objects handed to `add`, newest first, when its `with` block ends (also on error)."""

    def __init__(self) -> None:
        self._objects: list[_Releasable] = []

    def add(self, obj: T) -> T:
        """Own `obj` (returned, so creation and ownership are one expression)."""
        self._objects.append(obj)
        return obj

    def release(self) -> None:
        while self._objects:
            self._objects.pop().release()

    @property
    def live(self) -> int:
        """Objects still owned (tests check it drops to 0)."""
        return len(self._objects)

    def __enter__(self) -> GLOwner:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()

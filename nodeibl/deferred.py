"""Extra levels of a `Cube` chain computed when first read (`Cube.mips` may be a `DeferredLevels`).

Why: SpecularConvolve's GGX levels are ~1 CPU-s of llvmpipe compute in the issue-10 chain, and realtime
pbr with environment lights reads none of them (it prefilters its own residual at the exact roughness from
level 0); a node cannot know what its consumers read, so the levels are computed by whoever reads them
first, on that thread, exactly as they would have been computed eagerly (same function, same inputs).
Shapes are known up front, so `len`, sizes and byte counts never compute anything.
"""

from __future__ import annotations

import operator
import threading
from collections.abc import Callable, Iterator, Sequence

import numpy as np

#: compute(indices) -> one float32 array per index, in that order
Compute = Callable[[list[int]], list[np.ndarray]]


class DeferredLevels(Sequence):
    """A read-only sequence of float32 arrays of known shapes; each is computed once, on first read
    (thread-safe: concurrent readers wait for one computation). Iterating computes every missing level
    in one call (one upload of a source chain); indexing computes only that level."""

    def __init__(self, shapes: Sequence[tuple[int, ...]], compute: Compute) -> None:
        self._shapes = tuple(tuple(int(v) for v in s) for s in shapes)
        self._compute: Compute | None = compute
        self._done: dict[int, np.ndarray] = {}
        self._lock = threading.Lock()

    def __len__(self) -> int:
        return len(self._shapes)

    @property
    def shapes(self) -> tuple[tuple[int, ...], ...]:
        return self._shapes

    @property
    def nbytes(self) -> int:
        """Bytes of the levels once computed (float32), without computing them."""
        return sum(4 * int(np.prod(s)) for s in self._shapes)

    @property
    def computed(self) -> int:
        """How many levels have been computed so far."""
        with self._lock:
            return len(self._done)

    def __getitem__(self, i):  # noqa: ANN001, ANN204 - Sequence's int | slice protocol
        if isinstance(i, slice):
            return tuple(self._get(list(range(len(self)))[i]))
        k = operator.index(i)
        if k < 0:
            k += len(self)
        if not 0 <= k < len(self):
            raise IndexError("deferred level index out of range")
        return self._get([k])[0]

    def __iter__(self) -> Iterator[np.ndarray]:
        return iter(self._get(list(range(len(self)))))

    def _get(self, indices: list[int]) -> list[np.ndarray]:
        with self._lock:
            missing = [k for k in dict.fromkeys(indices) if k not in self._done]
            if missing:
                assert self._compute is not None
                arrays = self._compute(missing)
                if len(arrays) != len(missing):
                    raise RuntimeError(f"deferred levels: asked for {len(missing)}, got {len(arrays)}")
                for k, a in zip(missing, arrays, strict=True):
                    a = np.ascontiguousarray(a, dtype=np.float32)
                    if a.shape != self._shapes[k]:
                        raise RuntimeError(f"deferred level {k}: shape {a.shape}, expected {self._shapes[k]}")
                    self._done[k] = a
                if len(self._done) == len(self._shapes):
                    self._compute = None  # drop what the computation held (its source chain)
            return [self._done[k] for k in indices]

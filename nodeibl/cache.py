"""Result caches keyed by content hash: an in-memory LRU bounded in bytes, and an optional on-disk
store (`--cache-dir`) of `.npz` arrays + JSON, read with `allow_pickle=False` so it cannot run code."""

from __future__ import annotations

import json
import os
import threading
from collections import OrderedDict
from pathlib import Path
from typing import Any

import numpy as np

from .datatypes import decode, encode, value_nbytes
from .io.atomic import atomic_path, atomic_write_text

Outputs = dict[str, Any]
DEFAULT_MEMORY_BYTES = 2 * 1024**3
_DISK_FORMAT = 1


class MemoryCache:
    """Least-recently-used cache of node outputs, bounded by the bytes of their arrays."""

    def __init__(self, max_bytes: int = DEFAULT_MEMORY_BYTES) -> None:
        self.max_bytes = max_bytes
        self._items: OrderedDict[str, tuple[Outputs, int]] = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()

    def get(self, key: str) -> Outputs | None:
        with self._lock:
            item = self._items.get(key)
            if item is None:
                return None
            self._items.move_to_end(key)
            return item[0]

    def __contains__(self, key: str) -> bool:
        with self._lock:
            return key in self._items

    def put(self, key: str, outputs: Outputs, nbytes: int | None = None) -> None:
        size = value_nbytes(outputs) if nbytes is None else nbytes
        if size > self.max_bytes:
            return
        with self._lock:
            if key in self._items:
                self._bytes -= self._items.pop(key)[1]
            self._items[key] = (outputs, size)
            self._bytes += size
            while self._bytes > self.max_bytes and self._items:
                _, (_, old) = self._items.popitem(last=False)
                self._bytes -= old

    def clear(self) -> None:
        with self._lock:
            self._items.clear()
            self._bytes = 0

    @property
    def nbytes(self) -> int:
        return self._bytes

    def __len__(self) -> int:
        return len(self._items)


class DiskCache:
    """Content-addressed store in a folder: `<dir>/<k[:2]>/<k>.npz` + `<k>.json` (written last).

    Safe to share between processes (atomic renames); a corrupt entry is treated as a miss."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)

    def _paths(self, key: str) -> tuple[Path, Path]:
        folder = self.root / key[:2]
        return folder / f"{key}.npz", folder / f"{key}.json"

    def __contains__(self, key: str) -> bool:
        return self._paths(key)[1].exists()

    def get(self, key: str) -> Outputs | None:
        npz, meta = self._paths(key)
        try:
            doc = json.loads(meta.read_text(encoding="utf-8"))
            if doc.get("format") != _DISK_FORMAT:
                return None
            with np.load(npz, allow_pickle=False) as arrays:
                loaded = {name: arrays[name] for name in arrays.files}
            return decode(doc["outputs"], loaded)
        except Exception:  # noqa: BLE001 - any unreadable entry (truncated, zero-length, bad zip) is a miss
            return None

    def put(self, key: str, outputs: Outputs) -> None:
        npz, meta = self._paths(key)
        npz.parent.mkdir(parents=True, exist_ok=True)
        arrays: dict[str, np.ndarray] = {}
        doc = {"format": _DISK_FORMAT, "outputs": encode(outputs, arrays)}
        # no fsync: an entry a crash leaves unreadable is a cache miss (get() checks), not lost work
        with atomic_path(npz, durable=False) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, **arrays)
        atomic_write_text(meta, json.dumps(doc), durable=False)

    def size_bytes(self) -> int:
        return sum(f.stat().st_size for f in self.root.rglob("*") if f.is_file())


def file_digest(path: Path) -> str:
    """Cheap digest of a file the node reads: size + mtime (ns). Missing files digest as 'missing'."""
    try:
        st = os.stat(path)
    except OSError:
        return "missing"
    return f"{st.st_size}:{st.st_mtime_ns}"

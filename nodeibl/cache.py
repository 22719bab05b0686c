"""Result caches keyed by content hash: an in-memory LRU bounded in bytes, and an optional on-disk
store (`--cache-dir`) of `.npz` arrays + JSON, read with `allow_pickle=False` so it cannot run code.

Disk entries hold their own key, their output port names/types and a BLAKE3 checksum of the arrays
file; an entry that fails any check (copied over another key's entry, truncated, edited) is a miss.
Input files are keyed by a BLAKE3 digest of their bytes, memoised per process by
(device, inode, size, mtime_ns, ctime_ns), so a file replaced with the same size and mtime re-keys.
"""

from __future__ import annotations

import hashlib
import importlib.util
import io
import json
import os
import stat
import threading
from collections import OrderedDict
from pathlib import Path
from typing import Any

import blake3
import numpy as np

from .datatypes import decode, encode, type_of, value_nbytes
from .errors import InputError
from .io.atomic import atomic_path, atomic_write_text

Outputs = dict[str, Any]
DEFAULT_MEMORY_BYTES = 2 * 1024**3
_DISK_FORMAT = 2  # 2: entries carry key, ports and checksum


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

    def discard(self, key: str) -> None:
        """Forget one entry (the editor drops a slider drag's superseded results)."""
        with self._lock:
            item = self._items.pop(key, None)
            if item is not None:
                self._bytes -= item[1]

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
        try:
            self.root.mkdir(parents=True, exist_ok=True)
        except (OSError, ValueError) as exc:
            why = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
            raise InputError(f"--cache-dir {root}: cannot use as a cache folder ({why})") from None
        if not self.root.is_dir():
            raise InputError(f"--cache-dir {root}: is not a folder")

    def _paths(self, key: str) -> tuple[Path, Path]:
        folder = self.root / key[:2]
        return folder / f"{key}.npz", folder / f"{key}.json"

    def has(self, key: str) -> bool:
        """An entry for `key` is on disk (not verified: `get` may still call it a miss)."""
        return all(p.is_file() for p in self._paths(key))

    def get(self, key: str, ports: dict[str, str] | None = None) -> Outputs | None:
        """The entry for `key`, or None unless its stored key and checksum match and it holds every
        port in `ports` (name -> type; type "any" matches any) with that type."""
        npz, meta = self._paths(key)
        try:
            doc = json.loads(meta.read_text(encoding="utf-8"))
            if doc.get("format") != _DISK_FORMAT or doc.get("key") != key:
                return None
            stored = doc.get("ports")
            if not isinstance(stored, dict):
                return None
            if ports is not None and any(stored.get(k) != t and not (t == "any" and k in stored)
                                         for k, t in ports.items()):
                return None
            data = npz.read_bytes()
            if blake3.blake3(data).hexdigest() != doc.get("checksum"):
                return None
            with np.load(io.BytesIO(data), allow_pickle=False) as arrays:
                loaded = {name: arrays[name] for name in arrays.files}
            outputs = decode(doc["outputs"], loaded)
            if not isinstance(outputs, dict) or {k: type_of(v) for k, v in outputs.items()} != doc["ports"]:
                return None
            return outputs
        except Exception:  # noqa: BLE001 - any unreadable entry (truncated, zero-length, bad zip) is a miss
            return None

    def put(self, key: str, outputs: Outputs) -> None:
        """Store an entry (raises OSError when the folder cannot be written; callers warn)."""
        npz, meta = self._paths(key)
        npz.parent.mkdir(parents=True, exist_ok=True)
        arrays: dict[str, np.ndarray] = {}
        encoded = encode(outputs, arrays)
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        data = buf.getvalue()
        doc = {"format": _DISK_FORMAT, "key": key, "ports": {k: type_of(v) for k, v in outputs.items()},
               "checksum": blake3.blake3(data).hexdigest(), "outputs": encoded}
        # no fsync: an entry a crash leaves unreadable is a cache miss (get() checks), not lost work
        with atomic_path(npz, durable=False) as tmp:
            tmp.write_bytes(data)
        atomic_write_text(meta, json.dumps(doc, allow_nan=False), durable=False)


_digests: dict[tuple[int, int, int, int, int], str] = {}
_digest_lock = threading.Lock()


def _file_ident(path: Path) -> tuple[int, int, int, int, int] | str:
    """(dev, inode, size, mtime_ns, ctime_ns) of a regular file, else what stands for it in a key:
    'missing' or 'not-a-file:<kind>' (FIFOs, devices and folders are never opened)."""
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return "missing"
    if not stat.S_ISREG(st.st_mode):
        return f"not-a-file:{stat.S_IFMT(st.st_mode)}"
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)


def file_digest(path: Path) -> str:
    """BLAKE3 digest of a file a node reads, memoised by (dev, inode, size, mtime_ns, ctime_ns).

    Not-regular files (FIFOs, devices, folders) are never opened: they digest as their kind, and the
    node reading them refuses them. Missing or unreadable files digest as 'missing'."""
    ident = _file_ident(path)
    if isinstance(ident, str):
        return ident
    with _digest_lock:
        hit = _digests.get(ident)
    if hit is not None:
        return hit
    h = blake3.blake3()
    try:
        with open(path, "rb") as fh:
            while chunk := fh.read(1 << 20):
                h.update(chunk)
    except OSError:
        return "missing"
    digest = f"blake3:{h.hexdigest()}"
    with _digest_lock:
        _digests[ident] = digest
    return digest


def file_identity(path: Path) -> str:
    """A file's identity without reading it (the tuple `file_digest` memoises by), or the same
    'missing' / 'not-a-file' kinds. Stands in for the digest where no key outlives the process
    (Engine content_keys=False)."""
    ident = _file_ident(path)
    return ident if isinstance(ident, str) else "stat:" + ":".join(map(str, ident))


_fingerprint: str | None = None


def code_fingerprint() -> str:
    """The package version plus a digest of the installed engine, node and shader sources: part of
    every cache key, so a cache written by another checkout (changed results, un-bumped `version`)
    is never served. The editor (ui/) is left out: it does not change results."""
    global _fingerprint
    if _fingerprint is None:
        from . import __version__

        pkg = Path(__file__).resolve().parent
        roots = [pkg]
        for sub in ("nodes", "algo", "io", "shaders"):
            # the folder only: importing nodeibl.nodes would not import the families any more, but
            # find_spec runs nothing at all
            try:
                spec = importlib.util.find_spec(f"nodeibl.{sub}")
            except ImportError:
                continue
            if spec is not None and spec.submodule_search_locations:
                roots.append(Path(list(spec.submodule_search_locations)[0]).resolve())
        h = hashlib.sha256(__version__.encode())
        seen: set[Path] = set()
        for root in roots:
            # sources, shaders, and the compiled kernels (their C source, and the built module itself)
            files = sorted(root.glob("*.py")) + sorted(f for f in root.iterdir()
                                                       if f.suffix in (".glsl", ".vert", ".frag", ".comp", ".c", ".so"))
            for f in files:
                if f in seen or not f.is_file():
                    continue
                seen.add(f)
                h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
        if os.environ.get("NODEIBL_NO_KERNELS"):  # the numpy paths: the same results to float rounding, not bits
            h.update(b"no-kernels")
        _fingerprint = f"{__version__}:{h.hexdigest()[:16]}"
    return _fingerprint

"""Issue 12, point 1: cache keys that cannot go stale, and disk entries verified on read."""

from __future__ import annotations

import errno
import os
import shutil

import numpy as np
import pytest

from nodeibl import cache
from nodeibl.cache import DiskCache, file_digest
from nodeibl.datatypes import Image
from nodeibl.graph import Graph
from nodeibl.io.images import write_image
from nodeibl.scheduler import Engine
from tests._engine_nodes import CALLS, REGISTRY
from tests.conftest import PROBES


@pytest.fixture(autouse=True)
def _reset_calls():
    CALLS.clear()


def _load_graph(folder, path: str) -> Graph:
    g = Graph(folder, registry=REGISTRY)
    g.add_node("HDRLoad", "load", {"path": path})
    g.output = "load"
    return g


def test_replaced_file_with_same_size_and_mtime_is_re_read(tmp_path):
    """`cp -p` / `rsync -t`: same size, same mtime, other pixels -> a new key, never the old result."""
    probe, other = tmp_path / "probe.hdr", tmp_path / "other.hdr"
    write_image(probe, np.ones((8, 16, 3), np.float32))
    write_image(other, np.full((8, 16, 3), 2.0, np.float32))  # same run-length layout, same size
    g = _load_graph(tmp_path, "probe.hdr")
    cdir = str(tmp_path / "cache")
    first = Engine(cache_dir=cdir).evaluate(g).output("load").pixels.copy()
    st = probe.stat()
    shutil.copyfile(other, probe)
    os.utime(probe, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert probe.stat().st_size == st.st_size and probe.stat().st_mtime_ns == st.st_mtime_ns
    ev = Engine(cache_dir=cdir).evaluate(g)
    assert ev.reports["load"].status == "computed"
    assert not np.array_equal(ev.output("load").pixels, first)


def test_digest_is_of_content_and_memoised_by_inode_and_times(tmp_path):
    a, b = tmp_path / "a.bin", tmp_path / "b.bin"
    a.write_bytes(b"x" * 1000)
    b.write_bytes(b"x" * 1000)
    assert file_digest(a) == file_digest(b)  # same bytes, same digest
    b.write_bytes(b"y" * 1000)
    assert file_digest(a) != file_digest(b)
    assert file_digest(tmp_path / "none") == "missing"
    os.mkfifo(tmp_path / "fifo")  # never opened (it would block): digests as its kind
    assert file_digest(tmp_path / "fifo").startswith("not-a-file")


def test_tilde_path_is_read_and_keyed_as_the_home_file(tmp_path, monkeypatch):
    home = tmp_path / "home"
    home.mkdir()
    shutil.copy2(PROBES / "grace.hdr", home / "probe.hdr")
    monkeypatch.setenv("HOME", str(home))
    graph_dir = tmp_path / "graphs"
    graph_dir.mkdir()
    eng = Engine()
    tilde = _load_graph(graph_dir, "~/probe.hdr")
    absolute = _load_graph(graph_dir, str(home / "probe.hdr"))
    ev = eng.evaluate(tilde)
    assert ev.ok
    assert ev.reports["load"].key == eng.evaluate(absolute).reports["load"].key
    shutil.copy2(PROBES / "pisa.hdr", home / "probe.hdr")  # edited in the home folder: re-read
    assert eng.evaluate(tilde).reports["load"].status == "computed"


def test_symlinked_path_keys_like_its_target(tmp_path):
    shutil.copy2(PROBES / "grace.hdr", tmp_path / "real.hdr")
    (tmp_path / "link.hdr").symlink_to(tmp_path / "real.hdr")
    eng = Engine()
    k1 = eng.evaluate(_load_graph(tmp_path, "link.hdr")).reports["load"].key
    k2 = eng.evaluate(_load_graph(tmp_path, "real.hdr")).reports["load"].key
    assert k1 == k2


def test_code_fingerprint_is_part_of_every_key(monkeypatch):
    g = Graph(registry=REGISTRY)
    g.add_node("TestSource", "s", {"value": 1.0})
    eng = Engine()
    before = eng.node_key(g, g.nodes["s"], {})
    assert cache.code_fingerprint().startswith("0.")
    monkeypatch.setattr(cache, "_fingerprint", "other-checkout")
    assert eng.node_key(g, g.nodes["s"], {}) != before


def test_entry_copied_over_another_keys_entry_is_a_miss(tmp_path):
    dc = DiskCache(tmp_path)
    ka, kb = "a" * 64, "b" * 64
    dc.put(ka, {"image": Image(np.ones((2, 2, 3), np.float32))})
    dc.put(kb, {"image": Image(np.zeros((2, 2, 3), np.float32))})
    for ext in (".npz", ".json"):
        shutil.copy(tmp_path / "aa" / f"{ka}{ext}", tmp_path / "bb" / f"{kb}{ext}")
    assert dc.get(ka) is not None
    assert dc.get(kb) is None


def test_entry_with_edited_arrays_or_wrong_ports_is_a_miss(tmp_path):
    dc = DiskCache(tmp_path)
    k = "c" * 64
    dc.put(k, {"image": Image(np.ones((2, 2, 3), np.float32))})
    assert dc.get(k, {"image": "image"}) is not None
    assert dc.get(k, {"cube": "cube"}) is None  # another node type's ports
    assert dc.get(k, {"image": "lights"}) is None
    npz = tmp_path / "cc" / f"{k}.npz"
    other = tmp_path / "x"
    DiskCache(other).put(k, {"image": Image(np.full((2, 2, 3), 7.0, np.float32))})
    shutil.copy(other / "cc" / f"{k}.npz", npz)  # a valid npz, but not the one the entry describes
    assert dc.get(k) is None


def test_failing_cache_write_warns_and_the_run_goes_on(tmp_path, monkeypatch):
    def full(self, key, outputs):
        raise OSError(errno.ENOSPC, "No space left on device", str(self.root))

    monkeypatch.setattr(DiskCache, "put", full)
    g = Graph(registry=REGISTRY)
    g.add_node("TestSource", "s", {"value": 2.0})
    ev = Engine(cache_dir=str(tmp_path / "c")).evaluate(g, "s")
    assert ev.ok and np.all(ev.output("s").pixels == 2.0)
    assert any("No space left" in m for m in ev.reports["s"].messages)

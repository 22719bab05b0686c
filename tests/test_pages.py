"""numpy's transparent-huge-page advice is off in nodeibl's processes unless NODEIBL_HUGEPAGES=1."""

from __future__ import annotations

import subprocess
import sys

import pytest

from nodeibl.pages import configure_numpy_hugepages

try:
    from numpy._core import multiarray
except ImportError:  # numpy < 2
    from numpy.core import multiarray


@pytest.fixture
def restore_advice():
    before = multiarray._get_madvise_hugepage()
    yield
    multiarray._set_madvise_hugepage(before)


def test_the_switch_follows_the_environment(monkeypatch, restore_advice) -> None:
    monkeypatch.delenv("NODEIBL_HUGEPAGES", raising=False)
    assert configure_numpy_hugepages() is False and multiarray._get_madvise_hugepage() is False
    monkeypatch.setenv("NODEIBL_HUGEPAGES", "1")
    assert configure_numpy_hugepages() is True and multiarray._get_madvise_hugepage() is True


def test_a_cli_process_runs_without_the_advice(tmp_path) -> None:
    code = ("import sys\nfrom nodeibl.cli import main\nrc = main(['nodes'])\n"
            "from numpy._core import multiarray\nprint('advice', multiarray._get_madvise_hugepage())\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=tmp_path)
    assert out.stdout.strip().splitlines()[-1] == "advice False"


def test_a_run_that_caches_nothing_keys_files_by_identity(tmp_path) -> None:
    # `run` without --cache-dir, --cache-memory or --report never shows or stores a key: the probe's
    # bytes are not digested before the first node starts (a digest is 0.05 s at 8K); with a cache
    # or a report, the key is the content digest as before
    from nodeibl.cache import file_digest, file_identity
    from nodeibl.graph import Graph
    from nodeibl.scheduler import Engine

    probe = tmp_path / "p.bin"
    probe.write_bytes(b"x" * 1000)
    g = Graph()
    g.add_node("HDRLoad", "load", {"path": str(probe)})
    quick = Engine(memory_bytes=0, content_keys=False).plan(g, "load").keys["load"]
    full = Engine(memory_bytes=0).plan(g, "load").keys["load"]
    assert quick != full
    assert file_identity(probe).startswith("stat:") and file_digest(probe).startswith("blake3:")
    probe.write_bytes(b"y" * 1001)  # another file content: another key either way
    assert Engine(memory_bytes=0, content_keys=False).plan(g, "load").keys["load"] != quick
    assert file_identity(tmp_path / "none") == "missing" and file_identity(tmp_path).startswith("not-a-file")

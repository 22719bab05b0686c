"""numpy's transparent-huge-page advice is off in nodeibl's processes unless NODEIBL_HUGEPAGES=1."""

from __future__ import annotations

import json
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


# ------------------------------------------------------------------------- malloc reuse, prefaulting

_FAULTS = """
import resource, threading, numpy as np
from nodeibl.pages import configure_numpy_hugepages
configure_numpy_hugepages()  # 4 KiB pages, as in nodeibl's processes (numpy's advice would fault 2 MiB ones)
def faults():
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt
def fill(box):  # a 64 MiB array written and freed on its own thread, as a node's worker would
    a = np.empty(16 << 20, np.float32); a[:] = 1.0; box.append(float(a[-1])); del a
def second_fill():
    box = []
    t = threading.Thread(target=fill, args=(box,)); t.start(); t.join()
    before = faults()
    t = threading.Thread(target=fill, args=(box,)); t.start(); t.join()
    return faults() - before, box
"""


def _python(code: str, tmp_path, **env: str) -> list[str]:
    import os

    full = {k: v for k, v in os.environ.items() if k not in ("NODEIBL_MALLOC_REUSE",)}
    full.update(env)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=tmp_path, env=full)
    return out.stdout.strip().splitlines()


def _thp_always() -> bool:
    try:
        with open("/sys/kernel/mm/transparent_hugepage/enabled") as fh:
            return "[always]" in fh.read()
    except OSError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
@pytest.mark.skipif(_thp_always(), reason="THP 'always' maps fresh blocks in 2 MiB pages: no 4 KiB faults to count")
def test_reuse_serves_a_freed_big_block_again_without_faults(tmp_path) -> None:
    # 64 MiB is 16 384 pages: with glibc's defaults the second array is a fresh mmap, faulted in
    # again page by page; with the reuse policy it is the first one's block, already mapped
    code = _FAULTS + ("from nodeibl.pages import configure_malloc_reuse\n"
                      "on = configure_malloc_reuse()\nn, box = second_fill()\nprint(on, n, box)\n")
    plain = _FAULTS + "n, box = second_fill()\nprint(n, box)\n"
    on, n_reuse, box = _python(code, tmp_path)[-1].split(" ", 2)
    n_plain = int(_python(plain, tmp_path)[-1].split(" ", 1)[0])
    assert on == "True" and box == "[1.0, 1.0]"
    assert n_plain > 15000
    assert int(n_reuse) < 2000
    off = _python(code, tmp_path, NODEIBL_MALLOC_REUSE="0")[-1].split(" ", 2)
    assert off[0] == "False" and int(off[1]) > 15000


def test_only_a_command_line_run_sets_the_malloc_policy(tmp_path) -> None:
    g = tmp_path / "g.json"
    g.write_text(json.dumps({"format": "nodeibl-graph", "version": 1, "edges": [], "output": "c",
                             "nodes": [{"id": "c", "type": "Constant", "params": {"width": 4, "height": 2}}]}))
    report = "from nodeibl import pages\nprint('reuse', pages.malloc_reuse_active())\n"
    cli_run = ("import sys\nfrom nodeibl.cli import main\n"
               f"sys.argv = ['nodeibl', 'run', {str(g)!r}]\nrc = main()\n" + report)
    assert _python(cli_run, tmp_path)[-1] == "reuse True"
    assert _python(cli_run, tmp_path, NODEIBL_MALLOC_REUSE="0")[-1] == "reuse False"
    # a program calling main([...]) (the tests, an embedding tool) and the other commands keep theirs
    called = f"from nodeibl.cli import main\nrc = main(['run', {str(g)!r}])\n" + report
    assert _python(called, tmp_path)[-1] == "reuse False"
    listing = "import sys\nfrom nodeibl.cli import main\nsys.argv = ['nodeibl', 'nodes']\nrc = main()\n" + report
    assert _python(listing, tmp_path)[-1] == "reuse False"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="MADV_POPULATE_WRITE")
def test_prefault_maps_the_pages_and_keeps_the_contents(tmp_path) -> None:
    code = _FAULTS + (
        "from nodeibl.pages import prefault\n"
        "a = np.empty(8 << 20, np.float32)\nok = prefault(a[1:])\nbefore = faults()\na[:] = 2.0\n"
        "after = faults() - before\n"
        "b = np.arange(1 << 20, dtype=np.float32)\nsame = prefault(b) and bool((b == np.arange(1 << 20)).all())\n"
        "print(ok, after, same, prefault(np.empty(10)), prefault(a[::2]))\n")
    ok, after, same, tiny, strided = _python(code, tmp_path)[-1].split()
    if ok == "False":
        pytest.skip("kernel without MADV_POPULATE_WRITE (Linux < 5.14)")
    assert int(after) < 100  # 8 192 pages mapped by the one call: writing them faults (almost) none
    assert same == "True" and tiny == "False" and strided == "False"

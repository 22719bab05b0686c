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

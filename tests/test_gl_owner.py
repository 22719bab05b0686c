"""GL object ownership: `GLOwner` releases newest first, also when the block raises."""

from __future__ import annotations

import pytest

from nodeibl.algo.gl_owner import GLOwner


class _Obj:
    def __init__(self, name: str, log: list[str]) -> None:
        self.name, self.log = name, log

    def release(self) -> None:
        self.log.append(self.name)


def test_owner_releases_newest_first_on_exit() -> None:
    log: list[str] = []
    with GLOwner() as own:
        a = own.add(_Obj("a", log))
        own.add(_Obj("b", log))
        assert a.name == "a" and own.live == 2 and log == []
    assert log == ["b", "a"] and own.live == 0


def test_owner_releases_when_the_block_raises() -> None:
    log: list[str] = []
    with pytest.raises(RuntimeError, match="boom"), GLOwner() as own:
        own.add(_Obj("buf", log))
        raise RuntimeError("boom")
    assert log == ["buf"]


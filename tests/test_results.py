"""Result files: atomic writes with the usual permissions."""

from __future__ import annotations

import os
import stat

import pytest

from uavplan.results import write_atomic


@pytest.mark.parametrize("mask", [0o022, 0o077])
def test_atomic_write_gives_the_umask_permissions_and_leaves_the_umask(tmp_path, mask):
    before = os.umask(mask)
    try:
        write_atomic(tmp_path / "a.json", "{}\n")
        write_atomic(tmp_path / "b.bin", b"\x00\x01")
        assert os.umask(mask) == mask  # the write left the process's umask alone
    finally:
        os.umask(before)
    for name in ("a.json", "b.bin"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o666 & ~mask
    assert (tmp_path / "a.json").read_text() == "{}\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "b.bin"]  # no temp left


def test_atomic_write_keeps_the_old_file_when_writing_fails(tmp_path):
    path = tmp_path / "result.json"
    path.write_text("old\n")
    with pytest.raises(TypeError):
        write_atomic(path, 12345)  # neither text nor bytes: fails while writing
    assert path.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["result.json"]

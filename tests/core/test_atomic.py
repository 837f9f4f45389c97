"""Atomic writes: whole files, no temporaries left, permissions that follow the umask."""

from __future__ import annotations

import os
import stat

import pytest

from gcs.core.atomic import write_atomic


@pytest.mark.parametrize("mask", [0o022, 0o002, 0o077])
def test_mode_follows_the_umask_like_any_new_file(tmp_path, mask):
    old = os.umask(mask)
    try:
        written = write_atomic(tmp_path / "a.plan", "x")
        plain = tmp_path / "plain.txt"
        plain.write_text("x")
    finally:
        os.umask(old)
    assert stat.S_IMODE(written.stat().st_mode) == 0o666 & ~mask
    assert stat.S_IMODE(written.stat().st_mode) == stat.S_IMODE(plain.stat().st_mode)


def test_replaces_whole_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "sub" / "r.json"
    write_atomic(target, "old")
    write_atomic(target, b"new bytes")
    assert target.read_bytes() == b"new bytes"
    assert sorted(p.name for p in target.parent.iterdir()) == ["r.json"]


def test_a_failed_write_keeps_the_old_file(tmp_path):
    target = tmp_path / "r.json"
    write_atomic(target, "old")
    with pytest.raises(TypeError):
        write_atomic(target, object())  # neither text nor bytes: fails inside the write
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]

"""skinlod.files: exclusive temporary files renamed into place, no write onto a file that was read."""
from __future__ import annotations

import os

import pytest

from skinlod.errors import UnsafePathError
from skinlod.files import FileGuard, write_bytes


def test_write_replaces_a_planted_link_without_following_it(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("keep")
    out = tmp_path / "out"
    out.mkdir()
    (out / "a.glb.tmp").symlink_to(victim)  # the old predictable temporary name
    (out / "a.glb").symlink_to(victim)      # and the target itself
    write_bytes(out / "a.glb", b"new")
    assert victim.read_text() == "keep"
    assert not (out / "a.glb").is_symlink() and (out / "a.glb").read_bytes() == b"new"
    assert sorted(p.name for p in out.iterdir()) == ["a.glb", "a.glb.tmp"]  # no temporary left


def test_reads_are_protected_by_path_link_and_inode(tmp_path):
    source = tmp_path / "in.glb"
    source.write_bytes(b"input")
    guard = FileGuard([source])
    (tmp_path / "link.glb").symlink_to(source)
    os.link(source, tmp_path / "hard.glb")
    for target in (source, tmp_path / "link.glb", tmp_path / "hard.glb", tmp_path / "." / "in.glb"):
        with pytest.raises(UnsafePathError, match="refusing to overwrite"):
            guard.write_bytes(target, b"x")
    assert source.read_bytes() == b"input"


def test_a_file_is_written_once_and_plans_must_not_collide(tmp_path):
    guard = FileGuard()
    guard.write_bytes(tmp_path / "a.json", b"1")
    with pytest.raises(UnsafePathError, match="already wrote"):
        guard.write_bytes(tmp_path / "a.json", b"2")
    with pytest.raises(UnsafePathError, match="named twice"):
        guard.plan([tmp_path / "b.glb", tmp_path / "sub" / ".." / "b.glb"])
    assert (tmp_path / "a.json").read_bytes() == b"1"


def test_new_files_follow_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        path = write_bytes(tmp_path / "f.bin", b"x")
    finally:
        os.umask(old)
    assert (path.stat().st_mode & 0o777) == 0o644

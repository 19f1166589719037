"""Safe writes: atomic for regular files, plain for devices, FIFOs and stdout, symlinks followed."""

from __future__ import annotations

import os
import stat
import threading

import pytest

from toponav.core.fileio import atomic_path, atomic_write_bytes, atomic_write_text


def _leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def test_regular_file_is_replaced_atomically(tmp_path):
    p = tmp_path / "out.json"
    p.write_text("old")
    ino = p.stat().st_ino
    atomic_write_text(p, "new")
    assert p.read_text() == "new"
    assert p.stat().st_ino != ino  # a new file took its place: the old one was never half-written
    assert _leftovers(tmp_path) == []


def test_new_file_and_parent_folders_are_created(tmp_path):
    p = tmp_path / "a" / "b" / "out.bin"
    atomic_write_bytes(p, b"\x00\x01")
    assert p.read_bytes() == b"\x00\x01"
    assert stat.S_ISREG(p.stat().st_mode)


def test_failure_leaves_the_old_file(tmp_path):
    p = tmp_path / "out.txt"
    p.write_text("old")
    with pytest.raises(RuntimeError), atomic_path(p) as tmp:
        tmp.write_text("half")
        raise RuntimeError("boom")
    assert p.read_text() == "old"
    assert _leftovers(tmp_path) == []


def test_symlink_target_is_written_and_link_kept(tmp_path):
    target = tmp_path / "real.txt"
    target.write_text("old")
    link = tmp_path / "link.txt"
    link.symlink_to(target)
    atomic_write_text(link, "new")
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert target.read_text() == "new"
    with atomic_path(link) as tmp:  # the path form, as savefig/PIL use it
        tmp.write_text("newer")
    assert link.is_symlink() and target.read_text() == "newer"


def test_dangling_symlink_creates_its_target(tmp_path):
    link = tmp_path / "link.txt"
    link.symlink_to(tmp_path / "later.txt")
    atomic_write_text(link, "x")
    assert link.is_symlink() and (tmp_path / "later.txt").read_text() == "x"


def test_dev_null_is_written_not_replaced():
    before = os.stat("/dev/null")
    assert stat.S_ISCHR(before.st_mode)
    atomic_write_bytes("/dev/null", b"discarded")
    with atomic_path("/dev/null") as tmp:
        tmp.write_bytes(b"discarded too")
    after = os.stat("/dev/null")
    assert stat.S_ISCHR(after.st_mode) and after.st_rdev == before.st_rdev and after.st_ino == before.st_ino


def _read_fifo(path, into: list) -> threading.Thread:
    def reader():
        with open(path, "rb") as f:
            into.append(f.read())

    t = threading.Thread(target=reader, daemon=True)
    t.start()
    return t


@pytest.mark.parametrize("form", ["bytes", "path"])
def test_fifo_is_written_not_replaced(tmp_path, form):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got: list[bytes] = []
    t = _read_fifo(fifo, got)
    if form == "bytes":
        atomic_write_text(fifo, "through the pipe\n")
    else:
        with atomic_path(fifo) as tmp:
            tmp.write_text("through the pipe\n")
    t.join(timeout=10)
    assert not t.is_alive()
    assert got == [b"through the pipe\n"]
    assert stat.S_ISFIFO(fifo.stat().st_mode)
    assert _leftovers(tmp_path) == []


def test_dash_is_stdout(capfd):
    atomic_write_text("-", "to stdout\n")
    with atomic_path("-") as tmp:
        tmp.write_text("again\n")
    assert capfd.readouterr().out == "to stdout\nagain\n"
    assert not os.path.exists("-")


def test_directory_is_refused(tmp_path):
    with pytest.raises(IsADirectoryError):
        atomic_write_text(tmp_path, "x")
    assert tmp_path.is_dir()


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full")
def test_full_device_reports_the_error_and_stays_a_device():
    with pytest.raises(OSError) as info:
        atomic_write_bytes("/dev/full", b"x" * 10)
    assert info.value.errno == 28  # ENOSPC
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)


# -- output folders -------------------------------------------------------------------------


def test_atomic_dir_replaces_the_folder_as_a_whole(tmp_path):
    from toponav.core.fileio import OUTPUT_MARKER, atomic_dir

    out = tmp_path / "out"
    with atomic_dir(out) as d:
        (d / "a.png").write_text("1")
        (d / "cache").mkdir()
        (d / "cache" / "map.yaml").write_text("m")
        assert not out.exists()
    assert sorted(p.name for p in out.iterdir()) == sorted([OUTPUT_MARKER, "a.png", "cache"])
    with atomic_dir(out, keep=("cache",)) as d:
        assert (d / "cache" / "map.yaml").read_text() == "m"
        (d / "b.png").write_text("2")
    assert sorted(p.name for p in out.iterdir()) == sorted([OUTPUT_MARKER, "b.png", "cache"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_atomic_dir_on_error_leaves_the_old_folder(tmp_path):
    from toponav.core.fileio import atomic_dir

    out = tmp_path / "out"
    with atomic_dir(out) as d:
        (d / "old.txt").write_text("old")
    with pytest.raises(KeyboardInterrupt), atomic_dir(out) as d:
        (d / "new.txt").write_text("new")
        raise KeyboardInterrupt
    assert (out / "old.txt").read_text() == "old" and not (out / "new.txt").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_atomic_dir_follows_a_symlink_and_refuses_foreign_folders(tmp_path):
    from toponav.core.fileio import atomic_dir, output_dir_problem

    real = tmp_path / "real"
    real.mkdir()
    link = tmp_path / "link"
    link.symlink_to(real)
    with atomic_dir(link) as d:
        (d / "x").write_text("x")
    assert link.is_symlink() and (real / "x").read_text() == "x"
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    assert "did not write" in output_dir_problem(mine)
    with pytest.raises(FileExistsError), atomic_dir(mine):
        pass
    assert (mine / "notes.txt").read_text() == "keep me"
    (tmp_path / "file").write_text("f")
    assert output_dir_problem(tmp_path / "file") == "exists and is not a folder"

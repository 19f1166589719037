"""Safe file writes: a reader never sees half a file, a crash never loses the old one.

A regular file (or a path that does not exist yet) is written atomically: the
data goes to a temporary file beside it, which then replaces it. Anything else
is never replaced: a character or block device (``/dev/null``, ``/dev/stdout``),
a FIFO or a socket is opened and written plainly, and ``-`` means standard
output. A symlink is followed: its resolved target is written (atomically when
that is a regular file) and the link itself is kept.

An output *folder* (a report, a recorded drive, a benchmark's figures) is
written the same way as a whole: :func:`atomic_dir` fills a temporary folder
beside the target and moves it into place at the end, so a folder never mixes
the files of two runs and an interrupted run leaves the old folder as it was.
Such a folder carries a marker file (:data:`OUTPUT_MARKER`); a folder without
it that holds files is never replaced (it may be the user's own).
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import stat
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

STDOUT = "-"
OUTPUT_MARKER = ".toponav-output"
"""File in every output folder toponav wrote: such a folder may be replaced as a whole by the next run."""


def is_stdout(path: str | Path) -> bool:
    """True when ``path`` is ``-``, the conventional name for standard output."""
    return str(path) == STDOUT


def _destination(path: Path) -> tuple[Path, bool]:
    """The path to write and whether to write it plainly (not a regular file).

    A symlink resolves to its final target. A directory is refused: it is never
    what a file write means.
    """
    if path.is_symlink():
        path = Path(os.path.realpath(path))
    try:
        st = path.stat()
    except FileNotFoundError:
        return path, False
    if stat.S_ISDIR(st.st_mode):
        raise IsADirectoryError(errno.EISDIR, "is a directory, expected a file", str(path))
    return path, not stat.S_ISREG(st.st_mode)


def _stdout_buffer():
    out = sys.stdout
    return getattr(out, "buffer", None)


def _write_stdout(data: bytes) -> None:
    buf = _stdout_buffer()
    if buf is not None:
        sys.stdout.flush()
        buf.write(data)
        buf.flush()
    else:  # a text-only stream (for example a test's capture)
        sys.stdout.write(data.decode("utf-8", errors="replace"))
        sys.stdout.flush()


def _private_tmp(name: str) -> Path:
    fd, tmp = tempfile.mkstemp(prefix=f"toponav-{name}.", suffix=".tmp")
    os.close(fd)
    return Path(tmp)


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path to write; on success its contents reach ``path``.

    For a regular file or a new path, the temporary file sits beside ``path``
    (parent folders are created) and replaces it. For a device, a FIFO or ``-``
    the temporary file lives in the system's temporary folder and its bytes are
    written plainly into the destination at the end, so the destination itself
    is never replaced. On an exception the temporary file is removed and
    ``path`` is left as it was.
    """
    if is_stdout(path):
        plain, dest = True, None
    else:
        dest, plain = _destination(Path(path))
    if plain:
        tmp_path = _private_tmp("stdout" if dest is None else dest.name)
        try:
            yield tmp_path
            if dest is None:
                _write_stdout(tmp_path.read_bytes())
            else:
                with tmp_path.open("rb") as src, dest.open("wb") as dst:
                    shutil.copyfileobj(src, dst)
        finally:
            with contextlib.suppress(FileNotFoundError):
                tmp_path.unlink()
        return
    assert dest is not None
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent)
    os.close(fd)
    # mkstemp creates 0600 files; give the result the permissions a plain open() would.
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.replace(tmp_path, dest)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path``: atomically for a regular file, plainly for a device, FIFO or ``-``."""
    if is_stdout(path):
        _write_stdout(data)
        return
    dest, plain = _destination(Path(path))
    if plain:
        with dest.open("wb") as f:
            f.write(data)
        return
    with atomic_path(dest) as tmp:
        tmp.write_bytes(data)


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write UTF-8 ``text`` to ``path`` (see :func:`atomic_write_bytes`)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def output_dir_problem(path: str | Path) -> str | None:
    """Why the folder ``path`` cannot be replaced by :func:`atomic_dir`, or ``None`` when it can.

    A missing path, an empty folder and a folder toponav wrote (it holds
    :data:`OUTPUT_MARKER`) can be replaced; anything else, and the current
    folder or one above it, cannot.
    """
    p = Path(os.path.realpath(path))
    if not p.exists():
        return None
    if not p.is_dir():
        return "exists and is not a folder"
    cwd = Path.cwd().resolve()
    if p == cwd or p in cwd.parents:
        return "is the current folder (or holds it); name a new folder"
    try:
        entries = [e.name for e in os.scandir(p)]
    except OSError as err:
        return f"cannot list it: {err.strerror or err}"
    if entries and OUTPUT_MARKER not in entries:
        return (
            f"holds {len(entries)} file(s) toponav did not write; name a new or empty folder "
            f"(the folder is replaced as a whole)"
        )
    return None


def _copy_into(src: Path, dst: Path) -> None:
    """Copy the tree ``src`` to ``dst``, hard-linking files where the file system allows it."""

    def link_or_copy(a: str, b: str) -> None:
        try:
            os.link(a, b)
        except OSError:
            shutil.copy2(a, b)

    if src.is_dir():
        shutil.copytree(src, dst, copy_function=link_or_copy, symlinks=True)
    else:
        link_or_copy(str(src), str(dst))


@contextlib.contextmanager
def atomic_dir(path: str | Path, *, keep: tuple[str, ...] = ()) -> Iterator[Path]:
    """Yield a new, empty temporary folder; on success it replaces the folder ``path`` as a whole.

    The temporary folder sits beside ``path`` (same file system, same depth, so
    relative links out of it stay right) and holds :data:`OUTPUT_MARKER`. At
    the end the old folder, if any, is moved aside, the new one moved in and
    the old one deleted. On an exception (Ctrl-C included) the temporary
    folder is deleted and ``path`` is left as it was. ``keep`` names entries of
    the old folder (a cache) copied into the new one before the work. A
    symlink to a folder keeps pointing where it did: its target is replaced.

    Raises :class:`FileExistsError` when the folder cannot be replaced (see
    :func:`output_dir_problem`).
    """
    dest = Path(os.path.realpath(path))
    problem = output_dir_problem(dest)
    if problem is not None:
        raise FileExistsError(errno.EEXIST, problem, str(path))
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", suffix=".toponav-new", dir=dest.parent))
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)
        (tmp / OUTPUT_MARKER).write_text("written by toponav: the next run into this folder replaces it as a whole\n")
        for name in keep:
            old = dest / name
            if old.exists():
                _copy_into(old, tmp / name)
        yield tmp
        old_aside = None
        if dest.exists():
            old_aside = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", suffix=".toponav-old", dir=dest.parent))
            os.replace(dest, old_aside / "old")
        try:
            os.replace(tmp, dest)
        except BaseException:
            if old_aside is not None:
                os.replace(old_aside / "old", dest)
            raise
        if old_aside is not None:
            shutil.rmtree(old_aside, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise

"""Safe file writes: a reader never sees half a file, a crash never loses the old one.

A regular file (or a path that does not exist yet) is written atomically: the
data goes to a temporary file beside it, which then replaces it. Anything else
is never replaced: a character or block device (``/dev/null``, ``/dev/stdout``),
a FIFO or a socket is opened and written plainly, and ``-`` means standard
output. A symlink is followed: its resolved target is written (atomically when
that is a regular file) and the link itself is kept.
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

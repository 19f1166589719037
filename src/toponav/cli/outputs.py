"""Checks the CLI makes before the work: output paths writable, seeds in range.

An unwritable ``--json`` or ``--report`` should fail in no time, not after a
long run whose results it would then lose.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from toponav.core.errors import OutputError, ToponavError
from toponav.core.fileio import atomic_dir, is_stdout, output_dir_problem


def _nearest_existing(path: Path) -> Path:
    p = path.absolute()
    while not (p.exists() or p.is_symlink()) and p != p.parent:
        p = p.parent
    return p


def _probe_folder(folder: Path, option: str, path: Path) -> None:
    """Create and remove a file in ``folder``: the only test that a write will work (root, read-only mounts)."""
    if not folder.is_dir():
        raise OutputError(f"{option} {path}: {folder} is not a folder")
    try:
        fd, tmp = tempfile.mkstemp(prefix=".toponav-probe.", suffix=".tmp", dir=folder)
    except OSError as err:
        raise OutputError(f"{option} {path}: cannot write in {folder}: {err.strerror or err}") from None
    os.close(fd)
    os.unlink(tmp)


def check_output_file(path: str | Path | None, option: str) -> None:
    """Raise :class:`OutputError` unless a file can be written at ``path`` (``None``: no output asked).

    ``-``, an existing device or FIFO only need to be writable; a regular or new
    file needs a writable folder (the nearest existing one; missing folders are
    created by the write).
    """
    if path is None or is_stdout(path):
        return
    p = Path(path)
    if p.is_symlink():
        p = Path(os.path.realpath(p))
    if p.is_dir():
        raise OutputError(f"{option} {path}: is a folder, expected a file name")
    if p.exists() and not p.is_file():
        if not os.access(p, os.W_OK):
            raise OutputError(f"{option} {path}: not writable")
        return
    _probe_folder(_nearest_existing(p.parent), option, Path(path))


def check_output_dir(path: str | Path | None, option: str) -> None:
    """Raise :class:`OutputError` unless the folder ``path`` can be written (created if missing).

    The folder is written as a whole (see :func:`output_dir`): it must be new,
    empty or written by toponav before, and its parent must take a new folder.
    """
    if path is None:
        return
    p = Path(path)
    problem = output_dir_problem(p)
    if problem is not None:
        raise OutputError(f"{option} {path}: {problem}")
    real = Path(os.path.realpath(p))
    _probe_folder(_nearest_existing(real.parent), option, p)


@contextlib.contextmanager
def output_dir(path: str | Path, option: str, *, keep: tuple[str, ...] = ()) -> Iterator[Path]:
    """A temporary folder to fill; at the end it replaces ``path`` as a whole (:func:`core.fileio.atomic_dir`).

    An interrupted or failed command leaves ``path`` as it was; a finished one
    leaves only the files of this run there.
    """
    problem = output_dir_problem(path)
    if problem is not None:
        raise OutputError(f"{option} {path}: {problem}")
    with atomic_dir(path, keep=keep) as tmp:
        yield tmp


def check_seed(seed: int | None, option: str = "--seed") -> None:
    """Seeds are non-negative integers (numpy's seed sequences refuse the others)."""
    if seed is not None and seed < 0:
        raise ToponavError(f"{option}: expected a seed >= 0, got {seed}")

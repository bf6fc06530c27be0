"""Atomic file writes: a temporary file in the same folder, flushed, fsynced, then os.replace.

A reader sees either the old file or the complete new one, never a half-written file; when
writing fails the old file is left as it was and the temporary file is removed.
"""

from __future__ import annotations

import errno
import os
import re
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

import numpy as np

from navrl.errors import FileChanged, OutputError


@contextmanager
def atomic_open(path: str | os.PathLike) -> Iterator[IO[bytes]]:
    """A binary file to write ``path`` through, a piece at a time: a temporary file in the
    same folder, renamed over ``path`` when the block ends without an exception (and removed
    when it raises). Raises OutputError (a NavrlError and an OSError) when it cannot be
    written."""
    path = Path(path)
    folder = path.parent
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as e:
        raise OutputError(str(path), e, path.exists()) from e
    try:
        with os.fdopen(fd, "wb") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        # mkstemp makes the file 0600; keep an existing file's mode, else the usual 0644
        try:
            mode = path.stat().st_mode & 0o777
        except OSError:
            mode = 0o644
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException as e:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(e, OSError) and not isinstance(e, OutputError):
            raise OutputError(str(path), e, path.exists()) from e
        raise
    _fsync_dir(folder)


def _atomic_write(path: str | os.PathLike, write: Callable[[IO[bytes]], None]) -> None:
    """Raises OutputError (a NavrlError and an OSError) when the file cannot be written."""
    with atomic_open(path) as fh:
        write(fh)


def check_writable(path: str | os.PathLike) -> None:
    """OutputError now, before any work, when ``path`` could not be written later: its
    folder is missing or read-only, or a folder stands where the file would go. (A temporary
    file is created in the folder and removed, as the write itself will.)"""
    path = Path(path)
    if path.is_dir():
        raise OutputError(str(path), IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR)),
                          True)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as e:
        raise OutputError(str(path), e, path.exists()) from e
    os.close(fd)
    os.unlink(tmp)


def _fsync_dir(folder: Path) -> None:
    """Make the rename itself durable (best effort: not every OS lets a folder be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Replace ``path`` with ``data`` atomically."""
    _atomic_write(path, lambda fh: fh.write(data))


def atomic_write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> None:
    """Replace ``path`` with ``text`` atomically."""
    atomic_write_bytes(path, text.encode(encoding))


def atomic_save_npz(path: str | os.PathLike, arrays: dict[str, np.ndarray]) -> None:
    """Replace ``path`` with an uncompressed ``.npz`` of ``arrays`` atomically (no pickles:
    object arrays are refused)."""
    for name, a in arrays.items():
        if np.asarray(a).dtype == object:
            raise ValueError(f"array {name!r} has dtype object, which would need pickle")
    _atomic_write(path, lambda fh: np.savez(fh, allow_pickle=False, **arrays))


def append_at(path: str | os.PathLike, offset: int, data: bytes,
              same_as: os.stat_result | None = None) -> os.stat_result:
    """Write ``data`` at byte ``offset`` of ``path`` (created if ``offset`` is 0), cutting
    whatever followed, and fsync; returns the file's stat after the write (``st_size`` is the
    new length).

    FileChanged, with nothing written, when the file is not the one the caller wrote last:
    missing, shorter than ``offset``, or another file than ``same_as`` (the stat this
    returned last time): it was deleted, truncated or replaced meanwhile, and writing at
    ``offset`` would pad a new file with NUL bytes.

    Not atomic on its own: a crash mid-write can leave a torn tail. Callers record the
    returned length in an atomically written file (a checkpoint) and cut back to it when they
    read, so a torn tail is never taken for data.
    """
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDWR | (os.O_CREAT if offset == 0 else 0), 0o644)
    except FileNotFoundError:
        raise FileChanged(str(path)) from None
    except OSError as e:
        raise OutputError(str(path), e, path.exists()) from e
    try:
        with os.fdopen(fd, "r+b") as fh:
            now = os.fstat(fh.fileno())
            if now.st_size < offset or (same_as is not None and (now.st_dev, now.st_ino) !=
                                        (same_as.st_dev, same_as.st_ino)):
                raise FileChanged(str(path))
            fh.truncate(offset)
            fh.seek(offset)
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
            return os.fstat(fh.fileno())
    except OSError as e:
        raise OutputError(str(path), e, True) from e


def temporary_of(name: str) -> str | None:
    """The file a temporary file named ``name`` was being written for (``atomic_open``'s
    ``.<file>.<8 random characters>.tmp``), or None when ``name`` is not one."""
    match = _TEMPORARY.fullmatch(name)
    return match.group(1) if match else None


_TEMPORARY = re.compile(r"\.(.+)\.[a-z0-9_]{8}\.tmp")  # tempfile.mkstemp's random part

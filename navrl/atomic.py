"""Atomic file writes: a temporary file in the same folder, flushed, fsynced, then os.replace.

A reader sees either the old file or the complete new one, never a half-written file; when
writing fails the old file is left as it was and the temporary file is removed. A symlink is
written through: its target is replaced (the temporary file beside it), the link stays.

A command's output named by the user (``open_output``) may also be ``-`` (standard output),
or a FIFO or character device that exists (``/dev/stdout``, ``/dev/null``, a pipe of the
shell's): those are streamed to, as they cannot be replaced. Anything else that is not a
regular file (a folder, a block device, a socket) is refused.
"""

from __future__ import annotations

import errno
import os
import re
import stat
import sys
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

import numpy as np

from navrl.errors import FileChanged, OutputError

STDOUT = "-"  # as an output path: standard output
_TEMP_NAME_BYTES = 200  # of the target's name in a temporary file's; NAME_MAX is 255


def _error(path, code: int, reason: str) -> OutputError:
    return OutputError(str(path), OSError(code, reason), False, kept="nothing was written")


def _target(path: Path) -> Path:
    """The file a write of ``path`` replaces: a symlink's final target (so the link stays a
    link, and the temporary file goes beside the target), else ``path`` itself."""
    if not os.path.islink(path):
        return path
    target = Path(os.path.realpath(path))
    if os.path.islink(target):  # realpath stops at a loop of links
        raise _error(path, errno.ELOOP, "a loop of symbolic links")
    return target


def _not_regular(path, mode: int) -> OutputError | None:
    """Why a file of ``mode`` cannot be replaced by a write of ``path`` (None: it can)."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return OutputError(str(path), IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR)),
                           True)
    kind = ("a FIFO" if stat.S_ISFIFO(mode) else "a character device" if stat.S_ISCHR(mode)
            else "a block device" if stat.S_ISBLK(mode) else "a socket" if stat.S_ISSOCK(mode)
            else "not a regular file")
    return _error(path, errno.EINVAL, f"it is {kind}, not a regular file")


def _stat(path) -> os.stat_result | None:
    try:
        return os.stat(path)
    except FileNotFoundError:
        return None
    except OSError as e:
        raise OutputError(str(path), e, False) from e


def _temp_prefix(name: str) -> str:
    """``.NAME.`` with NAME cut so that the temporary file's name stays within NAME_MAX."""
    cut = os.fsdecode(os.fsencode(name)[:_TEMP_NAME_BYTES])
    return f".{cut}."


@contextmanager
def atomic_open(path: str | os.PathLike) -> Iterator[IO[bytes]]:
    """A binary file to write ``path`` through, a piece at a time: a temporary file in the
    same folder, renamed over ``path`` when the block ends without an exception (and removed
    when it raises). A symlink is written through to its target. Raises OutputError (a
    NavrlError and an OSError) when it cannot be written, or when what stands at ``path`` is
    not a regular file (a folder, a FIFO, a device: a rename would put a file in its place)."""
    given = Path(path)
    path = _target(given)
    st = _stat(path)
    refused = _not_regular(given, st.st_mode) if st is not None else None
    if refused is not None:
        raise refused
    folder = path.parent
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=_temp_prefix(path.name), suffix=".tmp")
    except OSError as e:
        raise OutputError(str(given), e, st is not None) from e
    try:
        with os.fdopen(fd, "wb") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        # mkstemp makes the file 0600; keep an existing file's mode, else the usual 0644
        os.chmod(tmp, stat.S_IMODE(st.st_mode) if st is not None else 0o644)
        os.replace(tmp, path)
    except BaseException as e:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(e, OSError) and not isinstance(e, OutputError):
            raise OutputError(str(given), e, os.path.exists(path)) from e
        raise
    _fsync_dir(folder)


def _atomic_write(path: str | os.PathLike, write: Callable[[IO[bytes]], None]) -> None:
    """Raises OutputError (a NavrlError and an OSError) when the file cannot be written."""
    with atomic_open(path) as fh:
        write(fh)


def check_writable(path: str | os.PathLike) -> None:
    """OutputError now, before any work, when ``path`` could not be written later: its
    folder is missing or read-only, or a folder (a block device, a socket) stands where the
    file would go. (A temporary file is created in the folder and removed, as the write
    itself will.) ``-``, a FIFO and a character device need only be writable: opening a FIFO
    here would end its reader's input."""
    if _output_kind(path)[0] != "file":
        return
    given = Path(path)
    target = _target(given)
    try:
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=_temp_prefix(target.name),
                                   suffix=".tmp")
    except OSError as e:
        raise OutputError(str(given), e, os.path.exists(target)) from e
    os.close(fd)
    os.unlink(tmp)


def _output_kind(path: str | os.PathLike) -> tuple[str, int | None]:
    """("file", None): written atomically; ("stream", None): opened and written in place;
    ("std", fd): this process's standard output (1) or error (2), such as ``/dev/stdout``.
    OutputError for anything that is none of them."""
    if os.fspath(path) == STDOUT:
        return "std", 1
    st = _stat(path)  # through links, /proc's too (/dev/stdout -> /proc/self/fd/1 -> a pipe)
    if st is None:
        return "file", None
    for fd in (1, 2):
        try:
            if os.path.samestat(st, os.fstat(fd)):
                return "std", fd
        except OSError:  # not open
            pass
    if stat.S_ISREG(st.st_mode):
        return "file", None
    if stat.S_ISFIFO(st.st_mode) or stat.S_ISCHR(st.st_mode):
        if not os.access(path, os.W_OK):
            raise OutputError(str(path), PermissionError(errno.EACCES,
                                                         os.strerror(errno.EACCES)), True)
        return "stream", None
    raise _not_regular(path, st.st_mode)


def is_stdout(path: str | os.PathLike) -> bool:
    """``path`` is ``-`` or names this process's standard output (``/dev/stdout`` ...)."""
    return _output_kind(path) == ("std", 1)


@contextmanager
def open_output(path: str | os.PathLike) -> Iterator[IO[bytes]]:
    """A binary file for a command's output named ``path``: a regular file (or a new one) is
    written atomically (``atomic_open``); ``-`` or a path naming standard output or error
    writes there; a FIFO or a character device is opened and written in place. OutputError
    (one line) when it cannot be written; an error writing standard output is raised as it
    is (the CLI reports it)."""
    kind, fd = _output_kind(path)
    if kind == "file":
        with atomic_open(path) as fh:
            yield fh
        return
    if kind == "std":
        text = sys.stdout if fd == 1 else sys.stderr
        text.flush()
        yield text.buffer
        text.buffer.flush()
        return
    fifo = stat.S_ISFIFO(os.stat(path).st_mode)
    try:  # a FIFO without a reader: refused at once, not waited for
        out = os.open(path, os.O_WRONLY | os.O_CLOEXEC | (os.O_NONBLOCK if fifo else 0))
    except OSError as e:
        if e.errno == errno.ENXIO:
            raise _error(path, e.errno, "no process reads from this FIFO") from None
        raise OutputError(str(path), e, True, kept="nothing was written") from e
    if fifo:
        os.set_blocking(out, True)
    try:
        with os.fdopen(out, "wb") as fh:
            yield fh
            fh.flush()
    except OSError as e:
        if isinstance(e, OutputError):
            raise
        kept = "what was written before stays written"
        if e.errno == errno.EPIPE:  # not as EPIPE, which click takes for a closed stdout
            closed = OutputError(str(path), OSError(None, "its reader closed it"), True, kept)
            closed.exit_code = 1
            raise closed from e
        raise OutputError(str(path), e, True, kept=kept) from e


def write_output(path: str | os.PathLike, data: bytes) -> None:
    """``data`` as a command's output named ``path`` (see ``open_output``)."""
    with open_output(path) as fh:
        fh.write(data)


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
        raise OutputError(str(path), e, os.path.exists(path)) from e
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

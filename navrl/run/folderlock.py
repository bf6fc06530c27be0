"""One writer per folder: an exclusive ``flock`` on the folder's ``lock`` file, which the kernel
releases when its holder ends, however it ends (kill -9 and the OOM killer included).

The file names its holder's pid for the refusal message only: a pid in a file proves nothing
(it may be stale, or reused by another process), so a file no process has locked, whatever it
says, never blocks a run. The holder removes the file when it lets go, while it still holds
it; a process that locked a file which was removed meanwhile (its inode is no longer the one
at the path) lets go and tries again, so two processes never both hold one folder. Forked
children close their copy of the lock, so a child that outlives its parent does not keep it.

A new run folder is made by one atomic mkdir (``claim_folder``): only the process whose mkdir
made it removes it again, under the lock and only while it holds nothing but the lock file,
when its run is refused before writing anything (``remove_if_unused``).
"""

from __future__ import annotations

import fcntl
import os
import stat
import time
from pathlib import Path

from navrl.errors import SHOWN_PATH, NavrlError, OutputError, RunDirError, one_line

LOCK = "lock"
_ATTEMPTS = 100  # rounds of "locked a file that was removed meanwhile" before giving up
_HELD: set[FolderLock] = set()  # the locks this process holds (closed in forked children)


class LockBusy(Exception):
    """Another live process holds the folder; ``pid`` is what its lock file says (or None)."""

    def __init__(self, pid: int | None):
        super().__init__(pid)
        self.pid = pid


class FolderGone(Exception):
    """The folder is not there (never made, or removed by a refused run that had made it)."""


class FolderLock:
    """The lock of one folder; ``acquire`` takes it or raises, ``release`` lets it go."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.path = self.folder / LOCK
        self.fd: int | None = None
        self.owner: int | None = None  # the pid that took it (a forked child does not hold it)

    @property
    def held(self) -> bool:
        return self.fd is not None and self.owner == os.getpid()

    def acquire(self) -> None:
        """Take the lock without waiting: LockBusy when a live process holds it, FolderGone
        when the folder is missing, RunDirError / OutputError when ``lock`` is not a lock
        file this process can open (a folder, a link, a pipe; no permission)."""
        if self.held:
            return
        for _ in range(_ATTEMPTS):
            fd = self._open()
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                pid = _holder(fd)
                os.close(fd)
                raise LockBusy(pid) from None
            except OSError as e:  # a file system without locks (ENOLCK)
                os.close(fd)
                raise RunDirError(f"{self.path}: cannot be locked ({e.strerror}); use an --out "
                                  "on a local file system") from None
            if _same_file(fd, self.path):
                self.fd, self.owner = fd, os.getpid()
                _HELD.add(self)
                _write_pid(fd)
                return
            os.close(fd)  # its holder removed it as this process locked it: take the new one
        raise RunDirError(f"{self.path}: cannot take the folder's lock (the file keeps being "
                          "replaced)")

    def release(self, remove_folder: bool = False) -> None:
        """Let go, removing the lock file first (and then the folder, if asked and empty).
        Nothing in a process that does not hold it (a forked child)."""
        if not self.held:
            return
        try:
            if _same_file(self.fd, self.path):  # never another process's lock file
                os.unlink(self.path)
            if remove_folder:
                os.rmdir(self.folder)
        except OSError:
            pass  # a file someone put there meanwhile keeps the folder
        finally:
            os.close(self.fd)
            self.fd = self.owner = None
            _HELD.discard(self)

    def _open(self) -> int:
        # O_NOFOLLOW: a link is not our file; O_NONBLOCK: a pipe put there must not hang
        flags = os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0)
        try:
            fd = os.open(self.path, os.O_RDWR | flags, 0o644)
        except FileNotFoundError:
            raise FolderGone(str(self.folder)) from None
        except IsADirectoryError:
            raise RunDirError(f"{self.path}: is a folder, where navrl keeps the folder's lock "
                              "file; remove it, or use another --out") from None
        except PermissionError as e:
            try:  # a read-only lock file can be locked all the same (the pid is not written)
                fd = os.open(self.path, os.O_RDONLY | flags & ~os.O_CREAT)
            except OSError:
                raise OutputError(str(self.path), e, False) from e
        except OSError as e:
            if os.path.islink(self.path):
                raise RunDirError(f"{self.path}: is a link, where navrl keeps the folder's lock "
                                  "file; remove it, or use another --out") from None
            raise OutputError(str(self.path), e, False) from e
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            raise RunDirError(f"{self.path}: is not a regular file, where navrl keeps the "
                              "folder's lock file; remove it, or use another --out")
        return fd


def _same_file(fd: int, path: Path) -> bool:
    """Whether ``path`` is (still) the file open as ``fd``."""
    try:
        at_path = os.stat(path, follow_symlinks=False)
    except OSError:
        return False
    mine = os.fstat(fd)
    return (mine.st_dev, mine.st_ino) == (at_path.st_dev, at_path.st_ino)


def _write_pid(fd: int) -> None:
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    except OSError:
        pass  # informative only (a read-only lock file)


def _holder(fd: int) -> int | None:
    """The pid the holder wrote (it writes just after it locks: wait a moment for it)."""
    for _ in range(20):
        text = os.pread(fd, 32, 0)
        if text.endswith(b"\n"):
            try:
                return int(text)
            except ValueError:
                return None
        time.sleep(0.005)
    return None


def _forget_in_child() -> None:
    """A forked child holds no lock: close its copies, so that the lock ends with the
    process that took it, whatever the child does."""
    for lock in list(_HELD):
        try:
            os.close(lock.fd)
        except OSError:
            pass
        lock.fd = lock.owner = None
    _HELD.clear()


os.register_at_fork(after_in_child=_forget_in_child)


def claim_folder(path: Path) -> bool:
    """Make the run folder ``path`` (and its parents): True when this call made it, False when
    it was there already (one atomic mkdir decides, however many runs start together)."""
    path = Path(path)
    shown, parent = one_line(str(path), SHOWN_PATH), one_line(str(path.parent), SHOWN_PATH)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise RunDirError(f"{parent}: cannot create the run folder's parent "
                          f"({e.strerror})") from None
    try:
        path.mkdir()
        return True
    except FileExistsError:
        if path.is_dir():
            return False
        raise RunDirError(f"{shown}: exists and is not a folder") from None
    except OSError as e:
        raise RunDirError(f"{shown}: cannot create the run folder ({e.strerror})") from None


def remove_if_unused(folder: Path) -> None:
    """Remove ``folder`` if no process holds it and it holds nothing but a lock file: what a
    run that made it leaves when it is refused. Best effort and silent: a folder in use, or
    with anything in it, stays."""
    lock = FolderLock(folder)
    try:
        lock.acquire()
    except (LockBusy, FolderGone, NavrlError, OSError):
        return
    try:
        empty = all(name == LOCK for name in os.listdir(folder))
    except OSError:
        empty = False
    lock.release(remove_folder=empty)

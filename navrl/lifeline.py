"""Child processes that die with their parent, even when the parent is killed with SIGKILL.

navrl's workers (the simulator's shards, the navigator's background validator, a sweep's
pool workers) ignore SIGINT and SIGTERM, so that the run alone decides what Ctrl-C means; a
parent killed outright (``kill -9``, the OOM killer) cannot end them. So the parent makes a
``Ticket`` just before it starts a child (``ticket()``), hands it to the child (inherited by
fork, or pickled by spawn as a process argument) and the child calls ``hold(ticket)`` first:

- On Linux the kernel sends the child SIGKILL when the parent dies (``PR_SET_PDEATHSIG``).
  The kernel ties it to the parent *thread* that started the child, so it is set only when
  that was the main thread. A parent that died before the child set it is caught by
  comparing ``os.getppid()`` with the parent's pid afterwards.
- Everywhere, a thread of the child waits on a pipe whose only writer is the parent: the end
  of file that the parent's death brings ends the child at once, whatever it is doing. (A
  forked child closes its copy of the writer first.)
- The child's stdout is pointed at /dev/null: results travel through pipes and shared
  memory, and a child must not keep a pipeline reading the parent's stdout open. Its stderr
  is kept for what only it can report (a Python fatal error, a warning), and goes when the
  child does.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import multiprocessing
import os
import signal
import sys
import threading
from dataclasses import dataclass

PR_SET_PDEATHSIG = 1  # linux/prctl.h
EXIT_ORPHANED = 70  # what a child whose parent is gone exits with (EX_SOFTWARE)

_pipe: tuple[int, object, object] | None = None  # (owner pid, reader, writer)


def _lifeline_pipe() -> tuple[object, object]:
    """This process's pipe to its children: made once per process (a forked child that
    starts children of its own makes its own)."""
    global _pipe
    if _pipe is None or _pipe[0] != os.getpid():
        reader, writer = multiprocessing.Pipe(duplex=False)  # non-inheritable across exec
        _pipe = (os.getpid(), reader, writer)
    return _pipe[1], _pipe[2]


@dataclass
class Ticket:
    """What a child needs to die with the parent that made this: the parent's pid, whether
    the main thread starts the child, the pipe's reading end (and, in a forked child, the
    inherited writing end, to close)."""

    parent: int
    by_main_thread: bool
    reader: object
    writer: object | None

    def __getstate__(self) -> dict:
        # a spawned child must not hold the writer: its end of file would never come
        return {**self.__dict__, "writer": None}


def ticket() -> Ticket:
    """Made in the parent, in the thread that starts the child, just before it does."""
    reader, writer = _lifeline_pipe()
    return Ticket(os.getpid(), threading.current_thread() is threading.main_thread(), reader,
                  writer)


def _set_parent_death_signal() -> bool:
    """PR_SET_PDEATHSIG = SIGKILL for this process; whether the kernel took it."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _watch(reader) -> None:
    """Block on the pipe; its end of file (or any error on it) means the parent is gone."""
    try:
        while True:
            reader.recv_bytes()
    except BaseException:  # noqa: BLE001 - EOFError, OSError: either way the parent is gone
        os._exit(EXIT_ORPHANED)  # no clean-up: it could wait on a reader that is gone


def _release_stdout() -> None:
    try:
        sys.stdout.flush()
    except (OSError, ValueError, AttributeError):
        pass
    try:
        null = os.open(os.devnull, os.O_WRONLY)
    except OSError:
        return
    os.dup2(null, 1)
    os.close(null)


def hold(t: Ticket, parent_death_signal: bool = True) -> None:
    """In the child, first thing: die with the parent (see the module's docstring).
    ``parent_death_signal`` False leaves it to the pipe alone (how a platform without
    ``prctl`` behaves)."""
    if t.writer is not None:
        t.writer.close()  # forked: this copy of the writer would keep the pipe open
    _release_stdout()
    if parent_death_signal and t.by_main_thread:
        _set_parent_death_signal()
    if os.getppid() != t.parent:  # the parent died before the kernel was told
        os._exit(EXIT_ORPHANED)
    threading.Thread(target=_watch, args=(t.reader,), daemon=True,
                     name="navrl-lifeline").start()


__all__ = ["Ticket", "ticket", "hold", "EXIT_ORPHANED"]

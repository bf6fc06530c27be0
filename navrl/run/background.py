"""A worker process beside a run, for work whose result the run needs later, not now.

The navigator's greedy validation is such work: about 30 s for every 100 k of a 1 M-step run.

``Background.submit(fn, *args)`` queues ``fn(*args)`` (a module-level function; its arguments
are pickled when submitted, so later changes to them do not reach it); ``done()`` returns the
results that have arrived, ``wait()`` all of them, always in submission order, so what the run
does with them is what it would have done with the same calls made in line. The worker is a
spawned interpreter (no threads or locks of the run's), started with SIGINT and SIGTERM
ignored: Ctrl-C reaches the whole process group, and the run alone decides what it means. It
exits when the run closes it or kills it, and dies with the run, even one killed outright
(``navrl.lifeline``). ``InLine`` has the same interface and runs
each job as it is submitted.
"""

from __future__ import annotations

import os
import queue
import signal
import traceback
from collections.abc import Callable

from navrl.lifeline import Ticket, hold, ticket

POLL_S = 0.2  # how often a waiting run looks at its stop flag and at the worker
SIGNALS = (signal.SIGINT, signal.SIGTERM)  # what the worker leaves to the run
NICE = 10  # the worker's niceness, added to the run's


class BackgroundError(RuntimeError):
    """The worker died, or a job raised (its traceback is the message)."""


class BackgroundStopped(Exception):
    """``wait``'s ``should_stop`` said yes: the pending results are abandoned."""


def _serve(jobs, results, lifeline: Ticket) -> None:
    hold(lifeline)
    try:  # the run's own processes first: it waits on them every step, on this only at the end
        os.nice(NICE)
    except OSError:
        pass
    while True:
        job = jobs.get()
        if job is None:
            return
        fn, args = job
        try:
            results.put(("ok", fn(*args)))
        except BaseException:  # noqa: BLE001 - the run reports it; the worker stays up
            results.put(("error", traceback.format_exc()))


class Background:
    """A lazily started one-process worker; use as a context manager (``kill`` on the way out
    unless ``close`` finished it)."""

    def __init__(self) -> None:
        self.proc = None
        self.jobs = self.results = None
        self.pending = 0

    def _start(self) -> None:
        import multiprocessing

        ctx = multiprocessing.get_context("spawn")
        self.jobs, self.results = ctx.Queue(), ctx.Queue()
        self.proc = ctx.Process(target=_serve, args=(self.jobs, self.results, ticket()),
                                daemon=True, name="navrl-background")
        # a child started with SIGINT and SIGTERM ignored keeps them ignored (Python installs
        # its own handler only over the default), so a signal to the process group, even in
        # the child's start-up, is the run's alone to act on: it stops, then kills the worker
        old = {sig: signal.signal(sig, signal.SIG_IGN) for sig in SIGNALS}
        try:
            self.proc.start()
        finally:
            for sig, handler in old.items():
                signal.signal(sig, handler)

    def submit(self, fn: Callable, *args) -> None:
        if self.proc is None:
            self._start()
        self.jobs.put((fn, args))
        self.pending += 1

    def _take(self, timeout: float | None) -> object:
        try:
            if timeout is None:
                status, value = self.results.get_nowait()
            else:
                status, value = self.results.get(timeout=timeout)
        except queue.Empty:
            if not self.proc.is_alive():
                raise BackgroundError(f"the background worker died (exit code "
                                      f"{self.proc.exitcode}) with {self.pending} jobs "
                                      "pending") from None
            raise
        self.pending -= 1
        if status == "error":
            raise BackgroundError(f"a background job failed:\n{value}")
        return value

    def done(self) -> list:
        """The results that have arrived, oldest first (none waits)."""
        out = []
        while self.pending:
            try:
                out.append(self._take(None))
            except queue.Empty:
                break
        return out

    def wait(self, should_stop: Callable[[], bool] = lambda: False) -> list:
        """Every pending result, oldest first; BackgroundStopped once ``should_stop`` says
        yes (the results not yet taken are lost)."""
        out = []
        while self.pending:
            if should_stop():
                raise BackgroundStopped(f"{self.pending} background jobs abandoned")
            try:
                out.append(self._take(POLL_S))
            except queue.Empty:
                continue
        return out

    def close(self) -> None:
        """Finish: the worker exits (killed, if results are still pending: a worker exits
        only once what it sent has been read)."""
        if self.proc is None:
            return
        if self.pending:
            self.kill()
            return
        self.jobs.put(None)
        self.proc.join()
        self.proc = None

    def kill(self) -> None:
        """Stop now: the worker and whatever it was running are gone."""
        if self.proc is not None:
            self.proc.kill()
            self.proc.join()
            self.proc = None
            for q in (self.jobs, self.results):
                q.cancel_join_thread()  # a job still in the pipe is dropped, not waited on
                q.close()
        self.pending = 0

    def __enter__(self) -> Background:
        return self

    def __exit__(self, kind, *exc) -> None:
        if kind is None:
            self.close()
        else:
            self.kill()


class InLine:
    """``Background``'s interface with each job run when it is submitted, in this process."""

    def __init__(self) -> None:
        self.results: list = []

    def submit(self, fn: Callable, *args) -> None:
        self.results.append(fn(*args))

    def done(self) -> list:
        out, self.results = self.results, []
        return out

    def wait(self, should_stop: Callable[[], bool] = lambda: False) -> list:  # noqa: ARG002
        return self.done()

    def __enter__(self) -> InLine:
        return self

    def __exit__(self, *exc) -> None:
        self.results = []


__all__ = ["Background", "BackgroundError", "BackgroundStopped", "InLine"]

"""Where a sweep's trials run: in this process, in local worker processes, or on Ray.

Every backend runs ``navrl.run.trial.run_trial`` on the same ``TrialSpec`` data and yields
each ``TrialOutcome`` as it arrives, in whatever order trials finish. Outcomes travel back
as data (rows and the run folder's bytes), so a Ray worker on another machine needs no
shared filesystem. Once ``should_stop`` says yes, no trial starts; running ones stop at
their next step and come back "interrupted" (never recorded). Local workers die with the
driver, even one killed outright (``navrl.lifeline``). Ray is imported only here, and only
when asked for.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from navrl.errors import HostError, NavrlError, one_line
from navrl.lifeline import Ticket, hold, ticket
from navrl.run.trial import TrialOutcome, TrialSpec, run_trial

POLL_S = 0.2  # how often the driver looks at should_stop while it waits
RAY_MISSING = "--ray needs Ray, an optional extra: pip install 'navrl[ray]'"
_BLAS = {v: "1" for v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}


def run_trials(specs: list[TrialSpec], jobs: int | None = None, ray: str | None = None,
               should_stop: Callable[[], bool] = lambda: False) -> Iterator[TrialOutcome]:
    """Run ``specs`` and yield their outcomes as they finish.

    ``ray`` None runs them on this machine: ``jobs`` worker processes (default: the cores),
    or in this process when ``jobs`` is 1. ``ray`` "local" starts a Ray runtime here with
    ``jobs`` CPUs; any other value is the address of a running Ray cluster ("auto": the
    one this machine belongs to).
    """
    if not specs:
        return iter(())
    if ray is not None:
        return _on_ray(specs, ray, jobs, should_stop)
    jobs = jobs or os.cpu_count() or 1
    if jobs == 1:
        return _in_process(specs, should_stop)
    return _in_processes(specs, min(jobs, len(specs)), should_stop)


# --------------------------------------------------------------------------- this process
def _in_process(specs: list[TrialSpec], should_stop) -> Iterator[TrialOutcome]:
    for spec in specs:
        if should_stop():
            return
        yield run_trial(spec, should_stop)


# --------------------------------------------------------------------------- local processes
_STOP = None  # a worker's view of the driver's stop event


class _Every:
    """``should_stop`` for a trial: the shared event, read every ``n``-th call (a training
    step is ~0.1 ms; reading an event takes a lock)."""

    def __init__(self, event, n: int = 64):
        self.event, self.n, self.calls = event, n, 0

    def __call__(self) -> bool:
        self.calls += 1
        return self.calls % self.n == 0 and self.event.is_set()


def _worker_start(stop, lifeline: Ticket) -> None:
    global _STOP
    hold(lifeline)
    _STOP = stop
    # Ctrl-C reaches the whole process group: the driver alone decides, through the event
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from navrl.memory import tune_malloc

    tune_malloc()


def _worker_trial(spec: TrialSpec) -> TrialOutcome:
    if _STOP.is_set():
        return TrialOutcome(spec.key, "interrupted")
    return run_trial(spec, _Every(_STOP))


def _in_processes(specs: list[TrialSpec], jobs: int, should_stop) -> Iterator[TrialOutcome]:
    import multiprocessing

    # spawn, not fork: a worker starts from a clean interpreter (no driver threads or locks)
    ctx = multiprocessing.get_context("spawn")
    stop = ctx.Event()
    for var, value in _BLAS.items():  # the workers inherit them before NumPy loads
        os.environ.setdefault(var, value)
    pool = ProcessPoolExecutor(jobs, mp_context=ctx, initializer=_worker_start,
                               initargs=(stop, ticket()))
    # a window of trials in flight, topped up as they finish: waiting on every trial of a
    # large sweep at once would cost each wait a look at all of them (quadratic in trials)
    window = 2 * jobs
    queued = iter(specs)
    running: dict = {}

    def top_up() -> None:
        while len(running) < window and not stop.is_set():
            spec = next(queued, None)
            if spec is None:
                return
            try:
                running[pool.submit(_worker_trial, spec)] = spec
            except BrokenProcessPool:  # a worker died: the rest stay for the next run
                stop.set()
                return

    try:
        top_up()
        while running:
            finished, _ = wait(running, timeout=POLL_S, return_when=FIRST_COMPLETED)
            if should_stop() and not stop.is_set():
                stop.set()
            for future in finished:
                spec = running.pop(future)
                try:
                    yield future.result()
                except BrokenProcessPool:
                    yield TrialOutcome(spec.key, "interrupted", "a worker process died "
                                       "(killed, or out of memory)")
            top_up()
    finally:
        stop.set()  # running trials return at their next step
        pool.shutdown(wait=True, cancel_futures=True)


# --------------------------------------------------------------------------- Ray
def require_ray() -> None:
    """NavrlError (one line saying what to install) unless Ray can be imported."""
    try:
        import ray  # noqa: F401
    except ImportError:
        raise NavrlError(RAY_MISSING) from None


def _probe(address: str) -> None:
    """NavrlError unless HOST:PORT accepts a connection (Ray itself retries for minutes)."""
    host, _, port = address.rpartition(":")
    if not host or not port.isdigit() or "://" in address:
        return  # "auto", or a Ray client address: Ray says itself what is wrong
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=10).close()
    except OSError as e:
        raise NavrlError(f"--ray {address}: no Ray cluster answers there "
                         f"({e.strerror or type(e).__name__}); start one with `ray start "
                         "--head`, or use --ray local") from None


def _start_local_ray(ray, jobs: int | None, options: dict) -> None:
    """A Ray runtime on this machine, or HostError (one line, exit code 1) saying why it did
    not start and what runs the trials without it. Ray fails in many ways (timeouts of its
    own processes on a loaded machine, no space in /tmp, ports taken), with many types."""
    try:
        ray.init(num_cpus=jobs or os.cpu_count() or 1, include_dashboard=False, **options)
    except Exception as e:  # noqa: BLE001 - whatever Ray raises, the same way out
        with contextlib.suppress(Exception):
            ray.shutdown()  # what did start of it
        cause = one_line(" ".join(str(e).split()), 200) or "no reason given"
        raise HostError(f"--ray local: the Ray runtime did not start ({type(e).__name__}: "
                        f"{cause}); run the trials in local processes instead: drop --ray "
                        "(--jobs N sets how many)") from None


def _ray_trial(spec: TrialSpec) -> TrialOutcome:
    return run_trial(spec)


def _on_ray(specs: list[TrialSpec], address: str, jobs: int | None,
            should_stop) -> Iterator[TrialOutcome]:
    require_ray()
    import logging

    import ray

    import navrl

    started = not ray.is_initialized()
    if started:
        # the workers run this driver's navrl (shipped as a module), whatever the nodes have
        env = {"env_vars": dict(_BLAS),
               "py_modules": [str(Path(navrl.__file__).resolve().parent)]}
        options = {"runtime_env": env, "logging_level": logging.WARNING}
        try:
            if address == "local":
                _start_local_ray(ray, jobs, options)
            else:
                _probe(address)
                ray.init(address=address, **options)
        except ConnectionError as e:
            raise NavrlError(f"--ray {address}: cannot reach a Ray cluster ({e}); start one "
                             "with `ray start --head`, or use --ray local") from None
    remote = ray.remote(num_cpus=1, max_retries=0)(_ray_trial)
    # a window of tasks in flight, two per CPU of the cluster, topped up as they finish: each
    # wait looks at the window, not at every trial of the sweep
    window = 2 * max(1, int(ray.cluster_resources().get("CPU", 1)))
    queued = iter(specs)
    pending: dict = {}
    cancelled = False

    def top_up() -> None:
        while len(pending) < window and not cancelled:
            spec = next(queued, None)
            if spec is None:
                return
            pending[remote.remote(spec)] = spec

    try:
        top_up()
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=POLL_S)
            if should_stop() and not cancelled:
                for ref in pending:
                    ray.cancel(ref)  # not forced: run_trial's temporary folder is removed
                cancelled = True
            for ref in ready:
                spec = pending.pop(ref)
                try:
                    yield ray.get(ref)
                except ray.exceptions.RayError as e:
                    # cancelled, or the worker or its node was lost: not the trial's result
                    why = "" if cancelled else f"lost on Ray ({type(e).__name__})"
                    yield TrialOutcome(spec.key, "interrupted", why)
            top_up()
    finally:
        for ref in pending:
            ray.cancel(ref)
        if started:
            ray.shutdown()


__all__ = ["run_trials", "require_ray", "RAY_MISSING"]

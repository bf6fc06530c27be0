"""Evaluation's cases in slabs dealt to forked processes, handed on in case order.

Case i depends on (seed, i) alone (navrl.run.cases), in any process and beside any number
of other worlds, so cases lo..hi-1 run anywhere give the records they give in one process.
``SlabRun`` cuts the cases into slabs of consecutive cases, runs each slab in whichever
process is free (this one among them) and hands the slabs' records on in case order: the
records, the summary and the CSV are those of ``CaseRun`` in one process, byte for byte.

Unlike the sharded simulator no step waits for another process: a worker gets a slab and
sends back its records, one message each way per slab, so two processes pay for any policy
whose cases take more than the fork's few milliseconds. What is held does not grow with the
number of cases: at most 2 x processes slabs of at most SLAB cases are finished or running
ahead of the next one to hand on, and a worker holds one slab.
"""

from __future__ import annotations

import math
import multiprocessing
import time
from collections.abc import Callable
from multiprocessing.connection import wait

from navrl.engine.env import Episodes
from navrl.engine.shards import Worker, can_fork
from navrl.run.cases import CaseRun, EvalStopped, check_mission, concat_records
from navrl.world.schema import World

SLAB = CaseRun.HANDED  # cases at most per slab: one chunk handed on
MIN_SLAB = 50  # cases at least per slab: fewer run in one process (the fork is not worth it)


def slab_bounds(episodes: int, processes: int) -> list[tuple[int, int]]:
    """Cases [lo, hi) of each slab: consecutive, at least ``processes`` slabs where the
    cases allow MIN_SLAB each, at most SLAB cases each, sizes differing by at most one."""
    count = max(math.ceil(episodes / SLAB), min(processes, episodes // MIN_SLAB), 1)
    edges = [episodes * k // count for k in range(count + 1)]
    return list(zip(edges[:-1], edges[1:]))


class SlabRun:
    """``CaseRun(world, policy, episodes, seed, worlds, mission)``'s cases in ``processes``
    processes (this one and forked workers, each stepping at most ``worlds`` worlds); the
    same ``run``, ``env_steps`` and ``elapsed_s``."""

    def __init__(self, world: World, policy, episodes: int, seed: int = 0, worlds: int = 64,
                 mission: str | None = None, processes: int = 2):
        if processes < 1:
            raise ValueError(f"processes must be >= 1, got {processes}")
        if processes > 1 and not can_fork():
            raise ValueError("cases run in several processes need the fork start method "
                             "(Linux, macOS); use processes=1")
        self.t0 = time.perf_counter()
        self.world, self.policy, self.seed, self.mission = world, policy, int(seed), mission
        self.n, self.worlds = int(episodes), int(worlds)
        self.slabs = slab_bounds(self.n, processes)
        self.processes = min(processes, len(self.slabs))
        check_mission(world, mission)
        self.mission_names = [m.name for m in world.missions]  # as VecEnv names them
        self.env_steps = 0
        self.elapsed_s = 0.0

    def _slab(self, lo: int, hi: int, on_cases: Callable[[Episodes], None],
              progress: Callable[[int, int], None] | None = None,
              should_stop: Callable[[], bool] | None = None) -> int:
        """Cases lo..hi-1 run here; returns the world-steps they took."""
        run = CaseRun(self.world, self.policy, hi - lo, self.seed, min(self.worlds, hi - lo),
                      self.mission, first=lo)
        run.run(on_cases, progress, should_stop)
        return run.env_steps

    def _handlers(self) -> dict[str, Callable]:
        def slab(lo: int, hi: int) -> tuple[Episodes, int]:
            chunks: list[Episodes] = []
            steps = self._slab(lo, hi, chunks.append)
            return concat_records(chunks), steps
        return {"slab": slab}

    def run(self, on_cases: Callable[[Episodes], None],
            progress: Callable[[int, int], None] | None = None,
            should_stop: Callable[[], bool] | None = None) -> None:
        """``CaseRun.run``'s contract: ``on_cases`` with runs of consecutive cases in case
        order, ``progress(done, total)`` as cases finish here or slabs come back,
        ``should_stop()`` before every step of this process's slabs and while it waits."""
        slabs, ahead = self.slabs, 2 * self.processes
        finished: dict[int, Episodes] = {}  # slab index -> its records, not yet handed on
        busy: dict[Worker, int] = {}  # worker -> the slab it runs
        state = {"dealt": 0, "handed": 0, "done": 0}

        def may_deal() -> bool:
            return state["dealt"] < len(slabs) and state["dealt"] - state["handed"] < ahead

        def deal(worker: Worker) -> None:
            j = state["dealt"]
            worker.send("slab", *slabs[j])
            busy[worker], state["dealt"] = j, j + 1

        def collect(worker: Worker) -> None:
            records, steps = worker.reply()
            j = busy.pop(worker)
            finished[j] = records
            self.env_steps += steps
            state["done"] += len(records)
            hand_on()
            if may_deal():
                deal(worker)

        def hand_on() -> None:
            while state["handed"] in finished:
                on_cases(finished.pop(state["handed"]))
                state["handed"] += 1

        def check_in() -> bool:  # between this process's steps: the workers' news
            for worker in [w for w in busy if w.conn.poll()]:
                collect(worker)
            return should_stop is not None and should_stop()

        ctx = multiprocessing.get_context("fork") if self.processes > 1 else None
        workers: list[Worker] = []
        try:
            for _ in range(self.processes - 1):
                workers.append(Worker(ctx, self._handlers(), 0.0, "an evaluation worker",
                                      "navrl-cases"))
            for worker in workers:
                if may_deal():
                    deal(worker)
            while state["handed"] < len(slabs):
                if may_deal():  # a slab of this process's own
                    j = state["dealt"]
                    state["dealt"] = j + 1
                    lo, hi = slabs[j]
                    chunks: list[Episodes] = []

                    def mine(done: int, total: int) -> None:  # with the workers' slabs back
                        if progress is not None:
                            progress(state["done"] + done, self.n)

                    steps = self._slab(lo, hi, chunks.append, mine, check_in)
                    self.env_steps += steps  # after the call: check_in adds the workers' too
                    finished[j] = concat_records(chunks)
                    state["done"] += hi - lo
                    hand_on()
                elif busy:
                    for conn in wait([w.conn for w in busy], timeout=0.1):
                        collect(next(w for w in busy if w.conn is conn))
                    if should_stop is not None and should_stop():
                        raise EvalStopped(f"stopped after {state['done']} of {self.n} cases")
                else:
                    raise RuntimeError("internal error: evaluation slabs neither dealt nor "
                                       "running")
                if progress is not None:
                    progress(state["done"], self.n)
        finally:
            for worker in workers:
                if worker in busy:  # abandoned mid-slab: nothing it sends is wanted
                    worker.proc.kill()
                worker.close()
        self.elapsed_s = time.perf_counter() - self.t0

"""A run of evaluation cases: cases lo..hi-1 of a world under a policy, batched across worlds,
handed on in case order as they finish (``CaseRun``).

Case i is episode i of the run seed's world stream, so it depends on (seed, i) alone: every
policy, every rerun and every number of worlds B sees the same obstacle layouts and motions,
and a run of cases lo..hi-1 gives the records those cases give among all of them.
"""

from __future__ import annotations

import difflib
import time
from collections.abc import Callable
from dataclasses import fields

import numpy as np

from navrl.engine.env import Episodes, VecEnv
from navrl.errors import WorldError
from navrl.world.schema import World


def check_mission(world: World, mission: str | None) -> None:
    """WorldError unless ``mission`` is None or one of the world's missions."""
    names = [m.name for m in world.missions]
    if mission is None or mission in names:
        return
    close = difflib.get_close_matches(mission, names, n=1)
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    raise WorldError(world.source, "missions", f"no mission '{mission}'{hint}; this world has "
                                               f"{', '.join(names)}")


def concat_records(chunks: list[Episodes]) -> Episodes:
    """One Episodes from many, sorted by episode index."""
    order = np.argsort(np.concatenate([c.episode for c in chunks]), kind="stable")

    def cat(name: str) -> np.ndarray:
        return np.concatenate([getattr(c, name) for c in chunks])[order]

    terms = {t: np.concatenate([c.terms[t] for c in chunks])[order] for t in chunks[0].terms}
    return Episodes(**{f.name: terms if f.name == "terms" else cat(f.name)
                       for f in fields(Episodes)})


def take_records(records: Episodes, part: slice) -> Episodes:
    """A copy of ``records[part]`` (a view would keep all of ``records`` alive)."""
    return Episodes(**{f.name: {t: v[part].copy() for t, v in records.terms.items()}
                       if f.name == "terms" else getattr(records, f.name)[part].copy()
                       for f in fields(Episodes)})


class EvalStopped(Exception):
    """``evaluate``'s ``should_stop`` said yes: the evaluation was abandoned, nothing kept."""


class CaseRun:
    """Cases ``first``..``first + episodes - 1`` of ``world`` under ``policy``, ``worlds`` at a
    time, handed on in case order as they finish.

    ``mission`` None follows the world's ``train.schedule`` (case i runs the mission training
    episode i + 1 would). What is held while running does not grow with ``episodes``: the
    cases finished ahead of an earlier one still running (at most what B worlds finish while
    one case runs to its step cap) and up to HANDED cases waiting to be handed on.
    """

    HANDED = 1024  # cases handed on at a time (the last chunk may be shorter)

    def __init__(self, world: World, policy, episodes: int, seed: int = 0, worlds: int = 64,
                 mission: str | None = None, first: int = 0):
        check_mission(world, mission)
        self.t0 = time.perf_counter()
        self.policy, self.n, self.seed = policy, int(episodes), int(seed)
        self.first = int(first)  # cases first..first+episodes-1
        self.env = VecEnv(world, max(1, min(int(worlds), self.n)), seed, mission=mission,
                          episode_limit=self.first + self.n)
        self.mission_names = list(self.env.mission_names)
        self.env_steps = 0  # world-steps computed (active or not)
        self.elapsed_s = 0.0

    def run(self, on_cases: Callable[[Episodes], None],
            progress: Callable[[int, int], None] | None = None,
            should_stop: Callable[[], bool] | None = None) -> None:
        """Step until every case has ended, calling ``on_cases(records)`` with each run of
        consecutive cases; ``progress(done, total)`` whenever cases finish; ``should_stop()``
        before every step, raising EvalStopped once it says yes. RuntimeError if the cases
        do not end exactly once each (a bug, not user input)."""
        env, n = self.env, self.n
        env.reset(self.first + np.arange(env.num_worlds))
        ahead: Episodes | None = None  # finished, waiting for an earlier case
        ready: list[Episodes] = []
        done = handed = waiting = 0  # cases finished; handed on; in ``ready``
        while env.active.any():
            if should_stop is not None and should_stop():
                raise EvalStopped(f"stopped after {done} of {n} cases")
            result = env.step(self.policy(env))
            self.env_steps += env.num_worlds
            if result.episodes is None or not len(result.episodes):
                continue
            done += len(result.episodes)
            ahead = concat_records([result.episodes] if ahead is None else [ahead, result.episodes])
            expected = self.first + handed + waiting + np.arange(len(ahead))
            gaps = np.flatnonzero(ahead.episode != expected)
            k = int(gaps[0]) if gaps.size else len(ahead)
            if k:
                ready.append(take_records(ahead, slice(0, k)))
                ahead = take_records(ahead, slice(k, None)) if k < len(ahead) else None
                waiting += k
            if waiting >= self.HANDED or (waiting and handed + waiting == n):
                on_cases(concat_records(ready) if len(ready) > 1 else ready[0])
                ready, handed, waiting = [], handed + waiting, 0
            if progress is not None:
                progress(done, n)
            # a world out of cases still costs a full step: once a quarter are idle, the rest
            # move to a smaller env (bit for bit, through the checkpoint state)
            idle = ~env.active
            if idle.sum() * 4 >= env.num_worlds and not idle.all():
                env = env.subset(np.flatnonzero(env.active))
        self.elapsed_s = time.perf_counter() - self.t0
        if handed != n or ahead is not None or ready:
            raise RuntimeError(f"internal error: evaluation handed on {handed} of {n} cases in "
                               "order (each case must end exactly once)")

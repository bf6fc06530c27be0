"""One batch of worlds stepped in several processes, with the bits of one ``VecEnv``.

``ShardedVecEnv(world, B, seed, processes=P)`` splits the B worlds into P shards of
consecutive rows: shard 0 is stepped in this process while the others are stepped at the same
time in forked worker processes, which read their actions from and write their results to
shared memory. It has the part of ``VecEnv``'s interface a training loop uses (``reset``,
``step``, ``state_dict`` / ``load_state_dict`` and the per-world arrays ``zone``,
``target_bearing``, ``active``), and ``close`` ends the workers.

Why the bits are those of one process: world b's episode e depends only on (run seed, e)
(``navrl.kernels.rng``), and a batched step treats every world on its own, so a shard steps
its rows exactly as the whole batch would (``VecEnv.subset``). The one thing the worlds share
is the numbering of new episodes: autoreset hands out ``next_episode`` in row order. So the
shards step without autoreset and this process numbers the worlds that ended, in row order
over all shards, and has each shard restart its own.

New episodes' first states are drawn ahead as autoreset draws them, into a ring in shared
memory (``FirstStates``) that every process fills a part of, so drawing is split as well.

What it costs: a step waits for the slowest shard, new episodes are numbered between the
step and the restart (a second exchange with a worker whose worlds ended), and the part of a
step that does not shrink with the worlds is paid by every shard: two processes pay from
about 2,048 worlds (docs/speed.md, "Training").
"""

from __future__ import annotations

import functools
import mmap
import multiprocessing
import os
import signal
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from navrl.engine.env import Episodes, StepResult, VecEnv, check_actions
from navrl.engine.reward import TERMS
from navrl.lifeline import Ticket, hold, ticket
from navrl.world.schema import World


def can_fork() -> bool:
    """Whether this platform starts processes by fork (the workers need it)."""
    return "fork" in multiprocessing.get_all_start_methods()


def shard_bounds(num_worlds: int, processes: int) -> list[tuple[int, int]]:
    """Rows [lo, hi) of each shard: consecutive, sizes differing by at most one."""
    edges = [num_worlds * k // processes for k in range(processes + 1)]
    return list(zip(edges[:-1], edges[1:]))


def shared_arrays(spec: dict[str, tuple[tuple[int, ...], type]]) -> dict[str, np.ndarray]:
    """Zeroed arrays of these shapes and dtypes in one anonymous shared mapping (MAP_SHARED |
    MAP_ANONYMOUS), which a forked child shares with its parent."""
    sizes = [int(np.prod(shape)) * np.dtype(dt).itemsize for shape, dt in spec.values()]
    block = mmap.mmap(-1, max(1, sum(sizes)))
    views, at = {}, 0
    for (name, (shape, dt)), size in zip(spec.items(), sizes):
        views[name] = np.frombuffer(block, dt, int(np.prod(shape)), at).reshape(shape)
        at += size
    return views


class FirstStates:
    """Episodes' first states (``VecEnv.first_states``) in shared memory, a ring of C
    episodes indexed by episode % C: drawn by every process a part, read by the shard that
    starts them."""

    def __init__(self, probe: dict[str, np.ndarray], capacity: int):
        self.capacity = capacity
        self.arrays = shared_arrays({k: ((capacity,) + v.shape[1:], v.dtype)
                                     for k, v in probe.items()})

    def write(self, episodes: np.ndarray, first: dict[str, np.ndarray]) -> None:
        at = episodes % self.capacity
        for k, v in self.arrays.items():
            v[at] = first[k]

    def read(self, episodes: np.ndarray) -> dict[str, np.ndarray]:
        at = episodes % self.capacity
        return {k: v[at] for k, v in self.arrays.items()}


@dataclass
class _Exchange:
    """A worker's shared arrays (R rows, D observation width), views of one anonymous
    shared mapping made before the fork: the worker writes, this process reads."""

    actions: np.ndarray  # (R,) int64, written by this process
    final_obs: np.ndarray  # (R, D) the state reached, before any restart
    obs: np.ndarray  # (R, D) after restarts
    reward: np.ndarray  # (R,)
    terms: np.ndarray  # (T, R)
    terminated: np.ndarray  # (R,) bool
    truncated: np.ndarray  # (R,) bool
    state_class: np.ndarray  # (R,) int64
    final_zone: np.ndarray  # (R,) int64
    zone: np.ndarray  # (R,) int64, after restarts
    active: np.ndarray  # (R,) bool, after restarts
    target_bearing: np.ndarray  # (R,), after restarts

    @classmethod
    def allocate(cls, rows: int, width: int) -> _Exchange:
        return cls(**shared_arrays({
            "actions": ((rows,), np.int64), "final_obs": ((rows, width), np.float64),
            "obs": ((rows, width), np.float64), "reward": ((rows,), np.float64),
            "terms": ((len(TERMS), rows), np.float64), "terminated": ((rows,), np.bool_),
            "truncated": ((rows,), np.bool_), "state_class": ((rows,), np.int64),
            "final_zone": ((rows,), np.int64), "zone": ((rows,), np.int64),
            "active": ((rows,), np.bool_), "target_bearing": ((rows,), np.float64)}))

    def write_step(self, res: StepResult) -> None:
        self.final_obs[...] = res.final_obs
        self.reward[...] = res.reward
        for i, name in enumerate(TERMS):
            self.terms[i] = res.terms[name]
        self.terminated[...] = res.terminated
        self.truncated[...] = res.truncated
        self.state_class[...] = res.state_class
        self.final_zone[...] = res.final_zone

    def write_state(self, env: VecEnv) -> None:
        """What the next step acts on: the observations after restarts and their zones."""
        self.obs[...] = env.obs
        self.zone[...] = env.zone
        self.active[...] = env.active
        self.target_bearing[...] = env.target_bearing


SPIN_S = 0.02  # how long a wait polls before it sleeps (see _wait)


def usable_cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _wait(conn, spin_s: float) -> None:
    """Wait until ``conn`` has a message, polling for up to ``spin_s`` first. A process that
    sleeps on a pipe is woken by the writer through the kernel, which on a virtual machine
    can take a tenth of a millisecond or more; a step of a few milliseconds cannot afford two
    such waits, so the waits of a step poll (when every process has a core of its own: else
    a poller takes the time of the process it waits for). Longer waits (a worker while the
    run updates its network) fall back to sleeping."""
    end = time.perf_counter() + spin_s
    while not conn.poll():
        if time.perf_counter() > end:
            conn.poll(None)
            return


def serve(conn, handlers: dict[str, Callable], spin_s: float, lifeline: Ticket) -> None:
    """A forked worker's loop: one request ``(name, *args)``, one reply (``("ok",
    handlers[name](*args))`` or ``("error", text)``), until "close" or the end of the pipe;
    it dies with the run (navrl.lifeline), even one killed outright."""
    hold(lifeline)
    for sig in (signal.SIGINT, signal.SIGTERM):  # Ctrl-C reaches the whole process group;
        signal.signal(sig, signal.SIG_IGN)  # the run alone decides what it means
    while True:
        try:
            _wait(conn, spin_s)
            request, *args = conn.recv()
        except EOFError:  # the run is gone
            return
        if request == "close":
            return
        try:
            conn.send(("ok", handlers[request](*args)))
        except BaseException:  # noqa: BLE001 - the run raises it; the worker stays up
            conn.send(("error", traceback.format_exc()))


def _shard_handlers(env: VecEnv, box: _Exchange, table: FirstStates) -> dict[str, Callable]:
    """A shard worker's requests, each on its env, exchange box and first-state table."""
    handlers = {"step": _step, "draw": _draw, "restart": _restart, "reset": _reset,
                "load": _load, "state": lambda env, box, table: env.state_dict()}
    return {name: functools.partial(fn, env, box, table) for name, fn in handlers.items()}


def _step(env: VecEnv, box: _Exchange, table: FirstStates) -> Episodes | None:
    res = env.step(box.actions)
    box.write_step(res)
    if res.episodes is None:  # nothing to restart: the state reached is the next one
        box.write_state(env)
    return res.episodes


def _draw(env: VecEnv, box: _Exchange, table: FirstStates, lo: int, hi: int) -> None:
    episodes = np.arange(lo, hi)
    table.write(episodes, env.first_states(episodes))


def restart(env: VecEnv, table: FirstStates, rows: np.ndarray, episodes: np.ndarray,
            stopped: np.ndarray) -> None:
    """Restart a shard's worlds ``rows`` on ``episodes`` (drawn into ``table``); worlds
    ``stopped`` ended past the episode budget and stay done (as VecEnv's autoreset leaves
    them)."""
    env.active[stopped] = False
    if rows.size:
        env.restart_rows(rows, episodes, table.read(episodes))


def _restart(env: VecEnv, box: _Exchange, table: FirstStates, rows, episodes, stopped) -> None:
    restart(env, table, rows, episodes, stopped)
    box.write_state(env)


def _reset(env: VecEnv, box: _Exchange, table: FirstStates, episodes) -> None:
    env.reset(episodes)
    box.write_state(env)


def _load(env: VecEnv, box: _Exchange, table: FirstStates, state) -> None:
    env.load_state_dict(state)
    box.write_state(env)


class WorkerError(RuntimeError):
    """A worker raised (its traceback is the message) or ended."""


class Worker:
    """A forked process serving ``handlers`` (``serve``); ``what`` names it in errors."""

    def __init__(self, ctx, handlers: dict[str, Callable], spin_s: float,
                 what: str = "a simulator worker", name: str = "navrl-shard"):
        self.spin_s, self.what = spin_s, what
        self.conn, theirs = ctx.Pipe()
        self.proc = ctx.Process(target=serve, args=(theirs, handlers, spin_s, ticket()),
                                daemon=True, name=name)
        self.proc.start()
        theirs.close()

    def send(self, *request) -> None:
        try:
            self.conn.send(request)
        except OSError:  # BrokenPipeError among them
            raise self._ended() from None

    def reply(self):
        try:
            _wait(self.conn, self.spin_s)
            status, value = self.conn.recv()
        except (EOFError, OSError):
            raise self._ended() from None
        if status == "error":
            raise WorkerError(f"{self.what} failed:\n{value}")
        return value

    def _ended(self) -> WorkerError:
        self.proc.join(timeout=1)
        return WorkerError(f"{self.what} ended (exit code {self.proc.exitcode})")

    def call(self, *request):
        self.send(*request)
        return self.reply()

    def close(self) -> None:
        try:
            self.conn.send(("close",))
        except (BrokenPipeError, OSError):
            pass
        self.proc.join(timeout=5)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join()
        self.conn.close()


class ShardedVecEnv:
    """``VecEnv(world, num_worlds, seed, episode_limit=...)`` with autoreset, stepped in
    ``processes`` processes (this one and processes - 1 workers); see the module's docstring."""

    def __init__(self, world: World, num_worlds: int, seed: int = 0, processes: int = 2,
                 episode_limit: int | None = None):
        if not can_fork():
            raise ValueError("worlds stepped in several processes need the fork start method "
                             "(Linux, macOS); use processes=1")
        if not 1 <= processes <= num_worlds:
            raise ValueError(f"processes must be in 1..{num_worlds} (one world at least per "
                             f"process), got {processes}")
        self.world, self.num_worlds, self.seed = world, num_worlds, seed
        self.episode_limit = episode_limit
        self.bounds = shard_bounds(num_worlds, processes)
        shards = [VecEnv(world, hi - lo, seed, episode_limit=episode_limit, autoreset=False,
                         engine="batched") for lo, hi in self.bounds]
        self.local = shards[0]
        self.obs_size = self.local.obs_size
        self.mission_names = self.local.mission_names
        # new episodes are drawn ahead as VecEnv's autoreset draws them, PREFETCH or more at
        # a time; the ring holds those being started (at most B a step) and those ahead
        self.table = FirstStates(self.local.first_states(np.zeros(1, np.int64)),
                                 num_worlds + 2 * VecEnv.PREFETCH)
        self.drawn_until = 0  # first states of episodes below this are in the table
        spin_s = SPIN_S if processes <= usable_cores() else 0.0
        ctx = multiprocessing.get_context("fork")
        self.workers: list[Worker] = []
        self.boxes: list[_Exchange] = []  # each worker's shared memory
        try:
            for env, (lo, hi) in zip(shards[1:], self.bounds[1:]):
                box = _Exchange.allocate(hi - lo, self.obs_size)
                self.workers.append(Worker(ctx, _shard_handlers(env, box, self.table), spin_s))
                self.boxes.append(box)
        except BaseException:
            self.close()
            raise
        self.next_episode = 0
        self.obs = np.zeros((num_worlds, self.obs_size))
        self.zone = np.zeros(num_worlds, np.int64)
        self.active = np.ones(num_worlds, bool)
        self.target_bearing = np.zeros(num_worlds)

    # ------------------------------------------------------------------ state
    def _join(self, mine: np.ndarray, name: str) -> np.ndarray:
        """Shard 0's array ``mine`` followed by every worker's array ``name``, along B (the
        last axis of the terms (T, B), the first of every other array)."""
        axis = 1 if name == "terms" else 0
        return np.concatenate([mine] + [getattr(box, name) for box in self.boxes], axis)

    def _gather(self) -> None:
        """This process's copy of what the next step acts on, from every shard."""
        for name in ("obs", "zone", "active", "target_bearing"):
            setattr(self, name, self._join(getattr(self.local, name), name))

    def reset(self, episodes: np.ndarray | None = None) -> np.ndarray:
        """Start world b on ``episodes[b]`` (default b); returns obs (B, D)."""
        if episodes is None:
            episodes = np.arange(self.num_worlds)
        episodes = np.asarray(episodes, np.int64)
        self.next_episode = self.drawn_until = int(episodes.max()) + 1
        for w, (lo, hi) in zip(self.workers, self.bounds[1:]):
            w.send("reset", episodes[lo:hi])
        lo, hi = self.bounds[0]
        self.local.reset(episodes[lo:hi])
        for w in self.workers:
            w.reply()
        self._gather()
        return self.obs

    def state_dict(self) -> dict[str, np.ndarray]:
        """``VecEnv.state_dict`` of the whole batch: the shards' arrays joined along B."""
        for w in self.workers:
            w.send("state")
        parts = [self.local.state_dict()] + [w.reply() for w in self.workers]
        d = {k: np.concatenate([p[k] for p in parts]) for k in parts[0] if k != "next_episode"}
        d["next_episode"] = np.array(self.next_episode, np.int64)
        return d

    def load_state_dict(self, d: dict[str, np.ndarray]) -> None:
        for w, (lo, hi) in zip(self.workers, self.bounds[1:]):
            w.send("load", {k: (v if k == "next_episode" else v[lo:hi]) for k, v in d.items()})
        lo, hi = self.bounds[0]
        self.local.load_state_dict({k: (v if k == "next_episode" else v[lo:hi])
                                    for k, v in d.items()})
        for w in self.workers:
            w.reply()
        self.next_episode = self.drawn_until = int(d["next_episode"])
        self._gather()

    # ------------------------------------------------------------------ step
    def step(self, actions: np.ndarray) -> StepResult:
        """``VecEnv.step`` of the whole batch, the same arrays bit for bit."""
        actions = check_actions(actions, self.num_worlds)
        for w, box, (lo, hi) in zip(self.workers, self.boxes, self.bounds[1:]):
            box.actions[...] = actions[lo:hi]
            w.send("step")
        lo, hi = self.bounds[0]
        mine = self.local.step(actions[lo:hi])
        ended = [mine.episodes] + [w.reply() for w in self.workers]
        terms = self._join(np.array([mine.terms[name] for name in TERMS]), "terms")
        result = StepResult(
            obs=None, final_obs=self._join(mine.final_obs, "final_obs"),
            reward=self._join(mine.reward, "reward"), terms=dict(zip(TERMS, terms)),
            terminated=self._join(mine.terminated, "terminated"),
            truncated=self._join(mine.truncated, "truncated"),
            state_class=self._join(mine.state_class, "state_class"), zone=None,
            final_zone=self._join(mine.final_zone, "final_zone"))
        if any(e is not None for e in ended):
            result.episodes = self._restart(ended)
        self._gather()
        result.obs, result.zone = self.obs, self.zone
        if result.episodes is None:  # as VecEnv: one array when nothing was restarted
            result.final_obs, result.final_zone = result.obs, result.zone
        return result

    def _restart(self, ended: list[Episodes | None]) -> Episodes:
        """Number the episodes that ended (row order over all shards, as VecEnv's autoreset)
        and restart each shard's; returns their records joined as VecEnv would return them."""
        counts = [0 if e is None else len(e) for e in ended]
        first = self.next_episode + np.concatenate([[0], np.cumsum(counts)[:-1]])
        self.next_episode += sum(counts)
        limit = self.episode_limit
        calls = []
        for k, e in enumerate(ended):
            if e is None:
                continue
            episodes = first[k] + np.arange(len(e))
            keep = episodes < limit if limit is not None else np.ones(len(e), bool)
            calls.append((k, e.rows[keep], episodes[keep], e.rows[~keep]))
        needed = min(self.next_episode, limit) if limit is not None else self.next_episode
        if needed > self.drawn_until:
            self._draw(needed)
        for k, rows, episodes, stopped in calls:
            if k:
                self.workers[k - 1].send("restart", rows, episodes, stopped)
        for k, rows, episodes, stopped in calls:
            if not k:
                restart(self.local, self.table, rows, episodes, stopped)
        for k, *_ in calls:
            if k:
                self.workers[k - 1].reply()
        return _joined(ended, [lo for lo, _ in self.bounds])

    def _draw(self, needed: int) -> None:
        """Draw first states up to episode ``needed`` and PREFETCH or so beyond (not past
        the episode budget), a part in every process."""
        lo = self.drawn_until
        hi = max(needed, lo + VecEnv.PREFETCH)
        if self.episode_limit is not None:
            hi = min(hi, self.episode_limit)
        parts = [(lo + a, lo + b) for a, b in shard_bounds(hi - lo, len(self.bounds))]
        for w, (a, b) in zip(self.workers, parts[1:]):
            w.send("draw", a, b)
        _draw(self.local, None, self.table, *parts[0])
        for w in self.workers:
            w.reply()
        self.drawn_until = hi

    def close(self) -> None:
        """End the workers (idempotent)."""
        for w in self.workers:
            w.close()
        self.workers = []

    def __enter__(self) -> ShardedVecEnv:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _joined(parts: list[Episodes | None], offsets: list[int]) -> Episodes:
    """Episodes records of the shards (None where none ended) as one, rows made global."""
    got = [(p, off) for p, off in zip(parts, offsets) if p is not None]
    fields = {}
    for name in Episodes.__dataclass_fields__:
        if name == "terms":
            fields[name] = {t: np.concatenate([p.terms[t] for p, _ in got]) for t in TERMS}
        elif name == "rows":
            fields[name] = np.concatenate([p.rows + off for p, off in got])
        else:
            fields[name] = np.concatenate([getattr(p, name) for p, _ in got])
    return Episodes(**fields)


def make_env(world: World, num_worlds: int, seed: int, episode_limit: int | None,
             processes: int = 1) -> VecEnv | ShardedVecEnv:
    """The autoresetting batch of a training run: one VecEnv, or its worlds stepped in
    ``processes`` processes (the same bits)."""
    if processes == 1:
        return VecEnv(world, num_worlds, seed, episode_limit=episode_limit)
    return ShardedVecEnv(world, num_worlds, seed, processes, episode_limit)

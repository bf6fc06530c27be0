"""The navigator's world mix: its groups of worlds, stepped in this process or dealt out to
forked workers, with the same bits.

A group (``Group``) is ``navigator.slot_worlds`` worlds of one world with the navigator's
sensor, shield and teacher. What a training step needs of a group is what it sees (``View``:
the observations, the shield's masks, which worlds are in the Safe State, the teacher's
actions) and, once the actions are chosen, what the step brought (``Outcome``: the rewards,
the ends, the tallies). Both are functions of the group's own state alone, so a group gives
the same arrays in any process. ``Mix`` therefore steps group i in process i mod P (this one
for P = 1): the trainer's draws stay in this process, which adds the outcomes up in group
order, so a run of P processes writes the bytes of a run of one. Workers are forked before
the trainer allocates its replay grid, so they share none of it.

What it costs: a message each way per batched step per worker (the actions; the outcomes and
the next views, about 0.1 MB for 192 worlds), and the step waits for the slowest process.
"""

from __future__ import annotations

import multiprocessing
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from navrl.agent.navigator.observation import NavSensor
from navrl.agent.navigator.shield import Shield
from navrl.agent.policies import PotentialFieldPolicy
from navrl.engine.env import VecEnv
from navrl.engine.shards import Worker, can_fork
from navrl.kernels.folds import min_last
from navrl.spaces import FS, SS, WS
from navrl.world import worldgen
from navrl.world.schema import Navigator, World

GROUP_KINDS = ("own", "room", "generated")
#: The navigator's reward, term by term (``reward_terms``); progress.csv sums each over its
#: rows' steps and worlds, as episodes.csv sums Table 1's terms over an episode.
REWARD_TERMS = ("waypoint", "collision", "progress", "step", "discomfort")
REBALANCE_EVERY = 50  # batched steps between looks at the processes' loads
REBALANCE_GAIN = 0.1  # a group moves only where that shortens the busier process by this much


class Group:
    """One group of worlds of the mix: its env, sensor, shield and teacher. ``world_seed``
    made its world (None for the world being trained on), ``seed`` seeds its env."""

    def __init__(self, kind: str, world: World, b: int, seed: int,
                 mission: str | None = None, world_seed: int | None = None):
        self.kind, self.world = kind, world
        self.seed, self.mission, self.world_seed = seed, mission, world_seed
        self.env = VecEnv(world, b, seed, mission=mission, engine="batched")
        self.env.reset()
        self.sensor = NavSensor(world, world.navigator)
        self.shield = Shield(world, self.sensor.angles, world.navigator)
        self.teacher = PotentialFieldPolicy.for_world(world)
        self.obs = self.sensor.observe(self.env)  # of the state the worlds are in

    def describe(self) -> list:
        """What rebuilds this group's world and env (a checkpoint's ``groups``)."""
        return [self.kind, self.world_seed, self.seed, self.mission]

    def state_dict(self) -> dict[str, np.ndarray]:
        d = {f"env.{k}": v for k, v in self.env.state_dict().items()}
        d.update({f"sensor.{k}": v for k, v in self.sensor.state_dict().items()})
        d["obs"] = self.obs
        return d

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        self.env.load_state_dict({k[4:]: v for k, v in state.items() if k.startswith("env.")})
        self.sensor.load_state_dict({k[7:]: v for k, v in state.items()
                                     if k.startswith("sensor.")})
        self.obs = np.array(state["obs"])

    def teacher_actions(self) -> np.ndarray:
        """The potential field's actions in the current state (the sensor's, when it has
        them as a feature)."""
        if self.sensor.pf_action is not None:
            return self.sensor.pf_action
        return self.teacher(self.env)


def mix_world(world: World, kind: str, seed: int) -> World:
    """The world of a "room" or "generated" group of generator seed ``seed``, for a run on
    ``world``: the robot, sensors and navigator settings are the run's."""
    nav = world.navigator
    if kind == "generated":
        w = worldgen.generate(seed, nav.legs, nav.doorways)
    else:
        w = worldgen.room_of(world, seed, nav.legs)
    # the robot the network learns to be is the run's, in every world
    robot = replace(w.robot, radius=world.robot.radius, wheel_base=world.robot.wheel_base,
                    step_length=world.robot.step_length,
                    goal_turn_max_deg=world.robot.goal_turn_max_deg)
    return replace(w, sensors=world.sensors, thresholds=world.thresholds, navigator=nav,
                   robot=robot)


def reward_terms(nav: Navigator, g: Group, res, dist_before: np.ndarray
                 ) -> dict[str, np.ndarray]:
    """The navigator's reward as named terms (REWARD_TERMS), each (B,) or a scalar for every
    world: the waypoint reached, the collision, the progress along the way to go (none on a
    collision), the step cost, and the discomfort by the nearest sensed range of the state
    reached (front sectors and, where the episode goes on, the rear rays too; none on a
    collision)."""
    th = g.world.thresholds
    scan = g.env.last_scan
    win, col = res.state_class == WS, res.state_class == FS
    if g.sensor.guide is None:
        progress = np.where(win, dist_before, dist_before - scan.target_distance)
    else:  # the way to go along the guide's path; an episode's last step ends its way
        ended = res.terminated | res.truncated
        progress = np.where(win, dist_before,
                            np.where(ended, 0.0, dist_before - g.sensor.to_go))
    nearest = min_last(scan.sector_range)
    going = ~(res.terminated | res.truncated)
    nearest = np.where(going, np.minimum(nearest, g.sensor.rays.min(1)), nearest)
    discomfort = np.clip((nav.discomfort_range - nearest)
                         / (nav.discomfort_range - th.d_col), 0.0, 1.0)
    return {"waypoint": nav.reward_waypoint * win, "collision": nav.reward_collision * col,
            "progress": nav.reward_progress * progress * ~col, "step": -nav.reward_step,
            "discomfort": -(nav.reward_discomfort * discomfort * ~col)}


def reward_sum(terms: dict[str, np.ndarray]) -> np.ndarray:
    """The terms' sum, in REWARD_TERMS' order (a - b is a + (-b) to the bit)."""
    total = terms[REWARD_TERMS[0]]
    for name in REWARD_TERMS[1:]:
        total = total + terms[name]
    return total


@dataclass
class View:
    """What a group's worlds show the trainer before it acts: observations (B, D), the
    shield's masks (B, 7), the worlds in the Safe State (B,), and the teacher's actions (B,)
    (None when it was not asked for)."""

    obs: np.ndarray
    mask: np.ndarray
    ss: np.ndarray
    teacher: np.ndarray | None


@dataclass
class Outcome:
    """What one step brought a group's worlds: the reward (B,), ``done`` (ended, no
    bootstrap) and ``cut`` (stopped, no bootstrap) (B,), the waypoints reached, the outcome
    codes of the tours that ended (None: none), and each reward term's sum over the worlds
    in REWARD_TERMS' order."""

    reward: np.ndarray
    done: np.ndarray
    cut: np.ndarray
    waypoints: int
    outcomes: np.ndarray | None
    term_sums: list[tuple[str, float]]


def view(g: Group, teach: bool) -> View:
    return View(g.obs, g.shield.mask_for(g.sensor), g.env.zone == SS,
                g.teacher_actions() if teach else None)


def advance(g: Group, actions: np.ndarray, nav: Navigator) -> Outcome:
    """Step group ``g``'s worlds on the network's ``actions`` (0..6) and observe them."""
    dist_before = g.sensor.to_go.copy()
    g.sensor.record(actions)
    res = g.env.step(g.sensor.executed(actions))
    g.obs = g.sensor.observe(g.env)  # the state reached (a new episode's, where reset)
    terms = reward_terms(nav, g, res, dist_before)
    b = g.env.num_worlds
    sums = [(name, float(np.sum(term)) * (1 if np.ndim(term) else b))
            for name, term in terms.items()]
    return Outcome(reward_sum(terms), res.terminated, res.truncated & ~res.terminated,
                   int((res.state_class == WS).sum()),
                   None if res.episodes is None else res.episodes.outcome, sums)


class Mix:
    """The groups of a run, in order, each held by one of ``processes`` processes (this one
    is process 0; the others are forked workers). ``make_group(spec)`` builds the group a
    checkpoint's ``[kind, world seed, env seed, mission]`` describes, in whichever process
    is to hold it.

    Groups are dealt out in turn. So that no process waits long for another, a group made
    anew for a world swap goes to the process whose other groups took the least time over
    their last steps, and every REBALANCE_EVERY steps a group moves (its state handed over,
    as a checkpoint hands it) from the busiest process to the idlest where that evens them
    out: a background validation slows the worker that shares its core. Where a group is
    stepped changes none of its bits."""

    def __init__(self, groups: list[Group], make_group: Callable[[list], Group],
                 nav: Navigator, processes: int = 1):
        if not 1 <= processes <= len(groups):
            raise ValueError(f"processes must be in 1..{len(groups)} (one group at least per "
                             f"process), got {processes}")
        if processes > 1 and not can_fork():
            raise ValueError("groups stepped in several processes need the fork start method "
                             "(Linux, macOS); use processes=1")
        n = len(groups)
        self.groups: list[Group | None] = list(groups)  # None: a worker holds it
        self.make_group, self.nav = make_group, nav
        self.spec = [g.describe() for g in groups]
        self.sizes = [g.env.num_worlds for g in groups]
        self.missions = [len(g.world.missions) for g in groups]
        self.views: list[View | None] = [None] * n
        self.where = [i % processes for i in range(n)]  # the process holding each group
        self.cost: list[float | None] = [None] * n  # each group's recent step time [s]
        self.processes = processes
        self.steps = 0
        self.workers: list[Worker] = []
        ctx = multiprocessing.get_context("fork") if processes > 1 else None
        try:
            for _ in range(processes - 1):
                self.workers.append(Worker(ctx, self._handlers(), 0.0,
                                           "a navigator group worker", "navrl-groups"))
        except BaseException:
            self.close()
            raise
        for i, p in enumerate(self.where):
            if p:  # the worker's now; this process keeps what describes it
                self.groups[i] = None

    # ------------------------------------------------------------------ a worker's side
    def _handlers(self) -> dict[str, Callable]:
        """The requests a worker serves, on its own copy of the groups (a fork's)."""
        groups = self.groups

        def step(items: list[tuple[int, np.ndarray]], teach: bool) -> list:
            return [_timed_step(groups[i], a, self.nav, teach) for i, a in items]

        def rebuild(i: int, spec: list) -> int:
            groups[i] = self.make_group(spec)
            return len(groups[i].world.missions)

        def drop(i: int) -> None:
            groups[i] = None

        def adopt(i: int, spec: list, state: dict[str, np.ndarray]) -> None:
            groups[i] = self.make_group(spec)
            groups[i].load_state_dict(state)

        def load(items: list[tuple[int, dict[str, np.ndarray]]]) -> None:
            for i, state in items:
                groups[i].load_state_dict(state)

        return {"step": step, "rebuild": rebuild, "drop": drop, "adopt": adopt, "load": load,
                "views": lambda rows, teach: [view(groups[i], teach) for i in rows],
                "state": lambda rows: [groups[i].state_dict() for i in rows]}

    # ------------------------------------------------------------------ this process's side
    def __len__(self) -> int:
        return len(self.groups)

    @property
    def num_worlds(self) -> int:
        return sum(self.sizes)

    def kind(self, i: int) -> str:
        return self.spec[i][0]

    def held(self, p: int, rows=None) -> list[int]:
        """The groups (of ``rows``, default all) that process ``p`` holds, in order."""
        return [i for i in (range(len(self.groups)) if rows is None else rows)
                if self.where[i] == p]

    def look(self, teach: bool) -> list[View]:
        """Every group's view of its current state, in group order (views not yet known are
        made now, with the teacher's actions where ``teach``)."""
        missing = [i for i, v in enumerate(self.views) if v is None or
                   (teach and v.teacher is None)]
        for i in self.held(0, missing):
            self.views[i] = view(self.groups[i], teach)
        for p, w in enumerate(self.workers, 1):
            rows = self.held(p, missing)
            if rows:
                for i, v in zip(rows, w.call("views", rows, teach)):
                    self.views[i] = v
        return list(self.views)

    def step(self, actions: list[np.ndarray], teach: bool) -> list[Outcome]:
        """Step every group on its ``actions``, in every process at once; the outcomes in
        group order. The views of the states reached are made alongside (``look``), with the
        teacher's actions where ``teach``."""
        for p, w in enumerate(self.workers, 1):
            w.send("step", [(i, actions[i]) for i in self.held(p)], teach)
        out: list[Outcome | None] = [None] * len(self.groups)
        done = [(i, _timed_step(self.groups[i], actions[i], self.nav, teach))
                for i in self.held(0)]
        for p, w in enumerate(self.workers, 1):
            done += list(zip(self.held(p), w.reply()))
        for i, (o, v, seconds) in done:
            out[i], self.views[i] = o, v
            self.cost[i] = seconds if self.cost[i] is None else 0.9 * self.cost[i] + 0.1 * seconds
        self.steps += 1
        if self.workers and self.steps % REBALANCE_EVERY == 0:
            self._rebalance()
        return out

    def _loads(self, but: int | None = None) -> list[float]:
        """Each process's recent step time: its groups' (but group ``but``), a group not yet
        timed counted at the mean of the others."""
        known = [c for c in self.cost if c is not None]
        mean = sum(known) / len(known) if known else 1.0
        load = [0.0] * self.processes
        for j, p in enumerate(self.where):
            if j != but:
                load[p] += mean if self.cost[j] is None else self.cost[j]
        return load

    def _rebalance(self) -> None:
        """Move the busiest process's group whose move best evens it with the idlest one,
        where that lowers the busier of the two by more than REBALANCE_GAIN."""
        if any(c is None for c in self.cost):
            return
        load = self._loads()
        hi = max(range(self.processes), key=load.__getitem__)
        lo = min(range(self.processes), key=load.__getitem__)
        rows = self.held(hi)
        if hi == lo or len(rows) < 2:
            return
        gap = load[hi] - load[lo]
        i = min(rows, key=lambda j: abs(gap - 2 * self.cost[j]))
        if max(load[hi] - self.cost[i], load[lo] + self.cost[i]) < (1 - REBALANCE_GAIN) * load[hi]:
            self._move(i, lo)

    def _move(self, i: int, p: int) -> None:
        """Group i handed over to process p: its state taken from its holder, a group of its
        spec made there and given that state."""
        old = self.where[i]
        if old == 0:
            state, self.groups[i] = self.groups[i].state_dict(), None
        else:
            state = self.workers[old - 1].call("state", [i])[0]
            self.workers[old - 1].call("drop", i)
        if p == 0:
            self.groups[i] = self.make_group(self.spec[i])
            self.groups[i].load_state_dict(state)
        else:
            self.workers[p - 1].call("adopt", i, self.spec[i], state)
        self.where[i], self.cost[i] = p, None

    def _least_loaded(self, i: int) -> int:
        """The process whose groups other than i took the least time of late."""
        load = self._loads(but=i)
        return min(range(self.processes), key=load.__getitem__)

    def rebuild(self, i: int, spec: list, move: bool = False) -> None:
        """Group i made anew as ``spec`` describes: in the process that holds it, or with
        ``move`` in the least loaded one."""
        old = self.where[i]
        p = self._least_loaded(i) if move else old
        if p != old:
            if old == 0:
                self.groups[i] = None
            else:
                self.workers[old - 1].call("drop", i)
            self.where[i] = p
        if p == 0:
            self.groups[i] = self.make_group(spec)
            self.missions[i] = len(self.groups[i].world.missions)
        else:
            self.missions[i] = self.workers[p - 1].call("rebuild", i, spec)
        self.spec[i], self.views[i], self.cost[i] = list(spec), None, None

    def state_dicts(self) -> list[dict[str, np.ndarray]]:
        """Every group's state (``Group.state_dict``), in group order."""
        out: list[dict | None] = [None] * len(self.groups)
        for i in self.held(0):
            out[i] = self.groups[i].state_dict()
        for p, w in enumerate(self.workers, 1):
            rows = self.held(p)
            for i, state in zip(rows, w.call("state", rows)):
                out[i] = state
        return out

    def load_state_dicts(self, states: list[dict[str, np.ndarray]]) -> None:
        for i in self.held(0):
            self.groups[i].load_state_dict(states[i])
        for p, w in enumerate(self.workers, 1):
            w.call("load", [(i, states[i]) for i in self.held(p)])
        self.views = [None] * len(self.groups)

    def close(self) -> None:
        """End the workers (their groups go with them)."""
        for w in self.workers:
            w.close()
        self.workers = []


def _timed_step(g: Group, actions: np.ndarray, nav: Navigator, teach: bool
                ) -> tuple[Outcome, View, float]:
    """``advance`` then ``view``, and the seconds they took."""
    t0 = time.perf_counter()
    o = advance(g, actions, nav)
    v = view(g, teach)
    return o, v, time.perf_counter() - t0


__all__ = ["GROUP_KINDS", "REWARD_TERMS", "Group", "mix_world", "reward_terms", "reward_sum",
           "View", "Outcome", "view", "advance", "Mix"]

"""The navigator's training run (``--profile navigator``): many worlds -> NavSensor -> shield ->
one n-step double DQN, with a potential-field teacher early on and greedy validation for model
selection.

The worlds are groups of ``navigator.slot_worlds``: the world being trained on (its missions
in turn), random tours in its room, and generated worlds (``world/worldgen.py``); every
``navigator.swap_every`` batched steps one room or generated group gets a new world. Every
draw (worlds, obstacles, exploration, minibatches) comes from the run seed, and the budget is
``train.steps`` env steps, so a run is the same bytes every time.

Writes into the run folder (run/rundir.py): config.yaml, weights.npz (the last network),
best.npz (the best on the validation cases, train.validate_seed), validation.csv,
progress.csv (one row per ``PROGRESS_EVERY`` batched steps), summary.json and timing.json;
checkpoint.npz every ``train.checkpoint_every_steps`` env steps (a tenth of the budget by
default) and when Ctrl-C stops the run, from which ``--resume`` goes on to the same bytes as
a run never stopped. It holds the replay grid, so it is large (about 4 bytes per input per
stored step of every world), and it goes once the run has finished.

With ``processes`` > 1, the groups are stepped in that many processes at once
(run/navmix.py), with the same bytes.

With ``background``, each validation runs in a worker process (run/background.py) on a
snapshot of the network while training goes on, and its rows are taken in order: the same
validation.csv and best.npz as in line, the validations' time off the run's where a second
core is free (a run's last validation is waited for).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from navrl.agent.navigator.learner import GridReplay, NStepDQN
from navrl.agent.navigator.observation import GOAL_OUTPUT, N_NAV_ACTIONS, obs_size
from navrl.agent.navigator.policy import NavPolicy
from navrl.agent.qlearning import linear_schedule
from navrl.atomic import atomic_write_text
from navrl.errors import RunDirError, WeightsError
from navrl.run.checkpoint_checks import (COUNT, MARK, NUMBER, RNG_STATE, ROWS, Free,
                                         check_env_indices)
from navrl.run.navmix import GROUP_KINDS, REWARD_TERMS, Group, Mix, mix_world
from navrl.run.rundir import csv_lines
from navrl.run.runloop import Progress, RunLoop, TrainResult
from navrl.spaces import COLLISION, SUCCESS, TIMEOUT
from navrl.world.schema import World

PROGRESS_EVERY = 100  # batched steps per progress.csv row
PROGRESS_WRITES = 10  # rows between rewrites of progress.csv
PROGRESS_FIELDS = (["env_steps", "updates", "tours", "successes", "collisions", "timeouts",
                    "waypoints", "collisions_per_waypoint", "epsilon", "teacher", "loss"]
                   + [f"r_{t}" for t in REWARD_TERMS])
ENV_SEED = 1000  # training worlds' seeds start here: never an evaluation seed
ENV_SEED_STRIDE = 97  # between run seeds
GEN_SEED_STRIDE = 100_000  # generator seeds per run seed


def _is_group(g) -> bool:
    """A checkpoint's ``groups`` entry: [kind, world seed or None, env seed, mission or None]."""
    return (isinstance(g, list) and len(g) == 4 and g[0] in GROUP_KINDS
            and (g[1] is None or COUNT[0](g[1])) and COUNT[0](g[2])
            and (g[3] is None or isinstance(g[3], str)))


class NavTrainer(RunLoop):
    """One navigator run; ``run()`` executes it."""

    def __init__(self, world: World, out_dir: Path, *, resume: bool = False,
                 force: bool = False, callback: Callable[[Progress], None] | None = None,
                 should_stop: Callable[[], bool] = lambda: False, background: bool = False,
                 processes: int = 1):
        self.processes = processes  # the same bits for any number (run/navmix.py)
        super().__init__(world, out_dir, resume=resume, force=force, callback=callback,
                         should_stop=should_stop, background=background)

    def _refuse(self, world: World) -> None:
        if not world.train.steps:
            raise RunDirError("the navigator trains for train.steps env steps: set --steps N "
                              "(the navigator profile sets it)")
        nav = world.navigator
        groups = nav.slots_own + nav.slots_room + nav.slots_generated
        if self.processes > max(groups, 1):
            raise RunDirError(f"--sim-processes {self.processes} for a mix of {groups} groups "
                              "of worlds (navigator.slots_*): at most one process per group")

    def _start(self, world: World, resume: bool) -> None:
        if resume:
            world = self._resumed(world)
        self.world, self.nav, self.agent = world, world.navigator, world.agent
        self.seed = world.train.seed
        self.rng = np.random.default_rng(self.seed)
        self.budget = int(world.train.steps)
        self.gen_seed = self.seed * GEN_SEED_STRIDE
        self.env_seed = ENV_SEED + ENV_SEED_STRIDE * self.seed
        # the workers are forked here, before the replay grid is allocated: they share none
        self.mix = Mix(self._initial_groups(), self._make_group, self.nav, self.processes)
        self.n_worlds = self.mix.num_worlds
        self.d_in = obs_size(world, self.nav)
        self.replay = GridReplay(self.nav.replay_steps, self.n_worlds, self.d_in)
        self.learner = NStepDQN(self.d_in, self.agent.hidden, self.rng, self.agent.lr,
                                self.agent.activation, self.nav.tau,
                                huber=self.agent.loss == "huber",
                                grad_clip=self.agent.grad_clip)
        self.env_steps = self.batched_steps = 0
        self.swaps = 0
        self.recent: list[int] = []  # outcomes of the latest tours, for the display
        self.tally = dict.fromkeys(("tours", "successes", "collisions", "timeouts",
                                    "waypoints") + tuple(f"r_{t}" for t in REWARD_TERMS), 0)
        self.loss_sum, self.loss_n = 0.0, 0
        self.progress_rows: list[dict] = []
        t = world.train
        self.next_val = None
        if t.validate_every:
            first = max(self.nav.validate_from * self.budget, t.validate_every)
            self.next_val = int(-(-first // t.validate_every) * t.validate_every)
        self._open(world, resume, self.budget)

    def _close(self) -> None:
        mix = getattr(self, "mix", None)  # a start refused before the mix was made has none
        if mix is not None:
            mix.close()

    @property
    def validator(self):
        """Where validations run: in line, or the background worker."""
        return self.validations.worker

    @property
    def submitted(self) -> list:
        """Validations made and not yet taken."""
        return self.validations.submitted

    # ------------------------------------------------------------------ the world mix
    def _make_group(self, spec: list) -> Group:
        """The group ``[kind, world seed, env seed, mission]`` describes."""
        kind, world_seed, seed, mission = spec
        world = self.world if kind == "own" else mix_world(self.world, kind, world_seed)
        return Group(kind, world, self.nav.slot_worlds, seed, mission, world_seed)

    def _new_spec(self, kind: str) -> list:
        """A room or generated group on a new world (the next generator seed)."""
        self.gen_seed += 1
        self.env_seed += 1
        return [kind, self.gen_seed, self.env_seed + 50, None]

    def _initial_groups(self) -> list[Group]:
        nav = self.nav
        names = [m.name for m in self.world.missions]
        specs = [["own", None, self.env_seed + i, names[i % len(names)]]
                 for i in range(nav.slots_own)]
        for kind, n in (("room", nav.slots_room), ("generated", nav.slots_generated)):
            specs += [self._new_spec(kind) for _ in range(n)]
        if not specs:
            raise RunDirError("the navigator needs at least one group of worlds "
                              "(navigator.slots_own, slots_room, slots_generated)")
        return [self._make_group(spec) for spec in specs]

    def _swap(self) -> None:
        """Give one room or generated group a new world; its last stored step leads nowhere."""
        candidates = [i for i in range(len(self.mix)) if self.mix.kind(i) != "own"]
        if not candidates:
            return
        i = candidates[self.swaps % len(candidates)]
        self.swaps += 1
        self.mix.rebuild(i, self._new_spec(self.mix.kind(i)), move=True)
        lo = sum(self.mix.sizes[:i])
        self.replay.cut[self.replay.t % self.replay.T, lo:lo + self.mix.sizes[i]] = True

    # ------------------------------------------------------------------ schedules
    def fraction(self) -> float:
        return self.env_steps / self.budget

    def epsilon(self) -> float:
        a = self.agent
        return linear_schedule(self.env_steps, a.explore_start, a.explore_min,
                               a.explore_decay_steps or self.budget)

    def teacher(self, env_steps: int | None = None) -> float:
        """The probability of the teacher's action (at ``env_steps``; default: now)."""
        nav = self.nav
        if nav.teacher_fraction <= 0:
            return 0.0
        fraction = (self.env_steps if env_steps is None else env_steps) / self.budget
        return nav.teacher_start * max(0.0, 1 - fraction / nav.teacher_fraction)

    # ------------------------------------------------------------------ the loop
    def _done(self) -> bool:
        return self.env_steps >= self.budget

    def _step(self) -> None:
        """One batched step of the mix (``_step_worlds``), a world swapped when due, and a
        progress.csv row every PROGRESS_EVERY steps."""
        loss = self._step_worlds(self.tally)
        if loss is not None:
            self.loss_sum, self.loss_n = self.loss_sum + loss, self.loss_n + 1
        if self.nav.swap_every and self.batched_steps % self.nav.swap_every == 0:
            self._swap()
        if self.batched_steps % PROGRESS_EVERY == 0:
            self.progress_rows.append(self._progress_row(self.tally,
                                                         self.loss_sum / max(self.loss_n, 1)))
            self.tally = dict.fromkeys(self.tally, 0)
            self.loss_sum = self.loss_n = 0
            if len(self.progress_rows) % PROGRESS_WRITES == 0:  # visible while the run goes on
                self._write_progress(self.progress_rows)
            self._report()

    def _end(self, elapsed: float, interrupted: bool) -> None:
        if interrupted:
            self._checkpoint(elapsed)
        else:
            self._write_progress(self.progress_rows)

    def _checkpoint(self, elapsed: float) -> None:
        """progress.csv and checkpoint.npz as the run stands."""
        self._write_progress(self.progress_rows)
        self._save_checkpoint(elapsed)

    def _result(self, elapsed: float, interrupted: bool) -> TrainResult:
        return TrainResult(self.out, [], elapsed, self.env_steps, interrupted)

    def _step_worlds(self, tally: dict) -> float | None:
        """Act in every world (teacher, exploration, shield, Safe-State rule), step, store,
        learn; returns the mean loss of the updates made (None before learning starts)."""
        rng, nav, n = self.rng, self.nav, self.n_worlds
        eps, p_teach = self.epsilon(), self.teacher()
        views = self.mix.look(p_teach > 0)
        obs = np.concatenate([v.obs for v in views]).astype(np.float32)
        mask = np.concatenate([v.mask for v in views])
        ss = np.concatenate([v.ss for v in views]) & self.agent.hybrid
        self.replay.add_state(obs, mask, ss)
        greedy = np.where(mask, self.learner.q(obs), -np.inf).argmax(1)
        random_allowed = (rng.random((n, N_NAV_ACTIONS)) * mask).argmax(1)
        act = np.where(rng.random(n) < eps, random_allowed, greedy)
        demo = np.zeros(n, bool)
        if p_teach > 0:
            pf = np.concatenate([v.teacher for v in views])
            use = (rng.random(n) < p_teach) & mask[np.arange(n), pf]
            act = np.where(use, pf, act)
            demo = use & ~ss
        act = np.where(ss & mask[:, GOAL_OUTPUT], GOAL_OUTPUT, act)
        edges = np.cumsum([0] + self.mix.sizes)
        outcomes = self.mix.step([act[lo:hi] for lo, hi in zip(edges[:-1], edges[1:])],
                                 self.teacher(self.env_steps + n) > 0)
        for o in outcomes:
            for name, total in o.term_sums:
                tally[f"r_{name}"] += total
            tally["waypoints"] += o.waypoints
            if o.outcomes is not None:
                tally["tours"] += len(o.outcomes)
                for name, code in (("successes", SUCCESS), ("collisions", COLLISION),
                                   ("timeouts", TIMEOUT)):
                    tally[name] += int((o.outcomes == code).sum())
                self.recent = (self.recent + o.outcomes.tolist())[-200:]
        self.replay.add_outcome(act, np.concatenate([o.reward for o in outcomes]),
                                np.concatenate([o.done for o in outcomes]),
                                np.concatenate([o.cut for o in outcomes]), demo)
        self.batched_steps += 1
        self.env_steps += n
        if not self.replay.ready(self.agent.n_step, self.agent.learning_starts):
            return None
        margin_weight = nav.margin_loss if nav.teacher_fraction > 0 else 0.0
        losses = [self.learner.update(self.replay, self.agent.batch_size, self.agent.n_step,
                                      self.agent.gamma, rng, nav.safe_keep, nav.margin_value,
                                      margin_weight)
                  for _ in range(self.agent.updates_per_step)]
        return float(np.mean(losses))

    # ------------------------------------------------------------------ logging
    def _progress_row(self, tally: dict, loss: float) -> dict:
        return {"env_steps": self.env_steps, "updates": self.learner.n_updates, **tally,
                "collisions_per_waypoint": round(tally["collisions"]
                                                 / max(tally["waypoints"], 1), 6),
                "epsilon": round(self.epsilon(), 6), "teacher": round(self.teacher(), 6),
                "loss": round(loss, 8)}

    def _write_progress(self, rows: list[dict]) -> None:
        atomic_write_text(self.dir.file("progress.csv"),
                          csv_lines(rows, PROGRESS_FIELDS, header=True))

    def _report(self) -> None:
        if self.callback is None:
            return
        loss = self.progress_rows[-1]["loss"] if self.progress_rows else 0.0
        recent = self.recent[-100:]
        n = max(len(recent), 1)
        elapsed = time.perf_counter() - self._t0
        self.callback(Progress(
            0, None, self.env_steps, self.budget, None,
            sum(o == SUCCESS for o in recent) / n, sum(o == COLLISION for o in recent) / n,
            0.0, loss, self.epsilon(), (self.env_steps - self._steps_at_t0) / max(elapsed, 1e-9),
            self.elapsed_before + elapsed, len(recent), list(self.validation), None))

    def policy(self) -> NavPolicy:
        """The greedy policy of the network as it is now (a copy of it)."""
        return self._policy_of(self.learner.params)[0]

    def _policy_of(self, params):
        policy = NavPolicy(params, self.agent.activation, self.nav, self.agent.hybrid)
        return policy, lambda path, extra: policy.save(path, self.world, extra)

    # ------------------------------------------------------------------ checkpoints
    checkpoint_fields = {
        **{name: COUNT for name in ("env_steps", "batched_steps", "swaps", "gen_seed",
                                    "env_seed", "next_checkpoint", "loss_n")},
        "next_val": MARK, "loss_sum": NUMBER, "rng": RNG_STATE, "progress_rows": ROWS,
        "groups": ((lambda v: isinstance(v, list) and all(_is_group(g) for g in v)),
                   "a list of [kind, world seed, env seed, mission] of "
                   + ", ".join(GROUP_KINDS)),
        "tally": ((lambda v: isinstance(v, dict) and all(NUMBER[0](x) for x in v.values())),
                  "a mapping of numbers"),
        "recent": ((lambda v: isinstance(v, list) and all(COUNT[0](x) for x in v)),
                   "a list of outcome codes"),
    }

    def _state_arrays(self) -> dict[str, np.ndarray]:
        d = {f"learner.{k}": v for k, v in self.learner.state_dict().items()}
        d.update({f"replay.{k}": v for k, v in self.replay.state_dict().items()})
        for i, state in enumerate(self.mix.state_dicts()):
            d.update({f"group{i}.{k}": v for k, v in state.items()})
        return d

    def _state_template(self, meta: dict) -> dict[str, np.ndarray]:
        """The groups rebuilt on the checkpoint's worlds (swapped ones are new worlds), and
        the arrays they save; a path's corners and the replay's rows are of any number."""
        names = [m.name for m in self.world.missions]
        stored = meta["groups"]
        if len(stored) != len(self.mix) or any(
                kind != self.mix.kind(i) or (kind == "own") != (world_seed is None)
                or (mission is not None and mission not in names)
                for i, (kind, world_seed, _, mission) in enumerate(stored)):
            raise WeightsError(str(self.dir.file("checkpoint.npz")),
                               "checkpoint metadata groups do not fit this run's mix of "
                               "worlds (navigator.slots_*)")
        for i, spec in enumerate(stored):
            self.mix.rebuild(i, spec)
        template: dict = self._state_arrays()
        for name, a in template.items():
            if name.endswith((".guide.corners", ".guide.rest")):
                template[name] = Free.along(a, 1)
            elif name.startswith("replay.") and a.ndim:  # the rows written so far
                template[name] = Free.along(a, 0)
        return template

    def _checkpoint_meta(self) -> dict:
        return {"env_steps": self.env_steps, "batched_steps": self.batched_steps,
                "swaps": self.swaps, "gen_seed": self.gen_seed, "env_seed": self.env_seed,
                "next_checkpoint": self.next_checkpoint, "next_val": self.next_val,
                "rng": self.rng.bit_generator.state,
                "groups": [list(spec) for spec in self.mix.spec], "tally": self.tally,
                "loss_sum": self.loss_sum, "loss_n": self.loss_n, "recent": self.recent,
                "progress_rows": self.progress_rows}

    def _load_state(self, data: dict[str, np.ndarray], meta: dict) -> None:
        path = str(self.dir.file("checkpoint.npz"))
        states = []
        for i, missions in enumerate(self.mix.missions):
            prefix = f"group{i}."
            check_env_indices(path, data, prefix + "env.", missions)
            states.append({k[len(prefix):]: v for k, v in data.items() if k.startswith(prefix)})
        self.mix.load_state_dicts(states)
        self.learner.load_state_dict({k[8:]: v for k, v in data.items()
                                      if k.startswith("learner.")})
        self.replay.load_state_dict({k[7:]: v for k, v in data.items()
                                     if k.startswith("replay.")})
        for name in ("env_steps", "batched_steps", "swaps", "gen_seed", "env_seed",
                     "next_checkpoint", "next_val", "loss_n"):
            setattr(self, name, meta[name])
        self.loss_sum = float(meta["loss_sum"])
        self.rng.bit_generator.state = meta["rng"]
        if set(meta["tally"]) != set(self.tally):
            raise KeyError("tally")
        self.tally = dict(meta["tally"])
        self.recent = list(meta["recent"])
        self.progress_rows = list(meta["progress_rows"])

    def _finish(self, elapsed: float) -> None:
        self.policy().save(self.dir.file("weights.npz"), self.world,
                           {"env_steps": self.env_steps})
        self.dir.file("checkpoint.npz").unlink(missing_ok=True)  # large, and nothing to resume
        self._summary({"profile": self.world.train.profile, "seed": self.seed,
                       "env_steps": self.env_steps, "worlds": self.n_worlds,
                       "updates": self.learner.n_updates, "world_swaps": self.swaps})


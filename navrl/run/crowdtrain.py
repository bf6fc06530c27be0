"""The crowd navigator's training run (``--profile crowd``): value learning by temporal
differences behind the one-step lookahead, on B worlds of the world's own crowd at once
(``agent/crowdnav/``, docs/crowds.md, "The learned crowd navigator").

Each batched step every world acts by the lookahead on the current value (epsilon-greedy among
the allowed actions, epsilon falling linearly from ``agent.explore_start`` to
``agent.explore_min`` over ``agent.explore_decay_steps`` env steps), its transition goes into
the replay, and ``agent.updates_per_step`` minibatches of ``agent.batch_size`` update V toward
its TD targets; the target network is copied every ``agent.target_update`` updates.
``agent.gamma`` is the discount a second at v_pref (CrowdNav's is 0.9). Every
draw comes from the run seed; the training cases come from case seeds no evaluation uses.

Writes into the run folder: config.yaml, weights.npz (the last network), best.npz (the best
on the validation cases, train.validate_seed), validation.csv, progress.csv, summary.json and
timing.json; checkpoint.npz every ``train.checkpoint_every_steps`` env steps (a tenth of the
budget by default) and when Ctrl-C stops the run, from which ``--resume`` goes on to the same
bytes as a run never stopped (it holds the replay, and goes once the run has finished).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from navrl.agent.crowdnav.experience import Worlds
from navrl.agent.crowdnav.jointstate import crowd_value, state_size
from navrl.agent.crowdnav.learner import Replay, ValueLearner
from navrl.agent.crowdnav.policy import CrowdPolicy
from navrl.agent.qlearning import linear_schedule
from navrl.engine.crowdobs import pedestrian_slots
from navrl.engine.slots import build_layout
from navrl.atomic import atomic_write_text
from navrl.errors import RunDirError
from navrl.run.checkpoint_checks import COUNT, MARK, NUMBER, RNG_STATE, ROWS, check_env_indices
from navrl.run.rundir import csv_lines
from navrl.run.runloop import Progress, RunLoop, TrainResult
from navrl.world.schema import World

#: The lookahead's margin [m] while training: an action is allowed where every pedestrian's
#: swept gap over the step keeps at least this much.
MARGIN = 0.0
#: The margin the trained navigator acts with (validation, best.npz, weights.npz): a little
#: room for the pedestrians' next change of velocity, which cut collisions on the validation
#: cases of every seed (docs/crowds.md).
ACT_MARGIN = 0.03
TRAIN_SEED = 300_000  # training cases' seeds start here: never an evaluation seed
TRAIN_SEED_STRIDE = 1000  # between run seeds
PROGRESS_EVERY = 50  # batched steps per progress.csv row
PROGRESS_FIELDS = ("env_steps", "updates", "episodes", "success_rate", "collision_rate",
                   "epsilon", "loss")


class CrowdTrainer(RunLoop):
    """One crowd-navigator run; ``run()`` executes it."""

    kinematics = ("holonomic",)

    def __init__(self, world: World, out_dir: Path, *, resume: bool = False,
                 force: bool = False, callback: Callable[[Progress], None] | None = None,
                 should_stop: Callable[[], bool] = lambda: False, background: bool = False):
        super().__init__(world, out_dir, resume=resume, force=force, callback=callback,
                         should_stop=should_stop, background=background)

    def _refuse(self, world: World) -> None:
        if not world.train.steps:
            raise RunDirError("the crowd learner trains for train.steps env steps: set "
                              "--steps N (the crowd profile sets it)")
        if pedestrian_slots(build_layout(world)).size == 0:
            raise RunDirError(f"{world.source}: the crowd learner needs pedestrians (moving "
                              "cylinders, dynamic.random or dynamic.obstacles)")

    def _start(self, world: World, resume: bool) -> None:
        if resume:
            world = self._resumed(world)
        self.world, self.agent = world, world.agent
        self.seed = world.train.seed
        self.rng = np.random.default_rng(self.seed)
        self.budget = int(world.train.steps)
        self.k = int(pedestrian_slots(build_layout(world)).size)
        self.d_win = float(world.thresholds.d_win)
        d = state_size(self.k)
        a = self.agent
        self.gamma = float(a.gamma)  # a second at v_pref, as CrowdNav's (0.9)
        step_gamma = float(self.gamma ** (world.episode.dt * world.robot.v_pref))
        self.learner = ValueLearner(
            d, a.hidden, self.rng, a.lr, step_gamma,
            lambda net, s: crowd_value(net, s, self.d_win, self.gamma), a.activation,
            huber=a.loss == "huber", dtype=a.dtype)
        self.replay = Replay(a.replay_size, d)
        self.worlds = Worlds(world, world.train.worlds,
                             TRAIN_SEED + TRAIN_SEED_STRIDE * self.seed, self.k)
        self.env_steps = self.batched_steps = 0
        self.loss_sum, self.loss_n = 0.0, 0
        self.progress_rows: list[dict] = []
        every = world.train.validate_every
        self.next_val = every if every else None
        self._open(world, resume, self.budget)

    # ------------------------------------------------------------------ the loop
    def epsilon(self) -> float:
        a = self.agent
        return linear_schedule(self.env_steps, a.explore_start, a.explore_min,
                               a.explore_decay_steps or self.budget)

    def _done(self) -> bool:
        return self.env_steps >= self.budget

    def _step(self) -> None:
        """Every world one step by the lookahead, stored; the updates once the replay holds
        agent.learning_starts transitions; a progress.csv row every PROGRESS_EVERY steps."""
        a, learner = self.agent, self.learner
        self.replay.add(*self.worlds.explore(learner.value, MARGIN, self.epsilon(), self.rng,
                                             self.gamma))
        self.batched_steps += 1
        self.env_steps += self.worlds.env.num_worlds
        if self.replay.n >= a.learning_starts:
            for _ in range(a.updates_per_step):
                self.loss_sum += learner.td_update(self.replay, a.batch_size, self.rng)
                self.loss_n += 1
                if learner.updates % a.target_update == 0:
                    learner.sync()
        if self.batched_steps % PROGRESS_EVERY == 0:
            success, collision = self.worlds.rates(200)
            self.progress_rows.append({
                "env_steps": self.env_steps, "updates": learner.updates,
                "episodes": len(self.worlds.outcomes), "success_rate": round(success, 4),
                "collision_rate": round(collision, 4), "epsilon": round(self.epsilon(), 6),
                "loss": round(self.loss_sum / max(self.loss_n, 1), 8)})
            self.loss_sum = self.loss_n = 0
            self._report()

    def _end(self, elapsed: float, interrupted: bool) -> None:
        if interrupted:
            self._checkpoint(elapsed)
        else:
            self._write_progress()

    def _checkpoint(self, elapsed: float) -> None:
        self._write_progress()
        self._save_checkpoint(elapsed)

    def _write_progress(self) -> None:
        atomic_write_text(self.dir.file("progress.csv"),
                          csv_lines(self.progress_rows, list(PROGRESS_FIELDS), header=True))

    # ------------------------------------------------------------------ checkpoints
    checkpoint_fields = {
        **{name: COUNT for name in ("env_steps", "batched_steps", "next_checkpoint",
                                    "loss_n")},
        "next_val": MARK, "loss_sum": NUMBER, "rng": RNG_STATE, "progress_rows": ROWS,
    }

    def _state_arrays(self) -> dict[str, np.ndarray]:
        d = {f"learner.{k}": v for k, v in self.learner.state_dict().items()}
        d.update({f"replay.{k}": v for k, v in self.replay.state_dict().items()})
        d.update({f"env.{k}": v for k, v in self.worlds.env.state_dict().items()})
        d["outcomes"] = np.array(self.worlds.outcomes, np.int64)
        return d

    def _state_template(self, meta: dict) -> dict[str, np.ndarray]:  # noqa: ARG002
        template = self._state_arrays()
        template["outcomes"] = np.zeros(0, np.int64)  # any number of episodes
        return template

    def _checkpoint_meta(self) -> dict:
        return {"env_steps": self.env_steps, "batched_steps": self.batched_steps,
                "next_checkpoint": self.next_checkpoint, "next_val": self.next_val,
                "rng": self.rng.bit_generator.state, "loss_sum": self.loss_sum,
                "loss_n": self.loss_n, "progress_rows": self.progress_rows}

    def _load_state(self, data: dict[str, np.ndarray], meta: dict) -> None:
        check_env_indices(str(self.dir.file("checkpoint.npz")), data, "env.",
                          len(self.world.missions))
        self.worlds.env.load_state_dict({k[4:]: v for k, v in data.items()
                                         if k.startswith("env.")})
        self.learner.load_state_dict({k[8:]: v for k, v in data.items()
                                      if k.startswith("learner.")})
        self.replay.load_state_dict({k[7:]: v for k, v in data.items()
                                     if k.startswith("replay.")})
        self.worlds.outcomes = data["outcomes"].tolist()
        for name in ("env_steps", "batched_steps", "next_checkpoint", "next_val", "loss_n"):
            setattr(self, name, meta[name])
        self.loss_sum = float(meta["loss_sum"])
        self.rng.bit_generator.state = meta["rng"]
        self.progress_rows = list(meta["progress_rows"])

    def _result(self, elapsed: float, interrupted: bool) -> TrainResult:
        return TrainResult(self.out, [], elapsed, self.env_steps, interrupted)

    def _report(self) -> None:
        if self.callback is None:
            return
        success, collision = self.worlds.rates(100)
        elapsed = time.perf_counter() - self._t0
        loss = self.progress_rows[-1]["loss"] if self.progress_rows else 0.0
        self.callback(Progress(
            len(self.worlds.outcomes), None, self.env_steps, self.budget, None, success,
            collision, 0.0, loss, self.epsilon(),
            (self.env_steps - self._steps_at_t0) / max(elapsed, 1e-9),
            self.elapsed_before + elapsed, min(len(self.worlds.outcomes), 100),
            list(self.validation), None))

    def policy(self) -> CrowdPolicy:
        """The greedy policy of the network as it is now (a copy of it)."""
        return self._policy_of(self.learner.params)[0]

    def _policy_of(self, params):
        policy = CrowdPolicy(params, self.agent.activation, self.k, ACT_MARGIN, self.d_win,
                             self.gamma)
        return policy, lambda path, extra: policy.save(path, self.world, extra)

    def _finish(self, elapsed: float) -> None:
        self.policy().save(self.dir.file("weights.npz"), self.world,
                           {"env_steps": self.env_steps})
        self.dir.file("checkpoint.npz").unlink(missing_ok=True)  # large, and nothing to resume
        self._summary({"profile": self.world.train.profile, "seed": self.seed,
                       "env_steps": self.env_steps, "worlds": self.worlds.env.num_worlds,
                       "updates": self.learner.updates,
                       "episodes": len(self.worlds.outcomes)})


__all__ = ["CrowdTrainer", "MARGIN", "ACT_MARGIN"]

"""Training: act, step the worlds, reward, learn (Eq. 4), log; checkpoints and resume.

A run folder holds ``config.yaml`` (the resolved world and settings), ``episodes.csv`` (one row
per episode), ``weights.npz`` (the final network), ``checkpoint.npz`` (everything needed to
continue bit-exactly) and ``summary.json``. Every file is written atomically.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import yaml

from navrl import __version__
from navrl.agent import weights as wfile
from navrl.agent.policies import expected_weights
from navrl.agent.qlearning import (
    DQNLearner,
    PaperLearner,
    check_finite,
    exploration_value,
)
from navrl.atomic import atomic_save_npz, atomic_write_text
from navrl.engine.env import Episodes, VecEnv
from navrl.engine.reward import TERMS
from navrl.errors import RunDirError, TrainingDiverged, WeightsError
from navrl.kernels import rng as crng
from navrl.run.chart import trend
from navrl.spaces import ACTION_NAMES, GOAL, OUTCOME_NAMES, nearest_forward_action
from navrl.world.loader import parse_world, world_to_dict
from navrl.world.schema import World

_INT_FIELDS = {"episode", "seed", "world", "steps", "waypoints_reached", "waypoints_total",
               "near_miss_steps", "updates"}
_TEXT_FIELDS = {"mission", "outcome"}
CHECKPOINT_FORMAT = 2  # 2: the rows are read back from episodes.csv
CSV_FIELDS = (["episode", "seed", "world", "mission", "outcome", "total_reward"]
              + [f"r_{t}" for t in TERMS]
              + ["steps", "waypoints_reached", "waypoints_total", "path_length",
                 "optimal_length", "min_clearance", "near_miss_steps", "updates", "mean_loss",
                 "explore"])


@dataclass
class Progress:
    """What the progress callback sees after each finished episode."""

    episodes_done: int
    episodes_total: int
    last: dict  # the CSV row of the episode that just ended
    success_rate: float  # over the last ``window`` episodes
    mean_reward: float  # over the last ``window`` episodes
    explore: float
    steps_per_s: float
    elapsed_s: float
    window: int = 20

    @property
    def eta_s(self) -> float:
        left = self.episodes_total - self.episodes_done
        return self.elapsed_s / max(self.episodes_done, 1) * left


@dataclass
class TrainResult:
    out_dir: Path
    rows: list[dict]
    elapsed_s: float
    env_steps: int
    interrupted: bool = False


def world_hash(world: World) -> str:
    """sha256 of the resolved world (not of the file's bytes: comments do not matter)."""
    text = json.dumps(world_to_dict(world), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def make_learner(world: World, n_inputs: int, seed: int):
    init_rng = crng.child_generator(seed, crng.INIT_STREAM)
    cls = DQNLearner if world.train.profile == "dqn" else PaperLearner
    return cls(world.agent, n_inputs, init_rng)


def weights_metadata(world: World, n_inputs: int) -> dict:
    """What a run's weights file says about it (``save_weights`` adds the format version,
    layer sizes, dtype and navrl version from the arrays)."""
    a = world.agent
    return {
        "activation": a.activation, "encoding": world.perception.encoding, "n_inputs": n_inputs,
        "actions": list(ACTION_NAMES), "world_hash": world_hash(world),
        "world_source": world.source, "seed": world.train.seed,
        "profile": world.train.profile, "hybrid": a.hybrid,
        "config": world_to_dict(world),
    }


def next_free_dir(base: Path) -> Path:
    """``base`` if it does not exist, else ``base-2``, ``base-3``, ..."""
    if not base.exists():
        return base
    i = 2
    while Path(f"{base}-{i}").exists():
        i += 1
    return Path(f"{base}-{i}")


# --------------------------------------------------------------------------- the run
class Trainer:
    """One training run; ``run()`` executes it, resumable from ``checkpoint.npz``."""

    def __init__(self, world: World, out_dir: Path, *, resume: bool = False,
                 force: bool = False, init_weights: Path | None = None,
                 callback: Callable[[Progress], None] | None = None,
                 should_stop: Callable[[], bool] = lambda: False):
        self.out = Path(out_dir)
        self.callback = callback
        self.should_stop = should_stop
        if resume:
            world = self._open_for_resume(world)
        else:
            self._prepare_dir(force)
        self.world = world
        t = world.train
        self.seed = t.seed
        self.total = t.episodes
        self.env = VecEnv(world, t.worlds, t.seed, episode_limit=t.episodes)
        n_in = self.env.obs_size
        self.learner = make_learner(world, n_in, t.seed)
        self.explore_rng = crng.child_generator(t.seed, crng.EXPLORE_STREAM)
        self.rows: list[dict] = []
        self.env_steps = 0
        self.loss_sum = np.zeros(t.worlds)
        self.updates = np.zeros(t.worlds, np.int64)
        self.explore_at_start = np.zeros(t.worlds)
        self.elapsed_before = 0.0
        self.obs = self.env.reset()
        if init_weights is not None and not resume:
            params, _ = wfile.load_weights(init_weights, expect=expected_weights(world))
            for k, p in self.learner.params.items():
                p[...] = params[k]
        self.explore_at_start[:] = self.explore_value()
        if resume:
            self._load_checkpoint()
        else:
            atomic_write_text(self.out / "config.yaml",
                              yaml.safe_dump(world_to_dict(world), sort_keys=False))

    # ------------------------------------------------------------------ folders
    def _prepare_dir(self, force: bool) -> None:
        if self.out.exists() and not self.out.is_dir():
            raise RunDirError(f"{self.out}: exists and is not a folder")
        if self.out.exists() and any(self.out.iterdir()) and not force:
            raise RunDirError(f"{self.out}: run folder exists; use --resume to continue it, "
                              "--force to overwrite it, or another --out")
        try:
            self.out.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise RunDirError(f"{self.out}: cannot create the run folder ({e.strerror})") from e
        if force:
            for name in ("checkpoint.npz", "weights.npz", "episodes.csv", "summary.json",
                         "timing.json"):
                (self.out / name).unlink(missing_ok=True)

    def _open_for_resume(self, world: World) -> World:
        ck = self.out / "checkpoint.npz"
        cfg = self.out / "config.yaml"
        if not ck.is_file() or not cfg.is_file():
            raise RunDirError(f"{self.out}: nothing to resume (no checkpoint.npz and "
                              "config.yaml); start a new run without --resume")
        stored = parse_world(yaml.safe_load(cfg.read_text()), str(cfg))
        stored = replace(stored, source=world.source)
        if world_hash(stored) != world_hash(world):
            raise RunDirError(f"{self.out}: the world or settings differ from the run being "
                              "resumed (config.yaml); resume with the same world and --set "
                              "values, or start a new run")
        return stored

    # ------------------------------------------------------------------ exploration
    def explore_value(self) -> float:
        """Temperature (or epsilon) after as many episodes as have finished."""
        a = self.world.agent
        return exploration_value(len(self.rows), a.explore_start, a.explore_decay,
                                 a.explore_min)

    # ------------------------------------------------------------------ the loop
    def run(self) -> TrainResult:
        env, learner = self.env, self.learner
        learn_safe = self.world.agent.learn_safe_state
        t0 = time.perf_counter()
        steps_at_t0 = self.env_steps
        interrupted = False
        next_ck = (len(self.rows) // self.world.train.checkpoint_every + 1) \
            * self.world.train.checkpoint_every
        try:
            while len(self.rows) < self.total:
                if self.should_stop():
                    interrupted = True
                    break
                # act: the Safe-State rule or the network (Boltzmann / epsilon)
                obs = self.obs
                explore = self.explore_value()
                actions = learner.act(obs, env.zone, self.explore_rng, explore)
                labels = nearest_turn_action(actions, env.target_bearing) \
                    if learn_safe else actions
                # step every world; sensing happens after everything has moved
                learn = (labels != GOAL) & env.active  # worlds still running an episode
                res = env.step(actions)
                self.env_steps += 1
                # learn (Eq. 4) from the transitions the network chose
                n, loss = learner.observe(obs, labels, res.reward, res.final_obs,
                                          res.terminated, learn)
                if n:  # each learning world is credited the mean loss of the updates made
                    share = loss / n  # (one per row for the paper learner, a minibatch for dqn)
                    self.loss_sum += np.where(learn, share, 0.0)
                    self.updates += learn
                self.obs = res.obs
                # log
                if res.episodes is not None:
                    self._log(res.episodes, explore, t0, steps_at_t0)
                    if len(self.rows) >= next_ck and len(self.rows) < self.total:
                        self.save_checkpoint(time.perf_counter() - t0)
                        next_ck += self.world.train.checkpoint_every
            elapsed = time.perf_counter() - t0
            self.save_checkpoint(elapsed)
        except TrainingDiverged as e:
            ep = len(self.rows) + 1
            raise TrainingDiverged(f"training diverged in episode {ep}: {e}; the last good "
                                   f"checkpoint in {self.out} is kept") from None
        if not interrupted:
            self._finish()
        return TrainResult(self.out, self.rows, self.elapsed_before + elapsed, self.env_steps,
                           interrupted)

    def _log(self, eps: Episodes, explore: float, t0: float, steps_at_t0: int) -> None:
        env = self.env
        for i in np.argsort(eps.episode, kind="stable"):
            r = int(eps.rows[i])
            if len(self.rows) >= self.total:
                break
            upd = int(self.updates[r])
            row = {
                "episode": int(eps.episode[i]) + 1, "seed": self.seed, "world": r,
                "mission": env.mission_names[int(eps.mission[i])],
                "outcome": OUTCOME_NAMES[int(eps.outcome[i])],
                "total_reward": round(float(eps.total_reward[i]), 6),
                **{f"r_{t}": round(float(eps.terms[t][i]), 6) for t in TERMS},
                "steps": int(eps.steps[i]), "waypoints_reached": int(eps.waypoints_reached[i]),
                "waypoints_total": int(eps.waypoints_total[i]),
                "path_length": round(float(eps.path_length[i]), 4),
                "optimal_length": round(float(eps.optimal_length[i]), 4),
                "min_clearance": round(float(eps.min_clearance[i]), 4),
                "near_miss_steps": int(eps.near_miss_steps[i]), "updates": upd,
                "mean_loss": round(float(self.loss_sum[r]) / upd, 8) if upd else 0.0,
                "explore": round(float(self.explore_at_start[r]), 6),
            }
            self.rows.append(row)
            self.loss_sum[r] = 0.0
            self.updates[r] = 0
            self.explore_at_start[r] = self.explore_value()
            if self.callback is not None:
                window = self.rows[-Progress.window:]
                elapsed = time.perf_counter() - t0
                self.callback(Progress(
                    len(self.rows), self.total, row,
                    sum(w["outcome"] == "success" for w in window) / len(window),
                    sum(w["total_reward"] for w in window) / len(window),
                    self.explore_value(),
                    (self.env_steps - steps_at_t0) * env.num_worlds / max(elapsed, 1e-9),
                    self.elapsed_before + elapsed))

    # ------------------------------------------------------------------ files
    def csv_text(self) -> str:
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=CSV_FIELDS, lineterminator="\n")
        w.writeheader()
        w.writerows(sorted(self.rows, key=lambda r: r["episode"]))
        return buf.getvalue()

    def save_checkpoint(self, elapsed: float) -> None:
        # the learner scans its weights only every so many updates: never let a NaN that
        # slipped in since then replace the last good checkpoint
        check_finite(self.learner.params, "training", "at a checkpoint")
        meta = {
            "format": CHECKPOINT_FORMAT, "navrl_version": __version__,
            "world_hash": world_hash(self.world), "env_steps": self.env_steps,
            "explore_rng": self.explore_rng.bit_generator.state,
            "next_episode": self.env.next_episode,
            # the rows themselves are in episodes.csv (written first): their order is enough
            "episodes": [r["episode"] for r in self.rows],
        }
        arrays = {f"env.{k}": v for k, v in self.env.state_dict().items()}
        for k, v in self.learner.state_dict().items():
            arrays[f"learner.{k}"] = np.asarray(v)
        arrays["trainer.loss_sum"] = self.loss_sum
        arrays["trainer.updates"] = self.updates
        arrays["trainer.explore_at_start"] = self.explore_at_start
        arrays["trainer.obs"] = self.obs
        arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
        # the CSV first: a checkpoint never points past the rows on disk
        atomic_write_text(self.out / "episodes.csv", self.csv_text())
        atomic_save_npz(self.out / "checkpoint.npz", arrays)
        self._write_timing(self.elapsed_before + elapsed)

    def _write_timing(self, elapsed: float) -> None:
        """Wall time lives in its own file: every other output is a pure function of the
        command and its seed."""
        timing = {"elapsed_s": round(elapsed, 3), "env_steps": self.env_steps,
                  "env_steps_per_s": round(self.env_steps * self.env.num_worlds
                                           / max(elapsed, 1e-9), 1)}
        atomic_write_text(self.out / "timing.json", json.dumps(timing, indent=2) + "\n")

    def _rows_from_csv(self, episodes: list[int]) -> list[dict]:
        """The rows of ``episodes`` (in that order) read back from episodes.csv, typed as
        ``_log`` made them: what the CSV writes reads back to the same value."""
        path = self.out / "episodes.csv"
        try:
            with open(path, newline="") as f:
                rows = {}
                for r in csv.DictReader(f):
                    row = {k: (int(v) if k in _INT_FIELDS else v if k in _TEXT_FIELDS
                               else float(v)) for k, v in r.items()}
                    rows[row["episode"]] = row
            return [rows[e] for e in episodes]
        except KeyError as e:
            raise RunDirError(f"{path}: episode {e} of the checkpoint is missing; the run "
                              "folder was changed: start a new run without --resume") from None
        except (OSError, ValueError, TypeError) as e:
            raise RunDirError(f"{path}: unreadable ({' '.join(str(e).split())}); the run "
                              "folder was changed: start a new run without --resume") from None

    def _load_checkpoint(self) -> None:
        path = self.out / "checkpoint.npz"
        data = wfile.read_npz(path)  # one line naming the file if missing, truncated, corrupt
        try:
            meta = json.loads(data.pop("meta").tobytes().decode())
        except (ValueError, KeyError, UnicodeDecodeError) as e:
            raise WeightsError(str(path), f"unreadable checkpoint metadata ({e})") from None
        if meta.get("format") != CHECKPOINT_FORMAT:
            raise WeightsError(str(path), f"checkpoint format {meta.get('format')} is not "
                                          f"supported (this navrl reads {CHECKPOINT_FORMAT})")
        self.env.load_state_dict({k[4:]: v for k, v in data.items() if k.startswith("env.")})
        try:
            self.learner.load_state_dict({k[8:]: v for k, v in data.items()
                                          if k.startswith("learner.")})
        except (KeyError, ValueError) as e:
            raise WeightsError(str(path), f"checkpoint does not fit this learner ({e})") from None
        self.loss_sum = data["trainer.loss_sum"]
        self.updates = data["trainer.updates"]
        self.explore_at_start = data["trainer.explore_at_start"]
        self.obs = data["trainer.obs"]
        self.explore_rng.bit_generator.state = meta["explore_rng"]
        self.env.next_episode = int(meta["next_episode"])
        self.env_steps = int(meta["env_steps"])
        try:
            self.elapsed_before = float(json.loads((self.out / "timing.json").read_text())
                                        ["elapsed_s"])
        except (OSError, ValueError, KeyError):
            self.elapsed_before = 0.0
        self.rows = self._rows_from_csv(meta["episodes"])

    def _finish(self) -> None:
        """The final weights and summary (episodes.csv and timing.json are the last
        checkpoint's)."""
        n_in = self.env.obs_size
        wfile.save_weights(self.out / "weights.npz", self.learner.params,
                           weights_metadata(self.world, n_in))
        summary = summarize(self.rows)
        summary.update({"env_steps": self.env_steps, "worlds": self.world.train.worlds,
                        "profile": self.world.train.profile, "seed": self.seed})
        atomic_write_text(self.out / "summary.json", json.dumps(summary, indent=2) + "\n")




def nearest_turn_action(actions: np.ndarray, bearing: np.ndarray) -> np.ndarray:
    """GOAL rows relabelled with the forward action whose turn is nearest the waypoint
    bearing (B,) [rad] (a turn beyond 60 deg takes L60 / R60); other rows unchanged."""
    return np.where(actions == GOAL, nearest_forward_action(bearing), actions)


# --------------------------------------------------------------------------- summaries
def summarize(rows: list[dict]) -> dict:
    """Counts and means over episode rows, with the Fig. 5 trend slopes."""
    rows = sorted(rows, key=lambda r: r["episode"])
    n = len(rows)
    rewards = [r["total_reward"] for r in rows]
    out = {"episodes": n}
    for name in ("success", "collision", "timeout"):
        out[f"{name}_rate"] = round(sum(r["outcome"] == name for r in rows) / max(n, 1), 4)
    out["mean_total_reward"] = round(float(np.mean(rewards)), 4) if n else 0.0
    out["mean_waypoints_reached"] = round(float(np.mean([r["waypoints_reached"] for r in rows])),
                                          3) if n else 0.0
    out["trend_slope"] = round(trend(rewards)[0], 6)
    missions = []
    for r in rows:
        if r["mission"] not in missions:
            missions.append(r["mission"])
    if len(missions) > 1:
        out["trend_slope_by_mission"] = {
            m: round(trend([r["total_reward"] for r in rows if r["mission"] == m])[0], 6)
            for m in missions}
    return out



__all__ = ["Trainer", "TrainResult", "Progress", "summarize", "trend", "CSV_FIELDS",
           "next_free_dir", "world_hash", "weights_metadata"]

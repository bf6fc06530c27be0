"""One trial of a sweep: train on resolved settings, evaluate greedily, return it all as data.

``run_trial`` is what every backend runs, on this machine or on a Ray worker: it gets the
resolved worlds as plain data (no file is read), trains in a temporary folder, evaluates the
network on each eval world and mission, and returns the rows, the training summary and the
run folder's files as bytes. Everything but ``timing`` is a pure function of the spec.
"""

from __future__ import annotations

import shutil
import statistics
import tempfile
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from navrl import __version__
from navrl.agent.registry import make_policy
from navrl.agent.settings import apply_weights_settings
from navrl.agent.weights import load_weights
from navrl.engine.reward import TERMS
from navrl.errors import NavrlError, one_line
from navrl.run.cases import EvalStopped
from navrl.run.evaluate import evaluate, summarize_eval
from navrl.run.learners import RunOptions
from navrl.run.learners import train as train_learner
from navrl.run.train import summarize
from navrl.world.loader import parse_world

EVAL_BATCH = 250  # worlds stepped at once in evaluation (results do not depend on it)
RUN_FOLDER_SKIP = ("lock",)
TRACEBACK = "traceback.txt"  # beside the run folder's files when a trial met a bug


@dataclass(frozen=True)
class EvalWorld:
    """A world trials are evaluated on: its label (the rows' ``world``), the path it was read
    from, its settings as data and the missions evaluated."""

    label: str
    source: str
    data: dict
    missions: tuple[str, ...]


@dataclass(frozen=True)
class TrialSpec:
    """Everything a trial needs, as data: a backend ships it to a worker as it is."""

    key: str  # sha256 of the resolved settings below (see navrl.run.sweep.trial_key)
    folder: str  # its folder under DIR/trials
    variant: str  # the variant's name, or the baseline's
    policy: str  # "learned" (a trained variant) or a baseline's name
    seed: int | None  # training seed; None for a baseline
    world: dict | None  # the resolved training world (world_to_dict), None for a baseline
    source: str  # the training world's path, as the sweep file names it
    evals: tuple[EvalWorld, ...]
    cases: int
    case_seed: int
    error: str | None = None  # the settings did not resolve: the trial fails as it starts


@dataclass
class TrialOutcome:
    """What a trial sends back. ``rows``, ``training``, ``error`` and ``files`` (but
    timing.json) are a pure function of the spec; ``timing`` is wall time."""

    key: str
    status: str  # "ok", "failed" or "interrupted" (never recorded)
    error: str = ""
    rows: list[dict] = field(default_factory=list)  # one per eval world and mission
    training: dict = field(default_factory=dict)
    files: dict[str, bytes] = field(default_factory=dict)  # the run folder, file by file
    timing: dict = field(default_factory=dict)  # train_s, eval_s
    navrl_version: str = __version__


def run_trial(spec: TrialSpec, should_stop: Callable[[], bool] = lambda: False) -> TrialOutcome:
    """Train (unless a baseline), then evaluate on every eval world and mission.

    Never raises for a trial's own failure (a setting refused, training diverged, any error):
    that is an outcome with status "failed" and its one-line reason. ``should_stop`` is
    polled every training and evaluation step; when it says yes the outcome is
    "interrupted" and holds nothing.
    """
    if spec.error is not None:
        return TrialOutcome(spec.key, "failed", spec.error)
    tmp = Path(tempfile.mkdtemp(prefix="navrl-trial-"))
    run = tmp / "run"
    label = f"trials/{spec.folder}"
    out = TrialOutcome(spec.key, "ok")
    try:
        weights = None
        if spec.policy == "learned":
            t0 = time.perf_counter()
            trained = parse_world(spec.world, spec.source)
            result = train_learner(trained, run, RunOptions(should_stop=should_stop))
            out.timing["train_s"] = round(time.perf_counter() - t0, 3)
            if result.interrupted:
                return TrialOutcome(spec.key, "interrupted")
            out.training = training_summary(result.rows, result.env_steps)
            # a run that validated is judged by the network it kept as its best
            weights = run / "best.npz" if (run / "best.npz").is_file() else run / "weights.npz"
        t0 = time.perf_counter()
        for target in spec.evals:
            world = parse_world(target.data, target.source)
            if weights is not None:
                _, meta = load_weights(weights)
                world = apply_weights_settings(world, meta, str(weights))
            policy = make_policy(spec.policy, world, weights)
            for mission in target.missions:
                s = summarize_eval(evaluate(world, policy, spec.cases, spec.case_seed,
                                            min(spec.cases, EVAL_BATCH), mission,
                                            should_stop=should_stop))
                out.rows.append(eval_row(target.label, mission, s))
        out.timing["eval_s"] = round(time.perf_counter() - t0, 3)
    except EvalStopped:
        return TrialOutcome(spec.key, "interrupted")
    except NavrlError as e:
        out.status, out.error = "failed", _here(str(e), run, label)
    except Exception as e:  # noqa: BLE001 - a trial's bug is its row, not the sweep's end
        out.status = "failed"
        out.error = _here(f"internal error: {type(e).__name__}: {e} (traceback.txt in its "
                          "folder)", run, label)
        out.files[TRACEBACK] = traceback.format_exc().encode()
    finally:
        if run.is_dir():
            out.files.update({p.name: p.read_bytes() for p in sorted(run.iterdir())
                              if p.is_file() and p.name not in RUN_FOLDER_SKIP})
        shutil.rmtree(tmp, ignore_errors=True)
    if out.status == "failed":
        out.rows = []
    return out


def _here(message: str, run: Path, label: str) -> str:
    """An error line with the temporary run folder named as the trial's folder in DIR."""
    return one_line(message.replace(str(run), label), 1000)


def eval_row(world: str, mission: str, s: dict) -> dict:
    """The sweep.csv metrics of one evaluation (summarize_eval's dict)."""
    return {
        "world": world, "mission": mission, "cases": s["episodes"],
        "success_rate": s["success_rate"], "collision_rate": s["collision_rate"],
        "timeout_rate": s["timeout_rate"], "success_count": s["success_count"],
        "collision_count": s["collision_count"], "timeout_count": s["timeout_count"],
        "spl": s["spl"], "path_over_optimal": s["path_over_optimal"],
        "mean_waypoints_reached": s["mean_waypoints_reached"],
        "mean_waypoints_total": s["mean_waypoints_total"],
    }


def training_summary(rows: list[dict], env_steps: int) -> dict:
    """The training run in numbers: episodes, env steps, the Fig. 5 trend slopes (overall and
    by mission), the mean total reward and the mean of every reward term per episode."""
    s = summarize(rows)
    n = max(len(rows), 1)
    return {
        "episodes": s["episodes"], "env_steps": env_steps,
        "trend_slope": s["trend_slope"],
        "trend_slope_by_mission": s.get("trend_slope_by_mission", {}),
        "success_rate": s["success_rate"], "collision_rate": s["collision_rate"],
        "mean_total_reward": statistics.fsum(r["total_reward"] for r in rows) / n,
        "mean_terms": {t: statistics.fsum(r[f"r_{t}"] for r in rows) / n for t in TERMS},
    }


__all__ = ["TrialSpec", "TrialOutcome", "EvalWorld", "run_trial", "eval_row",
           "training_summary", "EVAL_BATCH"]

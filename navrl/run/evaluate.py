"""Evaluation: run cases 0..N-1 batched across worlds, one record per case, and summarise.

Case i is episode i of the run seed's world stream, so it depends on (seed, i) alone: every
policy, every rerun and every number of worlds B sees the same obstacle layouts and motions.
"""

from __future__ import annotations

import csv
import difflib
import io
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, fields
from typing import IO

import numpy as np

from navrl.engine.env import Episodes, VecEnv
from navrl.engine.reward import TERMS
from navrl.errors import WorldError
from navrl.spaces import COLLISION, OUTCOME_NAMES, SUCCESS, TIMEOUT
from navrl.world.schema import World

Z95 = 1.959963984540054  # the standard normal's 97.5 % quantile

CSV_FIELDS = (["case", "policy", "mission", "outcome", "steps", "waypoints_reached",
               "waypoints_total", "path_length", "optimal_length", "spl", "min_clearance",
               "near_miss_steps", "total_reward"] + [f"r_{t}" for t in TERMS])


@dataclass
class EvalResult:
    """Every case of one policy, in case order (N,)."""

    policy: str
    seed: int
    mission_names: list[str]  # VecEnv.mission_names: what ``records.mission`` indexes
    records: Episodes  # one entry per case, sorted; ``records.episode`` is the case id
    elapsed_s: float
    env_steps: int  # world-steps computed (active or not)

    @property
    def episodes(self) -> int:
        return len(self.records)


def check_mission(world: World, mission: str | None) -> None:
    """WorldError unless ``mission`` is None or one of the world's missions."""
    names = [m.name for m in world.missions]
    if mission is None or mission in names:
        return
    close = difflib.get_close_matches(mission, names, n=1)
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    raise WorldError(world.source, "missions", f"no mission '{mission}'{hint}; this world has "
                                               f"{', '.join(names)}")


def _concat(chunks: list[Episodes]) -> Episodes:
    """One Episodes from many, sorted by episode index."""
    order = np.argsort(np.concatenate([c.episode for c in chunks]), kind="stable")

    def cat(name: str) -> np.ndarray:
        return np.concatenate([getattr(c, name) for c in chunks])[order]

    terms = {t: np.concatenate([c.terms[t] for c in chunks])[order] for t in chunks[0].terms}
    return Episodes(**{f.name: terms if f.name == "terms" else cat(f.name)
                       for f in fields(Episodes)})


class EvalStopped(Exception):
    """``evaluate``'s ``should_stop`` said yes: the evaluation was abandoned, nothing kept."""


def evaluate(world: World, policy, episodes: int, seed: int = 0, worlds: int = 64,
             mission: str | None = None,
             progress: Callable[[int, int], None] | None = None,
             should_stop: Callable[[], bool] | None = None) -> EvalResult:
    """Run cases 0..episodes-1 of ``world`` under ``policy``, ``worlds`` at a time.

    ``mission`` None follows the world's ``train.schedule`` (case i runs the mission training
    episode i + 1 would). ``progress(done, total)`` is called whenever cases finish;
    ``should_stop()`` before every step, raising EvalStopped once it says yes.
    Raises RuntimeError if the records are not exactly one per case (a bug, not user input).
    """
    check_mission(world, mission)
    n = int(episodes)
    b = max(1, min(int(worlds), n))
    t0 = time.perf_counter()
    env = VecEnv(world, b, seed, mission=mission, episode_limit=n)
    mission_names = list(env.mission_names)
    env.reset(np.arange(b))
    chunks: list[Episodes] = []
    done = env_steps = 0
    while env.active.any():
        if should_stop is not None and should_stop():
            raise EvalStopped(f"stopped after {done} of {n} cases")
        result = env.step(policy(env))
        env_steps += env.num_worlds
        if result.episodes is not None and len(result.episodes):
            chunks.append(result.episodes)
            done += len(result.episodes)
            if progress is not None:
                progress(done, n)
            # a world out of cases still costs a full step: once a quarter are idle, the rest
            # move to a smaller env (bit for bit, through the checkpoint state)
            idle = ~env.active
            if idle.sum() * 4 >= env.num_worlds and not idle.all():
                env = env.subset(np.flatnonzero(env.active))

    records = _concat(chunks) if chunks else None
    _check_one_per_case(records, n)
    return EvalResult(getattr(policy, "name", type(policy).__name__), int(seed), mission_names,
                      records, time.perf_counter() - t0, env_steps)


def _check_one_per_case(records: Episodes | None, n: int) -> None:
    if records is None or len(records) != n or not np.array_equal(records.episode,
                                                                  np.arange(n)):
        got = 0 if records is None else len(records)
        raise RuntimeError(f"internal error: evaluation produced {got} records for {n} cases "
                           "(each case must end exactly once)")
    counts = np.bincount(records.outcome, minlength=len(OUTCOME_NAMES))
    if counts[SUCCESS] + counts[COLLISION] + counts[TIMEOUT] != n:
        raise RuntimeError(f"internal error: outcome counts {counts.tolist()} do not sum to "
                           f"{n} cases")


# --------------------------------------------------------------------------- summaries
def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval for k successes in n trials (95 % by default)."""
    if n <= 0:
        return 0.0, 1.0
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def spl_terms(records: Episodes) -> np.ndarray:
    """(N,) success * optimal / max(path, optimal): SPL is their mean."""
    success = records.outcome == SUCCESS
    with np.errstate(divide="ignore", invalid="ignore"):  # 0 / 0: a tour of length 0
        ratio = records.optimal_length / np.maximum(records.path_length, records.optimal_length)
    return np.where(success, ratio, 0.0)


def _mean(values: np.ndarray) -> float | None:
    return float(values.mean()) if values.size else None


def _finite(value):
    """``value`` with every float that is not finite (inf, NaN) replaced by None, so that the
    summary is valid JSON (a waypoint at the start has an optimal length of 0)."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def summarize_eval(result: EvalResult) -> dict:
    """The metrics of one policy; undefined means (e.g. no success) and values that are not
    finite (path over an optimal length of 0) are None."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return _finite(_summary(result))


def _summary(result: EvalResult) -> dict:
    r = result.records
    n = len(r)
    out: dict = {"policy": result.policy, "episodes": n, "seed": result.seed}
    for code in (SUCCESS, COLLISION, TIMEOUT):
        name = OUTCOME_NAMES[code]
        k = int((r.outcome == code).sum())
        out[f"{name}_count"] = k
        out[f"{name}_rate"] = k / n
        out[f"{name}_ci95"] = list(wilson(k, n))
    success = r.outcome == SUCCESS
    out["mean_waypoints_reached"] = float(r.waypoints_reached.mean())
    out["mean_waypoints_total"] = float(r.waypoints_total.mean())
    out["mean_steps_success"] = _mean(r.steps[success])
    out["path_over_optimal"] = _mean(r.path_length[success] / r.optimal_length[success])
    out["spl"] = float(spl_terms(r).mean())
    out["min_clearance"] = float(r.min_clearance.min())
    out["mean_min_clearance"] = float(r.min_clearance.mean())
    out["near_miss_rate"] = float(r.near_miss_steps.sum() / max(int(r.steps.sum()), 1))
    out["mean_total_reward"] = float(r.total_reward.mean())
    out["mean_terms"] = {t: float(v.mean()) for t, v in r.terms.items()}
    out["failed_cases"] = [int(c) for c in r.episode[~success]]
    out["elapsed_s"] = result.elapsed_s
    return out


def eval_rows(result: EvalResult) -> list[dict]:
    """One dict per case with the CSV_FIELDS keys."""
    return list(iter_eval_rows(result))


def iter_eval_rows(result: EvalResult) -> Iterator[dict]:
    """The rows of ``eval_rows`` one at a time (a CSV of millions of cases never holds them
    all)."""
    r = result.records
    spl = spl_terms(r)
    for i in range(len(r)):
        row = {"case": int(r.episode[i]), "policy": result.policy,
               "mission": result.mission_names[int(r.mission[i])],
               "outcome": OUTCOME_NAMES[int(r.outcome[i])], "steps": int(r.steps[i]),
               "waypoints_reached": int(r.waypoints_reached[i]),
               "waypoints_total": int(r.waypoints_total[i]),
               "path_length": float(r.path_length[i]),
               "optimal_length": float(r.optimal_length[i]), "spl": float(spl[i]),
               "min_clearance": float(r.min_clearance[i]),
               "near_miss_steps": int(r.near_miss_steps[i]),
               "total_reward": float(r.total_reward[i])}
        row.update({f"r_{t}": float(r.terms[t][i]) for t in TERMS})
        yield row


def csv_text(results: list[EvalResult]) -> str:
    """Every case of every policy as CSV (header + one row per episode)."""
    buf = io.BytesIO()
    stream = CsvStream(buf)
    for res in results:
        stream.write(res)
    stream.flush()
    return buf.getvalue().decode("utf-8")


class CsvStream:
    """The CSV of ``csv_text`` written to a binary file as results come: the header at once,
    then each result's rows, at most about 1 MiB of text held at a time."""

    FLUSH = 1 << 20

    def __init__(self, fh: IO[bytes]):
        self.fh = fh
        self.rows = 0
        self.buf = io.StringIO()
        self.writer = csv.DictWriter(self.buf, fieldnames=CSV_FIELDS, lineterminator="\n")
        self.writer.writeheader()

    def write(self, result: EvalResult) -> None:
        for row in iter_eval_rows(result):
            self.writer.writerow(row)
            self.rows += 1
            if self.buf.tell() >= self.FLUSH:
                self.flush()
        self.flush()

    def flush(self) -> None:
        self.fh.write(self.buf.getvalue().encode("utf-8"))
        self.buf.seek(0)
        self.buf.truncate()


# validation.csv's columns: one row per mission at each validation
VALIDATION_FIELDS = ["env_steps", "mission", "cases", "success_rate", "collision_rate",
                     "timeout_rate", "spl", "mean_waypoints_reached"]


def validation_rows(world: World, policy, env_steps: int, worlds: int) -> list[dict]:
    """Greedy evaluation of ``policy`` on the validation cases of every mission of ``world``
    (train.validate_cases of case seed train.validate_seed): one validation.csv row each."""
    t = world.train
    rows = []
    for m in world.missions:
        s = summarize_eval(evaluate(world, policy, t.validate_cases, t.validate_seed,
                                    worlds=worlds, mission=m.name))
        rows.append({"env_steps": env_steps, "mission": m.name, "cases": t.validate_cases,
                     **{k: s[k] for k in VALIDATION_FIELDS[3:]}})
    return rows


def validation_score(rows: list[dict]) -> tuple[float, float]:
    """(mean success, minus mean collision rate) of a validation's rows: the larger is better,
    so best.npz is the best success, ties going to fewer collisions."""
    return (float(np.mean([r["success_rate"] for r in rows])),
            -float(np.mean([r["collision_rate"] for r in rows])))


__all__ = ["evaluate", "EvalStopped", "check_mission", "EvalResult", "summarize_eval", "wilson",
           "spl_terms", "eval_rows", "iter_eval_rows", "csv_text", "CsvStream", "CSV_FIELDS",
           "Z95", "VALIDATION_FIELDS", "validation_rows", "validation_score"]

"""Evaluation: run cases 0..N-1 (run.cases, or its slabs in several processes:
run.caseslabs), one record per case, and summarise.

``evaluate`` keeps every record; ``evaluate_summary`` (``navrl eval``) keeps the summary and
streams the rows to the CSV, in memory that does not grow with the number of cases.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import IO

import numpy as np

from navrl.engine.env import Episodes
from navrl.engine.reward import TERMS
from navrl.run.cases import CaseRun, concat_records
from navrl.run.caseslabs import SlabRun
from navrl.run.evalsummary import Z95, EvalSummary, spl_terms, wilson
from navrl.spaces import COLLISION, OUTCOME_NAMES, SUCCESS, TIMEOUT
from navrl.world.schema import World

CSV_FIELDS = (["case", "policy", "mission", "outcome", "steps", "waypoints_reached",
               "waypoints_total", "path_length", "optimal_length", "spl", "min_clearance",
               "near_miss_steps", "total_reward"] + [f"r_{t}" for t in TERMS]
              + ["time_s", "danger_steps", "min_separation", "crowd_return"])


@dataclass
class EvalResult:
    """Every case of one policy, in case order (N,)."""

    policy: str
    seed: int
    mission_names: list[str]  # VecEnv.mission_names: what ``records.mission`` indexes
    records: Episodes  # one entry per case, sorted; ``records.episode`` is the case id
    elapsed_s: float
    env_steps: int  # world-steps computed (active or not)
    dt: float | None = None  # [s] the world's time step (CrowdNav's measures need it)

    @property
    def episodes(self) -> int:
        return len(self.records)


def case_run(world: World, policy, episodes: int, seed: int, worlds: int,
             mission: str | None, processes: int = 1):
    """``CaseRun`` of the cases, or for ``processes`` > 1 its slabs in that many processes
    (``navrl.run.caseslabs.SlabRun``: the same records)."""
    if processes == 1:
        return CaseRun(world, policy, episodes, seed, worlds, mission)
    return SlabRun(world, policy, episodes, seed, worlds, mission, processes)


def evaluate(world: World, policy, episodes: int, seed: int = 0, worlds: int = 64,
             mission: str | None = None,
             progress: Callable[[int, int], None] | None = None,
             should_stop: Callable[[], bool] | None = None, processes: int = 1) -> EvalResult:
    """Every case of ``CaseRun(world, policy, episodes, seed, worlds, mission)`` in memory,
    one record each (``evaluate_summary`` keeps only the summary, for any number); run in
    ``processes`` processes (``case_run``)."""
    run = case_run(world, policy, episodes, seed, worlds, mission, processes)
    chunks: list[Episodes] = []
    run.run(chunks.append, progress, should_stop)
    records = concat_records(chunks) if chunks else None
    _check_one_per_case(records, run.n)
    return EvalResult(getattr(policy, "name", type(policy).__name__), run.seed,
                      run.mission_names, records, run.elapsed_s, run.env_steps,
                      world.episode.dt)


def evaluate_summary(world: World, policy, name: str, episodes: int, seed: int = 0,
                     worlds: int = 64, mission: str | None = None,
                     csv: CsvStream | None = None,
                     progress: Callable[[int, int], None] | None = None,
                     processes: int = 1) -> dict:
    """``summarize_eval(evaluate(...))`` for policy ``name`` kept in a stream, each case's CSV
    row written to ``csv`` as it comes: memory does not grow with ``episodes``."""
    run = case_run(world, policy, episodes, seed, worlds, mission, processes)
    summary = EvalSummary(name, seed)

    def on_cases(records: Episodes) -> None:
        summary.add(records)
        if csv is not None:
            csv.write_cases(name, run.mission_names, records)

    run.run(on_cases, progress)
    if csv is not None:
        csv.flush()
    _check_outcomes(summary.outcomes, run.n)
    return summary.result(run.elapsed_s, world.episode.dt)


def _check_one_per_case(records: Episodes | None, n: int) -> None:
    if records is None or len(records) != n or not np.array_equal(records.episode,
                                                                  np.arange(n)):
        got = 0 if records is None else len(records)
        raise RuntimeError(f"internal error: evaluation produced {got} records for {n} cases "
                           "(each case must end exactly once)")
    _check_outcomes(np.bincount(records.outcome, minlength=len(OUTCOME_NAMES)), n)


def _check_outcomes(counts: np.ndarray, n: int) -> None:
    if counts[SUCCESS] + counts[COLLISION] + counts[TIMEOUT] != n:
        raise RuntimeError(f"internal error: outcome counts {counts.tolist()} do not sum to "
                           f"{n} cases")


# --------------------------------------------------------------------------- summaries
def summarize_eval(result: EvalResult) -> dict:
    """The metrics of one policy (``EvalSummary``: exact means, the first failed cases);
    undefined means (e.g. no success) and values that are not finite (path over an optimal
    length of 0) are None."""
    summary = EvalSummary(result.policy, result.seed)
    summary.add(result.records)
    return summary.result(result.elapsed_s, result.dt)


def eval_rows(result: EvalResult) -> list[dict]:
    """One dict per case with the CSV_FIELDS keys."""
    return list(iter_eval_rows(result))


def iter_eval_rows(result: EvalResult) -> Iterator[dict]:
    """The rows of ``eval_rows`` one at a time (a CSV of millions of cases never holds them
    all)."""
    return case_rows(result.policy, result.mission_names, result.records)


def case_rows(policy: str, mission_names: list[str], r: Episodes) -> Iterator[dict]:
    """One CSV_FIELDS dict per case of ``r``, in its order."""
    spl = spl_terms(r)
    for i in range(len(r)):
        row = {"case": int(r.episode[i]), "policy": policy,
               "mission": mission_names[int(r.mission[i])],
               "outcome": OUTCOME_NAMES[int(r.outcome[i])], "steps": int(r.steps[i]),
               "waypoints_reached": int(r.waypoints_reached[i]),
               "waypoints_total": int(r.waypoints_total[i]),
               "path_length": float(r.path_length[i]),
               "optimal_length": float(r.optimal_length[i]), "spl": float(spl[i]),
               "min_clearance": float(r.min_clearance[i]),
               "near_miss_steps": int(r.near_miss_steps[i]),
               "total_reward": float(r.total_reward[i])}
        row.update({f"r_{t}": float(r.terms[t][i]) for t in TERMS})
        row.update(time_s=float(r.time_s[i]), danger_steps=int(r.danger_steps[i]),
                   min_separation=float(r.min_separation[i]),
                   crowd_return=float(r.crowd_return[i]))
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
    """The CSV of ``csv_text`` written to a binary file as results come: the header, then
    rows as they are given, at most about FLUSH characters held at a time."""

    FLUSH = 1 << 16  # 64 Ki characters: writes large enough, and a StringIO of 4 bytes each

    def __init__(self, fh: IO[bytes]):
        self.fh = fh
        self.rows = 0
        self.buf = io.StringIO()
        self.writer = csv.DictWriter(self.buf, fieldnames=CSV_FIELDS, lineterminator="\n")
        self.writer.writeheader()

    def write(self, result: EvalResult) -> None:
        self.write_cases(result.policy, result.mission_names, result.records)
        self.flush()

    def write_cases(self, policy: str, mission_names: list[str], records: Episodes) -> None:
        """The rows of ``records``; up to FLUSH characters may wait for the next flush."""
        for row in case_rows(policy, mission_names, records):
            self.writer.writerow(row)
            self.rows += 1
            if self.buf.tell() >= self.FLUSH:
                self.flush()

    def flush(self) -> None:
        """Hand the rows held to the file (and the file's buffer to the system)."""
        self.fh.write(self.buf.getvalue().encode("utf-8"))
        self.fh.flush()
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


__all__ = ["evaluate", "evaluate_summary", "case_run", "EvalResult", "summarize_eval",
           "wilson", "spl_terms", "eval_rows", "iter_eval_rows",
           "case_rows", "csv_text", "CsvStream", "CSV_FIELDS", "Z95", "VALIDATION_FIELDS",
           "validation_rows", "validation_score"]

"""A sweep: plan its trials, run the ones not yet finished, and keep every result on disk.

The output folder ``DIR`` holds ``sweep.csv`` (one row per trial and eval world and mission),
``summary.csv`` and ``summary.json`` (``navrl.run.sweepstats``), a copy of the sweep file
(``sweep.yaml``) and ``trials/<folder>/`` per trial: its run folder (the files ``navrl
train`` writes) and ``trial.json`` (its rows, training summary, status and timing).

A trial is identified by a hash of its resolved settings (the training world after preset,
overrides, budget and seed, and the evaluation protocol); its folder name ends with that
hash. A trial folder appears whole or not at all (written beside, then renamed), so an
interrupted sweep leaves only finished trials, and the next run over the same ``DIR`` skips
them. The tables are rewritten whole (atomically) from every finished trial: when the sweep
starts and ends, and in between once 1/TABLES_MARKS of the sweep's trials have finished
since the last time or TABLES_EVERY_S seconds have passed, so that the bookkeeping of n
trials costs O(n) table rows, not one rewrite per trial (O(n^2)); a sweep killed outright
may leave tables behind its trials, which the next run over ``DIR`` rewrites.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
import re
import shutil
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from navrl.atomic import atomic_write_bytes, atomic_write_text
from navrl.errors import RunDirError, WorldError
from navrl.run.backends import require_ray, run_trials
from navrl.run.rundir import RunDir, read_run_file
from navrl.run.sweepfile import Sweep
from navrl.run.sweepstats import summarize_sweep, summary_csv
from navrl.run.trial import EvalWorld, TrialOutcome, TrialSpec
from navrl.world import bundled
from navrl.world.loader import apply_overrides, load_world, world_to_dict
from navrl.world.profiles import apply_preset
from navrl.world.schema import World

TRIALS = "trials"
WORK = ".partial"  # trial folders being written; cleared when a sweep starts
RECORD = "trial.json"
CSV_FIELDS = ["trial", "kind", "variant", "seed", "world", "mission", "status", "error",
              "cases", "case_seed", "success_rate", "collision_rate", "timeout_rate",
              "success_count", "collision_count", "timeout_count", "spl",
              "path_over_optimal", "mean_waypoints_reached", "mean_waypoints_total",
              "train_episodes", "env_steps", "train_slope", "train_s", "eval_s"]
#: Wall-time columns: the only ones that differ between two runs of the same trial.
TIMING_FIELDS = ("train_s", "eval_s")
TABLES_MARKS = 20  # the tables are rewritten every 1/20 of the sweep's trials ...
TABLES_EVERY_S = 30.0  # ... or after a trial once 30 s have passed since the last time


@dataclass
class SweepResult:
    out_dir: Path
    trials: int  # in the sweep
    ran: int  # finished by this run
    skipped: int  # finished before it
    failed: int  # of all the finished ones
    unfinished: int  # left for the next run (interrupted, or their worker was lost)
    interrupted: bool
    rows: list[dict]  # sweep.csv
    summary: list[dict]  # summary.csv


@dataclass(frozen=True)
class Progress:
    """What the progress callback sees after each trial that finished."""

    done: int  # finished so far, this run and before
    total: int
    spec: TrialSpec
    record: dict


# --------------------------------------------------------------------------- planning
def world_file(name: str, sweep: Sweep, key: str) -> Path:
    """The world file a sweep names: a path relative to the sweep file's folder, else a
    bundled world's name (``a``, ``tiny``)."""
    path = Path(name) if Path(name).is_absolute() else sweep.folder / name
    if path.is_file():
        return path
    if "/" not in name and os.sep not in name:
        try:
            found = bundled.world_path(name)
        except WorldError as e:
            raise WorldError(sweep.file, key, f"{name!r}: {e.message}") from None
        if found.is_file():
            return found
    raise WorldError(sweep.file, key, f"no world file {name!r} (paths are relative to the "
                                      f"sweep file's folder, {str(sweep.folder)!r})")


def trial_key(settings: dict) -> str:
    """sha256 of a trial's resolved settings (the world's comments and key order aside)."""
    text = json.dumps(settings, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _labels(names: tuple[str, ...]) -> list[str]:
    """Eval worlds' labels in the rows: the file stem, or the name as written when two
    stems agree."""
    stems = [Path(n).stem for n in names]
    count = Counter(stems)
    return [s if count[s] == 1 else n for s, n in zip(stems, names)]


def plan(sweep: Sweep) -> list[TrialSpec]:
    """Every trial of the sweep, in order (variants x seeds, then baselines), resolved.

    A world or mission the sweep names that cannot be used is the sweep file's error
    (WorldError); a variant's settings that the world refuses fail that variant's trials."""
    spec = sweep.spec
    base = load_world(world_file(spec.world, sweep, "world"))
    names = spec.eval.worlds or (spec.world,)
    evals = []
    for i, (name, label) in enumerate(zip(names, _labels(names))):
        key = f"eval.worlds[{i}]" if spec.eval.worlds else "world"
        world = load_world(world_file(name, sweep, key))
        have = [m.name for m in world.missions]
        for j, m in enumerate(spec.eval.missions):
            if m not in have:
                raise WorldError(sweep.file, f"eval.missions[{j}]", f"{label} has no mission "
                                 f"{m!r} (it has {', '.join(have)})")
        evals.append(EvalWorld(label, name, world_to_dict(world), spec.eval.missions or
                               tuple(have)))
    evals_data = [[e.label, e.source, e.data, list(e.missions)] for e in evals]
    protocol = {"evals": evals_data, "cases": spec.eval.cases, "case_seed": spec.eval.seed}
    budget = ([f"train.episodes={spec.train.episodes}", "train.steps=null"]
              if spec.train.episodes else [f"train.steps={spec.train.steps}"]
              if spec.train.steps else [])
    out = []
    for v in sweep.variants():
        for seed in spec.seeds:
            sets = list(spec.set) + list(v.sets) + budget + [f"train.seed={seed}"]
            data, error = _resolve(base, v.profile, sets, v.name)
            settings = {"policy": "learned", "source": spec.world, **protocol,
                        "world": data if error is None else
                        {"profile": v.profile, "set": sets, "unresolved": True}}
            key = trial_key(settings)
            folder = f"{_folder_name(v.name)}-s{seed}-{key[:8]}"
            out.append(TrialSpec(key, folder, v.name, "learned", seed, data, spec.world,
                                 tuple(evals), spec.eval.cases, spec.eval.seed, error))
    for name in spec.eval.baselines:
        key = trial_key({"policy": name, **protocol})
        out.append(TrialSpec(key, f"{name}-{key[:8]}", name, name, None, None, spec.world,
                             tuple(evals), spec.eval.cases, spec.eval.seed))
    return out


def _folder_name(name: str) -> str:
    """A variant's name as a folder name: characters a file system may refuse become _, and a
    long grid name is cut (the folder's hash suffix keeps it unique)."""
    return re.sub(r"[^A-Za-z0-9._+=,-]", "_", name)[:100]


def _resolve(base: World, profile: str | None, sets: list[str], variant: str
             ) -> tuple[dict | None, str | None]:
    """(the resolved world as data, None), or (None, why the settings were refused)."""
    try:
        world = apply_preset(base, profile, sets) if profile else apply_overrides(base, sets)
    except WorldError as e:
        return None, f"variant {variant}: {e.key}: {e.message}" if e.key else str(e)
    return world_to_dict(world), None


# --------------------------------------------------------------------------- running
def run_sweep(sweep: Sweep, out_dir: str | Path, *, jobs: int | None = None,
              ray: str | None = None, retry_failed: bool = False,
              should_stop: Callable[[], bool] = lambda: False,
              progress: Callable[[Progress], None] | None = None) -> SweepResult:
    """Run every trial of ``sweep`` not yet finished in ``out_dir`` and write the tables.

    Finished trials (ok, or failed unless ``retry_failed``) are skipped. ``should_stop`` is
    polled while trials run: once it says yes no trial starts, running ones are dropped (the
    next run starts them again) and the finished ones are kept. One sweep writes a folder at
    a time (``lock``, as a run folder)."""
    if ray is not None:
        require_ray()
    specs = plan(sweep)
    out = Path(out_dir)
    folder = RunDir(out)
    try:
        (out / TRIALS).mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise RunDirError(f"{out}: cannot create the sweep folder ({e.strerror})") from e
    folder.lock()
    try:
        shutil.rmtree(out / WORK, ignore_errors=True)  # left by a sweep that was killed
        atomic_write_bytes(out / "sweep.yaml", Path(sweep.file).read_bytes())
        records = {}
        for spec in specs:
            rec = read_record(out, spec)
            if rec is not None and (rec["status"] == "ok" or not retry_failed):
                records[spec.key] = rec
        skipped = len(records)
        todo = [s for s in specs if s.key not in records]
        by_key = {s.key: s for s in todo}
        write_tables(out, sweep, specs, records)
        due = TablesDue(len(specs))
        ran = 0
        for outcome in run_trials(todo, jobs=jobs, ray=ray, should_stop=should_stop):
            if outcome.status == "interrupted":
                continue
            spec = by_key[outcome.key]
            records[spec.key] = write_trial(out, spec, outcome)
            ran += 1
            due.after_trial(lambda: write_tables(out, sweep, specs, records))
            if progress is not None:
                progress(Progress(len(records), len(specs), spec, records[spec.key]))
        rows, summary = write_tables(out, sweep, specs, records)
    finally:
        try:
            (out / WORK).rmdir()  # gone when empty; what a killed writer left stays for next time
        except OSError:
            pass
        folder.unlock()
    failed = sum(r["status"] == "failed" for r in records.values())
    unfinished = len(specs) - len(records)
    return SweepResult(out, len(specs), ran, skipped, failed, unfinished,
                       unfinished > 0 and should_stop(), rows, summary)


class TablesDue:
    """When the tables are rewritten after a trial: once 1/TABLES_MARKS of the ``total``
    trials have finished since the last time, or TABLES_EVERY_S seconds have passed (and
    ten times what the last rewrite took, so rewriting never takes more than a tenth of the
    sweep's time). By count that is at most TABLES_MARKS rewrites of O(n) rows each: O(n)
    work for n trials."""

    def __init__(self, total: int, clock: Callable[[], float] = time.monotonic):
        self.step = max(1, -(-total // TABLES_MARKS))  # ceil(total / TABLES_MARKS)
        self.clock = clock
        self.since, self.at, self.cost = 0, clock(), 0.0

    def after_trial(self, write: Callable[[], object]) -> bool:
        """Count a finished trial, and ``write()`` the tables if they are due; whether it
        did."""
        self.since += 1
        waited = self.clock() - self.at
        if self.since < self.step and waited < max(TABLES_EVERY_S, 10 * self.cost):
            return False
        started = self.clock()
        write()
        self.since, self.at = 0, self.clock()
        self.cost = self.at - started
        return True


# --------------------------------------------------------------------------- the files
def read_record(out: Path, spec: TrialSpec) -> dict | None:
    """The trial.json of ``spec``'s folder, if it is there and is this trial's."""
    path = out / TRIALS / spec.folder / RECORD
    try:
        rec = json.loads(read_run_file(path))  # a FIFO there is refused, not waited on
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as e:
        raise RunDirError(f"{path}: unreadable ({' '.join(str(e).split())[:200]}); remove "
                          "that trial folder to run the trial again") from None
    if not isinstance(rec, dict) or rec.get("key") != spec.key:
        raise RunDirError(f"{path}: holds another trial (its key differs); remove that "
                          "trial folder to run the trial again")
    return rec


def write_trial(out: Path, spec: TrialSpec, outcome: TrialOutcome) -> dict:
    """Write the trial's folder whole (beside, then renamed into place); its record."""
    record = {"key": spec.key, "folder": spec.folder, "variant": spec.variant,
              "policy": spec.policy, "seed": spec.seed, "status": outcome.status,
              "error": outcome.error, "rows": outcome.rows, "training": outcome.training,
              "timing": outcome.timing, "navrl_version": outcome.navrl_version}
    work = out / WORK / spec.folder
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    for name, data in outcome.files.items():
        atomic_write_bytes(work / name, data)
    atomic_write_text(work / RECORD, json.dumps(record, indent=2, allow_nan=False) + "\n")
    final = out / TRIALS / spec.folder
    if final.exists():  # a failed trial run again: the old folder goes once the new is in
        old = out / WORK / (spec.folder + ".old")
        os.replace(final, old)
        os.replace(work, final)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(work, final)
    return record


def sweep_rows(specs: list[TrialSpec], records: dict[str, dict]) -> list[dict]:
    """sweep.csv: the finished trials in sweep order, one row per eval world and mission."""
    rows = []
    for spec in specs:
        rec = records.get(spec.key)
        if rec is None:
            continue
        tr, timing = rec["training"], rec["timing"]
        common = {"trial": spec.key[:12], "kind": "train" if spec.policy == "learned"
                  else "baseline", "variant": spec.variant, "seed": spec.seed,
                  "status": rec["status"], "error": rec["error"], "cases": spec.cases,
                  "case_seed": spec.case_seed, "train_episodes": tr.get("episodes"),
                  "env_steps": tr.get("env_steps"), "train_slope": tr.get("trend_slope"),
                  "train_s": timing.get("train_s"), "eval_s": timing.get("eval_s")}
        evals = rec["rows"] or [{"world": e.label, "mission": m} for e in spec.evals
                                for m in e.missions]
        rows += [{**common, **r} for r in evals]
    return rows


def csv_text(rows: list[dict], fields: list[str]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n", extrasaction="ignore")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def write_tables(out: Path, sweep: Sweep, specs: list[TrialSpec], records: dict[str, dict]
                 ) -> tuple[list[dict], list[dict]]:
    """sweep.csv, summary.csv and summary.json from the finished trials; (rows, summary)."""
    rows = sweep_rows(specs, records)
    groups, doc = summarize_sweep(sweep, specs, records)
    atomic_write_text(out / "sweep.csv", csv_text(rows, CSV_FIELDS))
    atomic_write_text(out / "summary.csv", summary_csv(groups))
    atomic_write_text(out / "summary.json", json.dumps(doc, indent=2, allow_nan=False) + "\n")
    return rows, groups


__all__ = ["run_sweep", "plan", "SweepResult", "Progress", "trial_key", "read_record",
           "CSV_FIELDS", "TIMING_FIELDS"]

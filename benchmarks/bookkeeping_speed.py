"""Costs that could grow with a run's length: a checkpoint's metadata against the episodes,
and a sweep's bookkeeping against its trials. Each table has a ratio column against its
first row: flat (about 1) is bounded, the size ratio is linear.

Checkpoint metadata: a real ``Trainer`` on the tiny world with 8 worlds whose record of the
episodes logged is set to what a run of N episodes has (the first N - 1,000 logged, then
1,000 more ended in random order over the 8 worlds, so up to 8 are under way), saved with
``save_checkpoint``: the metadata's bytes as written, beside the bytes format 3 took (a list
of every episode number, measured as JSON), and the time one save takes.

Sweep bookkeeping: ``run_sweep`` over a grid of N variants x 1 seed, each trial replaced by an
instant outcome, so what is timed is the planning, the trial records and the tables; per
trial, with the tables on their schedule (every 1/20 of the trials or 30 s) and, up to
``--every-trial-up-to`` trials, rewritten after every trial (what the schedule replaces).

    python benchmarks/bookkeeping_speed.py
    python benchmarks/bookkeeping_speed.py --episodes 1000,100000,10000000 --trials 100,400
"""

from __future__ import annotations

import argparse
import json
import random
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from navrl.engine.reward import TERMS
from navrl.run import sweep as sweep_module
from navrl.run.ranges import Ranges
from navrl.run.sweepfile import load_sweep
from navrl.run.train import Trainer
from navrl.run.trial import TrialOutcome
from navrl.world.bundled import world_path
from navrl.world.loader import apply_overrides, load_world

WORLDS = 8


def logged_after(n: int, rng: random.Random) -> Ranges:
    """The episodes a run with WORLDS worlds has logged after N episodes started."""
    tail = min(n, 1000)
    got = Ranges([(1, n - tail)]) if n > tail else Ranges()
    running, nxt = list(range(n - tail + 1, n - tail + 1 + WORLDS)), n - tail + 1 + WORLDS
    while nxt <= n + 1:
        got.add(running.pop(rng.randrange(len(running))))
        running.append(nxt)
        nxt += 1
    return got


def checkpoint_row(n: int, folder: Path) -> dict:
    world = apply_overrides(load_world(world_path("tiny")),
                            [f"train.worlds={WORLDS}", "train.episodes=10000000"])
    trainer = Trainer(world, folder)
    trainer.logged = logged_after(n, random.Random(n))
    start = time.perf_counter()
    trainer.save_checkpoint(0.0, [])
    save_s = time.perf_counter() - start
    trainer.dir.unlock()
    with np.load(folder / "checkpoint.npz", allow_pickle=False) as z:
        meta = z["meta"].tobytes()
    format3 = len(json.dumps(list(trainer.logged)))
    return {"episodes": n, "meta_bytes": len(meta), "format3_list_bytes": format3,
            "runs": len(trainer.logged.runs()), "save_ms": 1e3 * save_s}


def instant_outcome(spec) -> TrialOutcome:
    rows = [{"world": e.label, "mission": m, "cases": spec.cases, "success_rate": 0.5,
             "collision_rate": 0.25, "timeout_rate": 0.25, "success_count": 2,
             "collision_count": 1, "timeout_count": 1, "spl": 0.4, "path_over_optimal": 1.2,
             "mean_waypoints_reached": 1.0, "mean_waypoints_total": 2.0}
            for e in spec.evals for m in e.missions]
    training = {"episodes": 8, "env_steps": 400, "trend_slope": 0.1,
                "trend_slope_by_mission": {}, "success_rate": 0.5, "collision_rate": 0.25,
                "mean_total_reward": 1.0, "mean_terms": {t: 0.0 for t in TERMS}}
    return TrialOutcome(spec.key, "ok", rows=rows, training=training,
                        timing={"train_s": 0.1, "eval_s": 0.1})


def sweep_seconds(n: int, folder: Path, every_trial: bool) -> float:
    data = {"world": str(world_path("tiny")), "seeds": [0],
            "grid": {"agent.lr": [round(0.001 * (i + 1), 6) for i in range(n)]},
            "train": {"episodes": 8}, "eval": {"cases": 4, "seed": 7}}
    (folder / "sweep.yaml").write_text(yaml.safe_dump(data))
    marks = sweep_module.TABLES_MARKS
    sweep_module.run_trials = lambda specs, **kw: (instant_outcome(s) for s in specs)
    sweep_module.TABLES_MARKS = 10**12 if every_trial else marks
    try:
        start = time.perf_counter()
        sweep_module.run_sweep(load_sweep(folder / "sweep.yaml"), folder / "out")
        return time.perf_counter() - start
    finally:
        sweep_module.TABLES_MARKS = marks


def ints(text: str) -> list[int]:
    return [int(x) for x in text.split(",")]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=ints, default=[1_000, 10_000, 100_000, 1_000_000,
                                                      10_000_000])
    ap.add_argument("--trials", type=ints, default=[100, 400, 1600])
    ap.add_argument("--every-trial-up-to", type=int, default=400)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        print(f"checkpoint metadata ({WORLDS} worlds)")
        print(f"{'episodes':>10} {'meta bytes':>11} {'x first':>8} {'runs':>5} "
              f"{'format 3 list':>14} {'x first':>8} {'save ms':>8}")
        first = None
        for i, n in enumerate(args.episodes):
            r = checkpoint_row(n, Path(tmp) / f"ck{i}")
            first = first or r
            print(f"{n:>10,} {r['meta_bytes']:>11,} {r['meta_bytes'] / first['meta_bytes']:>8.2f} "
                  f"{r['runs']:>5} {r['format3_list_bytes']:>14,} "
                  f"{r['format3_list_bytes'] / first['format3_list_bytes']:>8.1f} "
                  f"{r['save_ms']:>8.1f}")
        print("\nsweep bookkeeping (instant trials)")
        print(f"{'trials':>7} {'ms/trial':>9} {'x first':>8} {'every trial: ms/trial':>22} "
              f"{'x first':>8}")
        sweep_seconds(10, _fresh(Path(tmp) / "warm-up"), False)  # imports, caches
        base = base_every = None
        for i, n in enumerate(args.trials):
            per = 1e3 * sweep_seconds(n, _fresh(Path(tmp) / f"sw{i}"), False) / n
            base = base or per
            line = f"{n:>7,} {per:>9.2f} {per / base:>8.2f}"
            if n <= args.every_trial_up_to:
                every = 1e3 * sweep_seconds(n, _fresh(Path(tmp) / f"se{i}"), True) / n
                base_every = base_every or every
                line += f" {every:>22.2f} {every / base_every:>8.2f}"
            print(line, flush=True)
    sys.stdout.flush()


def _fresh(path: Path) -> Path:
    path.mkdir(parents=True)
    return path


if __name__ == "__main__":
    main()

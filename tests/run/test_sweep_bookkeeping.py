"""A sweep's bookkeeping is linear in its trials: the tables are rewritten at most
TABLES_MARKS times by count (not after every trial), and each rewrite visits every trial a
bounded number of times. Counted, not timed: the trials' specs are visited through a list
that counts, and the trials themselves are replaced by instant outcomes."""

from __future__ import annotations

import pytest
import yaml
from support import WORLDS

from navrl.engine.reward import TERMS
from navrl.run import sweep as sweep_module
from navrl.run.sweep import TABLES_MARKS, TablesDue, run_sweep
from navrl.run.sweepfile import load_sweep
from navrl.run.trial import TrialOutcome


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


@pytest.mark.parametrize("total", [1, 7, TABLES_MARKS, TABLES_MARKS + 1, 250, 10_000])
def test_tables_are_due_every_trial_in_small_sweeps_and_at_most_marks_times_in_large(total):
    due = TablesDue(total, Clock())
    writes = []
    for _ in range(total):
        due.after_trial(lambda: writes.append(1))
    # ceil(total / marks) trials between rewrites: every trial up to TABLES_MARKS trials
    assert len(writes) == total // -(-total // TABLES_MARKS) <= TABLES_MARKS
    assert total > TABLES_MARKS or len(writes) == total


def test_tables_are_due_once_the_interval_has_passed_whatever_the_count():
    clock = Clock()
    due = TablesDue(10_000, clock)  # by count: every 500th trial
    assert not any(due.after_trial(lambda: None) for _ in range(5))
    clock.t += sweep_module.TABLES_EVERY_S
    assert due.after_trial(lambda: None) and not due.after_trial(lambda: None)


def test_a_slow_rewrite_waits_ten_times_its_cost():
    clock = Clock()
    due = TablesDue(10_000, clock)
    cost = 2 * sweep_module.TABLES_EVERY_S  # a rewrite taking longer than the interval

    def slow_write() -> None:
        clock.t += cost

    clock.t += sweep_module.TABLES_EVERY_S
    assert due.after_trial(slow_write)
    clock.t += 9 * cost
    assert not due.after_trial(slow_write)
    clock.t += cost
    assert due.after_trial(slow_write)


class CountingList(list):
    """A list that counts the elements its iterations hand out."""

    visits = 0

    def __iter__(self):
        for item in super().__iter__():
            CountingList.visits += 1
            yield item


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


def visits_for(tmp_path, monkeypatch, n: int) -> int:
    data = {"world": str(WORLDS / "tiny.yaml"), "seeds": [0],
            "grid": {"agent.lr": [round(0.001 * (i + 1), 6) for i in range(n)]},
            "train": {"episodes": 8}, "eval": {"cases": 4, "seed": 7}}
    path = tmp_path / f"sweep{n}.yaml"
    path.write_text(yaml.safe_dump(data))
    real_plan = sweep_module.plan
    monkeypatch.setattr(sweep_module, "plan", lambda s: CountingList(real_plan(s)))
    monkeypatch.setattr(sweep_module, "run_trials",
                        lambda specs, **kw: (instant_outcome(s) for s in specs))
    monkeypatch.setattr(sweep_module, "TABLES_EVERY_S", float("inf"))  # by count alone
    CountingList.visits = 0
    result = run_sweep(load_sweep(path), tmp_path / f"out{n}")
    assert result.ran == n and result.failed == 0
    return CountingList.visits


@pytest.mark.slow
def test_the_bookkeeping_of_n_trials_visits_them_o_n_times(tmp_path, monkeypatch):
    small, large = 5 * TABLES_MARKS, 20 * TABLES_MARKS
    a = visits_for(tmp_path, monkeypatch, small)
    b = visits_for(tmp_path, monkeypatch, large)
    # linear: four times the trials, four times the visits (both sweeps rewrite their tables
    # TABLES_MARKS + 2 times); one rewrite per trial would make it 16 times, and a pass over
    # every trial per variant (each trial here is a variant of its own) 64 times
    assert b / a <= 4 * 1.1, (a, b)


def test_on_ray_each_wait_looks_at_a_window_not_at_every_trial(monkeypatch):
    """A fake Ray (the real one starts a runtime): 200 trials on a 3-CPU cluster are all
    yielded, in flight at most two per CPU at once, so each wait costs the window."""
    import sys
    import types

    from navrl.run import backends
    from navrl.run.trial import TrialOutcome

    widest = []
    fake = types.ModuleType("ray")
    fake.is_initialized = lambda: True
    fake.cluster_resources = lambda: {"CPU": 3.0}
    fake.cancel = lambda ref: None
    fake.exceptions = types.SimpleNamespace(RayError=RuntimeError)

    class Ref:
        def __init__(self, spec):
            self.spec = spec

    def remote(**options):
        return lambda fn: types.SimpleNamespace(remote=Ref)

    def wait(refs, num_returns, timeout):
        widest.append(len(refs))
        return refs[:num_returns], refs[num_returns:]

    fake.remote = remote
    fake.wait = wait
    fake.get = lambda ref: TrialOutcome(ref.spec.key, "ok")
    monkeypatch.setitem(sys.modules, "ray", fake)
    specs = [types.SimpleNamespace(key=f"t{i}") for i in range(200)]
    got = [o.key for o in backends.run_trials(specs, ray="auto")]
    assert sorted(got) == sorted(s.key for s in specs)
    assert max(widest) == 6 and len(widest) == 200

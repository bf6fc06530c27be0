"""Evaluation in slabs over forked processes (navrl.run.caseslabs): every record of every case
equal to one process's CaseRun, handed on in case order, whatever the slabs; stopping and a
failing worker end the run with no worker left."""

from __future__ import annotations

import json
import multiprocessing
from dataclasses import fields

import numpy as np
import pytest
from support import make_world

from navrl.agent.registry import make_policy
from navrl.engine.env import Episodes
from navrl.engine.shards import WorkerError, can_fork
from navrl.run import caseslabs
from navrl.run.caseslabs import SlabRun, slab_bounds
from navrl.run.cases import EvalStopped
from navrl.run.evaluate import csv_text, evaluate

pytestmark = pytest.mark.skipif(not can_fork(), reason="slabs in workers need fork")


def same_records(a: Episodes, b: Episodes) -> None:
    """Every field but ``rows``, the world a case ran in, which depends on B by design."""
    for f in fields(Episodes):
        if f.name == "rows":
            continue
        if f.name == "terms":
            for t in a.terms:
                np.testing.assert_array_equal(a.terms[t], b.terms[t], err_msg=t)
        else:
            np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name),
                                          err_msg=f.name)


@pytest.mark.parametrize("episodes, processes", [(100, 7), (5000, 3), (12345, 2), (99, 2),
                                                 (1, 4), (50, 1)])
def test_slabs_are_consecutive_cover_the_cases_and_differ_by_at_most_one(episodes, processes):
    bounds = slab_bounds(episodes, processes)
    assert bounds[0][0] == 0 and bounds[-1][1] == episodes
    assert all(hi == lo for (_, hi), (lo, _) in zip(bounds, bounds[1:]))
    sizes = [hi - lo for lo, hi in bounds]
    assert max(sizes) - min(sizes) <= 1 and max(sizes) <= caseslabs.SLAB
    # as many slabs as processes where each keeps MIN_SLAB cases, else as few as SLAB allows
    want = max(-(-episodes // caseslabs.SLAB), min(processes, episodes // caseslabs.MIN_SLAB), 1)
    assert len(bounds) == want


@pytest.mark.parametrize("policy, mission, processes", [("random", None, 2),
                                                        ("potential-field", "A", 3),
                                                        ("goal", "B", 2)])
def test_records_in_slabs_are_the_records_of_one_process(monkeypatch, policy, mission,
                                                         processes):
    """Small slabs (10 cases, at most 4 at a time per process) so that workers and this
    process each run several, finishing out of order; the records and the CSV equal one
    CaseRun's over all cases at another number of worlds."""
    monkeypatch.setattr(caseslabs, "SLAB", 10)
    monkeypatch.setattr(caseslabs, "MIN_SLAB", 10)
    world = make_world({"episode.step_cap": 60, "train.schedule": [
        {"from_episode": 1, "mission": "A"}, {"from_episode": 30, "mission": "B"}]})
    pol = make_policy(policy, world, None)
    one = evaluate(world, pol, 73, seed=5, worlds=16, mission=mission)
    many = evaluate(world, pol, 73, seed=5, worlds=4, mission=mission, processes=processes)
    same_records(one.records, many.records)
    assert csv_text([one]) == csv_text([many])
    assert multiprocessing.active_children() == []


def test_cases_are_handed_on_in_order_and_progress_reaches_the_total(monkeypatch):
    monkeypatch.setattr(caseslabs, "SLAB", 7)
    monkeypatch.setattr(caseslabs, "MIN_SLAB", 7)
    world = make_world({"episode.step_cap": 30})
    run = SlabRun(world, make_policy("random", world, None), 60, 2, 3, "B", processes=2)
    handed, seen = [], []
    run.run(lambda r: handed.append(r.episode.copy()), lambda d, n: seen.append((d, n)))
    np.testing.assert_array_equal(np.concatenate(handed), np.arange(60))
    assert all(np.array_equal(h, np.arange(h[0], h[0] + len(h))) for h in handed)
    assert seen[-1] == (60, 60) and all(n == 60 and 0 <= d <= 60 for d, n in seen)
    assert [d for d, _ in seen] == sorted(d for d, _ in seen)
    assert run.env_steps >= 60  # every case took a step at least, in whichever process


def test_a_stopped_run_raises_and_leaves_no_worker(monkeypatch):
    monkeypatch.setattr(caseslabs, "SLAB", 20)
    monkeypatch.setattr(caseslabs, "MIN_SLAB", 20)
    world = make_world({"episode.step_cap": 200})
    run = SlabRun(world, make_policy("goal", world, None), 200, 0, 8, "A", processes=2)
    calls = [0]

    def stop() -> bool:
        calls[0] += 1
        return calls[0] > 5

    with pytest.raises(EvalStopped):
        run.run(lambda r: None, None, stop)
    assert multiprocessing.active_children() == []


class FailsOnCase:
    """The goal policy, raising where case ``bad`` is stepped."""

    name = "fails"

    def __init__(self, bad: int):
        self.bad = bad

    def __call__(self, env):
        if (env.episode[env.active] == self.bad).any():
            raise ValueError(f"case {self.bad}")
        return np.zeros(env.num_worlds, np.int64)


def test_a_worker_that_raises_is_a_worker_error_naming_its_cause(monkeypatch):
    monkeypatch.setattr(caseslabs, "SLAB", 10)
    monkeypatch.setattr(caseslabs, "MIN_SLAB", 10)
    world = make_world({"episode.step_cap": 20})
    # slab 0 (cases 0-9) goes to the worker, this process takes slab 1 first
    run = SlabRun(world, FailsOnCase(3), 40, 0, 4, "A", processes=2)
    with pytest.raises(WorkerError, match="case 3"):
        run.run(lambda r: None)
    assert multiprocessing.active_children() == []


def test_navrl_eval_in_two_processes_writes_the_csv_and_json_of_one(tmp_path, capsys):
    """The CLI's stream (summary and CSV as cases come) over slabs: the bytes of one process,
    but for the wall time."""
    from support import run_navrl

    out = {}
    for p in (1, 2):
        csv_path = tmp_path / f"p{p}.csv"
        code, stdout, _ = run_navrl(["eval", "tiny", "--policy", "random", "--policy", "goal",
                                     "--episodes", "240", "--worlds", "32", "--seed", "3",
                                     "--processes", str(p), "--json", "--csv",
                                     str(csv_path)], capsys)
        assert code == 0
        summaries = [json.loads(line) for line in stdout.splitlines()]
        for s in summaries:
            s.pop("elapsed_s")
        out[p] = (csv_path.read_bytes(), summaries)
    assert out[1] == out[2]
    assert len(out[1][0].splitlines()) == 1 + 2 * 240


def test_processes_whose_worlds_would_not_fit_in_memory_together(monkeypatch, capsys):
    """100 worlds fit, 2 x 100 do not: by default the cases run in one process; asked for two,
    a line naming --processes, exit 2."""
    from support import run_navrl

    from navrl.engine import footprint
    from navrl.run import evaluate as evaluate_module

    per_world = 2**20
    monkeypatch.setattr(footprint, "bytes_per_world", lambda world, probe=0: per_world)
    monkeypatch.setattr(footprint, "available_bytes",
                        lambda: int(150 * per_world / footprint.HEADROOM))
    made = []

    class Spy(SlabRun):
        def __init__(self, *args, **kwargs):
            made.append(args)
            super().__init__(*args, **kwargs)

    monkeypatch.setattr(evaluate_module, "SlabRun", Spy)
    argv = ["eval", "tiny", "--policy", "goal", "--episodes", "400", "--worlds", "100",
            "--set", "episode.step_cap=5"]
    code, _, err = run_navrl(argv, capsys)
    assert code == 0 and made == [], err
    code, _, err = run_navrl(argv + ["--processes", "2"], capsys)
    assert code == 2 and made == []
    assert len(err.strip().splitlines()) == 1 and "--processes 2" in err, err
    monkeypatch.setattr(footprint, "available_bytes",
                        lambda: int(250 * per_world / footprint.HEADROOM))
    code, _, err = run_navrl(argv + ["--processes", "2"], capsys)
    assert code == 0 and len(made) == 1, err  # 2 x 100 fit in 250

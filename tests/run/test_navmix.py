"""The navigator's groups of worlds dealt out to forked workers (run/navmix.py): a run in two
or three processes writes the bytes of a run in one, also when its swapped groups move between
processes and when it is stopped in one number of processes and resumed in another."""

from __future__ import annotations

import numpy as np
import pytest
from support import StopAfter, make_world, run_files

from navrl.engine.shards import WorkerError, can_fork
from navrl.run import navmix
from navrl.run.navmix import Mix
from navrl.run.navtrain import NavTrainer
from navrl.world.profiles import apply_preset

pytestmark = pytest.mark.skipif(not can_fork(), reason="workers are forked")

ROOM = {"arena": {"width": 10, "height": 10},
        "dynamic": {"random": {"count": 4, "speed": [0.15, 0.3]}},
        "robot": {"start": {"x": 1.5, "y": 1.5, "heading_deg": 45}},
        "missions": {"hop": [[8.5, 8.5], [1.5, 8.5]]}}
# 4 groups of 6 worlds (24 env steps a batched step); a world swapped every 10 steps, the
# replay grid full after 40, validations (in line) from 480 env steps on, a checkpoint every 960
SETTINGS = ["train.steps=1920", "navigator.replay_steps=40", "navigator.slot_worlds=6",
            "navigator.slots_own=1", "navigator.slots_room=1", "navigator.slots_generated=2",
            "navigator.swap_every=10", "agent.hidden=32", "agent.batch_size=32",
            "agent.learning_starts=240", "navigator.validate_from=0",
            "train.validate_every=480", "train.validate_cases=4",
            "train.checkpoint_every_steps=960"]


def _world():
    return apply_preset(make_world({}, base=ROOM), "navigator", SETTINGS)


@pytest.fixture(scope="module")
def one_process(tmp_path_factory):
    out = tmp_path_factory.mktemp("one") / "run"
    result = NavTrainer(_world(), out, processes=1).run()
    assert not result.interrupted and result.env_steps == 1920
    return run_files(out)


def _moving(monkeypatch) -> None:
    """Groups change hands often: every group made for a swap goes to the next process, and
    every 7 steps one group (each in turn) moves on to the next process with its state."""
    monkeypatch.setattr(Mix, "_least_loaded", lambda self, i: (self.where[i] + 1) % self.processes)
    monkeypatch.setattr(navmix, "REBALANCE_EVERY", 7)

    def rotate(self) -> None:
        i = self.steps // 7 % len(self)
        self._move(i, (self.where[i] + 1) % self.processes)

    monkeypatch.setattr(Mix, "_rebalance", rotate)


@pytest.mark.slow
@pytest.mark.parametrize("processes,moving", [(2, False), (2, True), (3, True)])
def test_a_run_split_over_processes_writes_the_bytes_of_one_process(
        tmp_path, monkeypatch, one_process, processes, moving):
    if moving:
        _moving(monkeypatch)
    out = tmp_path / "run"
    trainer = NavTrainer(_world(), out, processes=processes)
    first = list(trainer.mix.where)
    assert first == [i % processes for i in range(4)] and trainer.mix.workers
    result = trainer.run()
    assert not result.interrupted and trainer.swaps == 1920 // 24 // 10
    if moving:
        assert trainer.mix.where != first  # the run did hand groups over
    assert not trainer.mix.workers  # ended with the run
    files = run_files(out)
    assert files.keys() == one_process.keys() >= {"weights.npz", "best.npz", "validation.csv",
                                                  "progress.csv"}
    for name in one_process:
        assert files[name] == one_process[name], name


@pytest.mark.slow
@pytest.mark.parametrize("before,after", [(2, 1), (1, 2)])
def test_a_run_stopped_in_one_number_of_processes_resumes_in_another(
        tmp_path, monkeypatch, one_process, before, after):
    _moving(monkeypatch)
    out = tmp_path / "run"
    stopped = NavTrainer(_world(), out, processes=before, should_stop=StopAfter(47)).run()
    assert stopped.interrupted and (out / "checkpoint.npz").exists()
    resumed = NavTrainer(_world(), out, resume=True, processes=after).run()
    assert not resumed.interrupted
    files = run_files(out)
    for name in one_process:
        assert files[name] == one_process[name], name


def _mix(processes: int) -> tuple[NavTrainer, Mix]:
    world = apply_preset(make_world({}, base=ROOM), "navigator",
                         SETTINGS + ["navigator.slot_worlds=2"])
    import tempfile
    from pathlib import Path

    trainer = NavTrainer(world, Path(tempfile.mkdtemp()) / "run", processes=processes)
    return trainer, trainer.mix


def test_a_group_made_for_a_swap_goes_to_the_least_loaded_process():
    trainer, mix = _mix(2)
    try:
        assert mix.where == [0, 1, 0, 1]
        mix.cost = [1.0, 1.0, 5.0, 1.0]  # process 0: 6 s, process 1: 2 s
        mix.rebuild(1, trainer._new_spec("room"), move=True)  # 1's own 1 s aside: 6 against 1
        assert mix.where == [0, 1, 0, 1]
        mix.cost = [4.0, 1.0, 1.0, 1.0]
        mix.rebuild(2, trainer._new_spec("generated"), move=True)  # 4 s against 2 s
        assert mix.where == [0, 1, 1, 1] and mix.groups[2] is None
        mix.rebuild(3, trainer._new_spec("generated"), move=False)  # kept where it is
        assert mix.where == [0, 1, 1, 1]
        # the moved group is the worker's: its view comes from there, as a local one would
        views = mix.look(teach=True)
        assert [v.obs.shape for v in views] == [(2, views[0].obs.shape[1])] * 4
        assert all(v.teacher is not None for v in views)
    finally:
        trainer._close()


def test_the_busiest_process_hands_the_group_that_best_evens_the_loads_to_the_idlest():
    trainer, mix = _mix(2)
    try:
        assert mix.where == [0, 1, 0, 1]
        mix.cost = [1.0, 1.0, 1.0, 1.2]  # 2.0 against 2.2: no move shortens 2.2 by 10 %
        mix._rebalance()
        assert mix.where == [0, 1, 0, 1]
        mix.cost = [1.0, 3.0, 1.0, 1.0]  # 2 against 4: moving group 3 makes 3 against 3
        before = mix.state_dicts()
        mix._rebalance()
        assert mix.where == [0, 1, 0, 0] and mix.groups[3] is not None
        after = mix.state_dicts()  # handed over whole: the state it had
        for name, a in before[3].items():
            assert np.array_equal(after[3][name], a, equal_nan=True), name
    finally:
        trainer._close()


def test_a_failing_group_worker_is_an_error_naming_it_and_stays_up():
    trainer, mix = _mix(2)
    try:
        with pytest.raises(WorkerError, match="a navigator group worker failed"):
            mix.workers[0].call("views", [99], False)  # no group 99
        before = mix.look(teach=False)
        out = mix.step([np.zeros(2, np.int64)] * 4, teach=False)
        assert len(out) == 4 and all(o.reward.shape == (2,) for o in out)
        assert len(before) == 4
        mix.workers[0].proc.kill()
        mix.workers[0].proc.join()
        with pytest.raises(WorkerError, match="a navigator group worker ended"):
            mix.step([np.zeros(2, np.int64)] * 4, teach=False)
    finally:
        trainer._close()


def test_more_processes_than_groups_are_refused_by_the_run(tmp_path):
    from navrl.errors import NavrlError

    with pytest.raises(NavrlError, match="--sim-processes 5 for a mix of 4 groups"):
        NavTrainer(_world(), tmp_path / "run", processes=5)
    assert not (tmp_path / "run").exists()  # the refused run leaves nothing behind

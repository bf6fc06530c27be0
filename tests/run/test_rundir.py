"""The run folder: one writer at a time, --force that loses nothing until the new run can be
resumed, --resume from the folder's own settings, checkpoints that belong to their run."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import pytest
from support import WORLDS, run_navrl, small_room

from navrl.errors import RunDirError
from navrl.run.rundir import LOCK, REPLACED, RunDir, next_free_dir
from navrl.run.train import Trainer



def tiny(**over):
    return small_room(**over)


def test_a_second_writer_is_refused_naming_the_holder(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    first = RunDir(out)
    first.lock()  # as a run in another process would: a second opening of the lock is refused
    try:
        assert (out / LOCK).read_text() == f"{os.getpid()}\n"
        with pytest.raises(RunDirError) as info:
            Trainer(tiny(), out, force=True)
        assert f"pid {os.getpid()}" in str(info.value)
        with pytest.raises(RunDirError, match=f"pid {os.getpid()}"):
            Trainer(tiny(), out, resume=True)
    finally:
        first.unlock()
    assert not (out / LOCK).exists()


def test_a_lock_left_by_a_dead_process_is_taken_over_and_released_at_the_end(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (out / LOCK).write_text(f"{dead.pid}\n")
    Trainer(tiny(), out).run()
    assert (out / "weights.npz").is_file() and not (out / LOCK).exists()


def test_folders_picked_for_runs_without_out_are_claimed_one_each(tmp_path):
    base = tmp_path / "runs" / "a"
    picked = [next_free_dir(base) for _ in range(3)]
    assert picked == [base, tmp_path / "runs" / "a-2", tmp_path / "runs" / "a-3"]
    assert all(p.is_dir() for p in picked)


@pytest.mark.slow
def test_force_keeps_the_previous_run_until_the_new_one_has_a_checkpoint(tmp_path,
                                                                       monkeypatch):
    out = tmp_path / "run"
    Trainer(tiny(), out).run()
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def no_space(*args, **kwargs):
        raise OSError(28, "No space left on device")

    # the new run fails writing its first checkpoint: the old run is back, byte for byte
    monkeypatch.setattr(RunDir, "save_checkpoint", no_space)
    with pytest.raises(OSError):
        Trainer(tiny(**{"train.seed": 5}), out, force=True).run()
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    monkeypatch.undo()
    # and a forced run that succeeds leaves nothing of the old one behind
    Trainer(tiny(**{"train.seed": 5}), out, force=True).run()
    assert not (out / REPLACED).exists()
    assert (out / "weights.npz").read_bytes() != before["weights.npz"]


def test_a_checkpoint_from_another_run_is_refused(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for out, seed in ((a, 0), (b, 1)):
        Trainer(tiny(**{"train.seed": seed}), out, should_stop=lambda: True).run()
    shutil.copy(b / "checkpoint.npz", a / "checkpoint.npz")
    with pytest.raises(RunDirError, match="belongs to another run"):
        Trainer(tiny(), a, resume=True)


@pytest.mark.slow
def test_resume_takes_the_settings_from_the_folder_and_names_a_differing_one(tmp_path,
                                                                         capsys):
    out = tmp_path / "run"
    world = str(WORLDS / "tiny.yaml")
    code, _, err = run_navrl(["train", world, "--episodes", "6", "--seed", "2", "--out",
                              str(out), "--checkpoint-every", "2", "-q"], capsys)
    assert code == 0, err
    (out / "weights.npz").unlink()
    code, _, err = run_navrl(["train", "--out", str(out), "--resume", "--seed", "3", "-q"],
                             capsys)
    assert code == 2 and "train.seed" in err and err.count("\n") == 1
    # WORLD given again sets nothing: the world file says 100 episodes, the run's 6 stand
    code, _, err = run_navrl(["train", world, "--out", str(out), "--resume", "-q"], capsys)
    assert code == 0, err
    assert sum(1 for _ in (out / "episodes.csv").open()) == 1 + 6


@pytest.mark.slow
@pytest.mark.skipif(not os.path.exists("/proc/self/maps"), reason="reads /proc/PID/maps")
def test_ctrl_c_during_start_up_exits_130_without_a_traceback(tmp_path):
    import signal
    import time

    proc = subprocess.Popen([sys.executable, "-m", "navrl.cli", "train",
                             str(WORLDS / "a.yaml"), "--out", str(tmp_path / "r"), "-q"],
                            stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    # Python's own start-up (before any navrl code runs) is not ours to quieten: wait until
    # NumPy's extension is mapped, which navrl.cli imports after installing its handler, so
    # the signal lands inside the module loads (or, on a fast machine, just after them).
    maps = f"/proc/{proc.pid}/maps"
    while proc.poll() is None:
        with open(maps) as f:
            if "_multiarray_umath" in f.read():
                break
        time.sleep(0.005)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "Traceback" not in err

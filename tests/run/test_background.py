"""The background worker against the same calls made in line: results in submission order, a
job's error and the worker's death reported, and a navigator run whose validations ran in the
background writing the bytes of one that ran them in line."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
from support import make_world, run_files

from navrl.run.background import Background, BackgroundError, BackgroundStopped, InLine


def _slow_square(x: float) -> float:
    # a job that takes long enough for later submissions to queue behind it
    s = 0.0
    for i in range(200_000):
        s += math.sin(i)
    return x * x + 0.0 * s


def _fail(message: str) -> None:
    raise ValueError(message)


def _die() -> None:
    os._exit(3)


def test_results_come_in_submission_order_like_in_line():
    jobs = [3.0, 1.0, 2.0, 5.0]
    with Background() as bg, InLine() as line:
        for x in jobs:
            bg.submit(_slow_square, x)
            line.submit(_slow_square, x)
        assert bg.pending == len(jobs)
        got = bg.done() + bg.wait()
        assert got == line.wait() == [x * x for x in jobs]
        assert bg.pending == 0


def test_the_worker_leaves_ctrl_c_and_sigterm_to_the_run():
    import signal

    signals = (signal.SIGINT, signal.SIGTERM)
    ours = [signal.getsignal(sig) for sig in signals]
    with Background() as bg:
        for sig in signals:
            bg.submit(signal.getsignal, sig)
        assert bg.wait() == [signal.SIG_IGN, signal.SIG_IGN]
    assert [signal.getsignal(sig) for sig in signals] == ours  # restored after the start


def _niceness() -> int:
    return os.nice(0)


def test_the_worker_yields_the_cores_to_the_run():
    """The run waits on its own processes every step and on the worker only at the end: the
    worker runs NICE steps nicer than the run (19, the kernel's most, at most)."""
    from navrl.run import background

    with Background() as bg:
        bg.submit(_niceness)
        assert bg.wait() == [min(19, os.nice(0) + background.NICE)]
    assert background.NICE > 0


def test_a_failing_job_raises_with_its_traceback_and_the_worker_goes_on():
    with Background() as bg:
        bg.submit(_fail, "no such room")
        bg.submit(_slow_square, 4.0)
        with pytest.raises(BackgroundError, match="ValueError: no such room"):
            bg.wait()
        assert bg.wait() == [16.0]


def test_a_dead_worker_is_reported_not_waited_for():
    with Background() as bg:
        bg.submit(_die)
        with pytest.raises(BackgroundError, match="exit code 3"):
            bg.wait()


def test_a_stop_abandons_the_pending_results():
    with Background() as bg:
        bg.submit(_slow_square, 2.0)
        with pytest.raises(BackgroundStopped):
            bg.wait(lambda: True)
        bg.kill()
        assert bg.proc is None and bg.pending == 0


KILL_WITH_A_JOB_IN_THE_PIPE = """
import time
import numpy as np
from navrl.run.background import Background

if __name__ == "__main__":
    bg = Background()
    bg.submit(time.sleep, 3.0)
    bg.submit(np.sum, np.ones(2_000_000))  # 16 MB, more than a pipe holds, behind a busy worker
    time.sleep(1.0)
    bg.kill()
    print("killed")
"""


def test_a_killed_worker_with_a_job_still_in_the_pipe_lets_the_run_exit(tmp_path):
    # the queue's feeder thread would wait at exit for a reader that is gone; the timeout
    # only turns such a hang into a failure (the script exits within seconds)
    import subprocess
    import sys

    script = tmp_path / "kill.py"
    script.write_text(KILL_WITH_A_JOB_IN_THE_PIPE)
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0 and done.stdout.strip() == "killed", done.stderr


NAV_ROOM = {"arena": {"width": 10, "height": 10},
            "dynamic": {"random": {"count": 4, "speed": [0.15, 0.3]}},
            "robot": {"start": {"x": 1.5, "y": 1.5, "heading_deg": 45}},
            "missions": {"hop": [[8.5, 8.5], [1.5, 8.5]]}}


@pytest.mark.slow
def test_a_navigator_run_validating_in_the_background_writes_the_bytes_of_one_in_line(
        tmp_path):
    from navrl.run.navtrain import NavTrainer
    from navrl.world.profiles import apply_preset

    world = apply_preset(make_world({}, base=NAV_ROOM), "navigator", [
        "train.steps=3000", "navigator.slot_worlds=8", "navigator.slots_generated=1",
        "navigator.slots_room=0", "agent.hidden=32", "agent.batch_size=32",
        "agent.updates_per_step=1", "agent.learning_starts=500", "navigator.validate_from=0",
        "train.validate_every=600", "train.validate_cases=6"])
    files = {}
    for background in (False, True):
        out = tmp_path / str(background)
        result = NavTrainer(world, out, background=background).run()
        assert not result.interrupted
        files[background] = run_files(out)
    assert files[True].keys() == files[False].keys() >= {"best.npz", "validation.csv"}
    assert files[False]["validation.csv"].count(b"\n") == 1 + 5  # a row per validation
    for name in files[False]:
        assert files[True][name] == files[False][name], name


@pytest.mark.slow
def test_a_navigator_run_stopped_with_a_validation_pending_ends_without_its_worker(tmp_path):
    """It ends without waiting for that validation: its checkpoint holds the validation's
    network, which a resumed run validates first."""
    from navrl.run.navtrain import NavTrainer
    from navrl.world.profiles import apply_preset

    world = apply_preset(make_world({}, base=NAV_ROOM), "navigator", [
        "train.steps=3000", "navigator.slot_worlds=8", "navigator.slots_generated=0",
        "navigator.slots_room=0", "agent.hidden=32", "agent.batch_size=32",
        "agent.learning_starts=500", "navigator.validate_from=0", "train.validate_every=600",
        "train.validate_cases=6", "train.checkpoint_every_steps=100000"])
    trainer = None

    def stop() -> bool:  # as Ctrl-C would, right after the first validation was queued
        return bool(trainer.submitted)

    trainer = NavTrainer(world, tmp_path / "run", should_stop=stop, background=True)
    result = trainer.run()
    assert result.interrupted and result.env_steps < 3000
    assert trainer.validator.proc is None  # ended, not left running
    assert not (tmp_path / "run" / "weights.npz").exists()
    assert trainer.validation == [] and not (tmp_path / "run" / "validation.csv").exists()
    with np.load(tmp_path / "run" / "checkpoint.npz") as npz:
        meta = json.loads(npz["meta"].tobytes().decode())
        assert meta["pending_validations"] == [608]  # 16 worlds a step: the first past 600
        policy = trainer.policy()  # the network validated then, stored whole
        assert {f"pending0.{k}" for k in policy.params} <= set(npz.files)


@pytest.mark.slow
@pytest.mark.skipif(not os.path.exists("/proc/self/stat"), reason="reads /proc")
def test_ctrl_c_while_validating_in_the_background_exits_130_and_leaves_no_worker(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    import yaml

    world = tmp_path / "room.yaml"
    world.write_text(yaml.safe_dump(NAV_ROOM))
    out = tmp_path / "run"
    sets = ["train.steps=100000", "navigator.slot_worlds=8", "navigator.slots_generated=0",
            "navigator.slots_room=0", "agent.hidden=32", "agent.batch_size=32",
            "agent.learning_starts=500", "navigator.validate_from=0",
            "train.validate_every=800", "train.validate_cases=6"]
    proc = subprocess.Popen([sys.executable, "-m", "navrl.cli", "train", str(world),
                             "--profile", "navigator", "--out", str(out), "-q",
                             "--validate-in-background"]
                            + [a for s in sets for a in ("--set", s)],
                            stderr=subprocess.PIPE, text=True)
    # once a validation has come back, the worker is up and more are queued behind it
    while proc.poll() is None and not (out / "validation.csv").exists():
        time.sleep(0.05)
    workers = [pid for pid in _children(proc.pid) if "spawn_main" in _cmdline(pid)]
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130 and "Traceback" not in err, err
    assert workers  # the worker was there, and the run joined it before exiting
    assert not any("spawn_main" in _cmdline(pid) for pid in workers)


def _children(parent: int) -> list[str]:
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:  # gone meanwhile
            continue
        if int(fields[1]) == parent:
            found.append(stat.parent.name)
    return found


def _cmdline(pid: str) -> str:
    """The process's command line ('' once it has exited or while it exits)."""
    try:
        with open(f"/proc/{pid}/cmdline") as f:
            return f.read().replace("\0", " ")
    except FileNotFoundError:
        return ""

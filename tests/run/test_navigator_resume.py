"""The navigator's checkpoints against a run never stopped: stopped (as Ctrl-C stops it) or
killed after a checkpoint, then resumed, a run writes the same files, byte for byte; a
checkpoint edited by hand is refused by name."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from support import StopAfter, make_world, run_files

from navrl.errors import NavrlError
from navrl.run.navtrain import NavTrainer
from navrl.world.profiles import apply_preset

NAV_ROOM = {"arena": {"width": 10, "height": 10},
            "dynamic": {"random": {"count": 4, "speed": [0.15, 0.3]}},
            "robot": {"start": {"x": 1.5, "y": 1.5, "heading_deg": 45}},
            "missions": {"hop": [[8.5, 8.5], [1.5, 8.5]]}}
# 8 worlds a group, 3 groups: 24 env steps a batched step; a world swapped every 20 steps,
# the replay grid full after 40, validations from 600 env steps on, checkpoints every 960
# (40 batched steps)
SETTINGS = ["train.steps=2400", "navigator.replay_steps=40", "navigator.slot_worlds=8", "navigator.slots_own=1",
            "navigator.slots_room=1", "navigator.slots_generated=1", "navigator.swap_every=20",
            "agent.hidden=32", "agent.batch_size=32", "agent.learning_starts=300",
            "navigator.validate_from=0", "train.validate_every=600",
            "train.validate_cases=4", "train.checkpoint_every_steps=960"]


def _world():
    return apply_preset(make_world({}, base=NAV_ROOM), "navigator", SETTINGS)


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    """The files of the run never stopped."""
    out = tmp_path_factory.mktemp("straight") / "run"
    result = NavTrainer(_world(), out).run()
    assert not result.interrupted and result.env_steps == 2400
    return run_files(out)


@pytest.mark.slow
# before any checkpoint; after a swap, a checkpoint and the replay grid's wrap
# validations in line, and in the background (stopped with one pending, likely)
@pytest.mark.parametrize("batched_steps,background", [(7, False), (55, False), (52, True)])
def test_a_stopped_navigator_run_resumes_to_the_bytes_of_one_never_stopped(
        tmp_path, straight, batched_steps, background):
    out = tmp_path / "run"
    stopped = NavTrainer(_world(), out, should_stop=StopAfter(batched_steps),
                         background=background).run()
    assert stopped.interrupted and stopped.env_steps == 24 * batched_steps
    assert (out / "checkpoint.npz").exists() and not (out / "weights.npz").exists()
    resumed = NavTrainer(_world(), out, resume=True, background=background).run()
    assert not resumed.interrupted and resumed.env_steps == 2400
    files = run_files(out)
    assert "checkpoint.npz" not in files  # a finished run keeps no checkpoint
    assert files.keys() == straight.keys() >= {"weights.npz", "best.npz", "validation.csv",
                                               "progress.csv", "summary.json"}
    for name in straight:
        assert files[name] == straight[name], name


@pytest.mark.slow
def test_a_navigator_run_killed_after_a_checkpoint_resumes_to_the_same_bytes(tmp_path):
    world = tmp_path / "room.yaml"
    world.write_text(yaml.safe_dump(NAV_ROOM))

    def train(out, *extra):  # the profile's validations in the background: a checkpoint
        return [sys.executable, "-m", "navrl.cli", "train", str(world), "--profile",
                "navigator", "--out", str(out), "-q", "--validate-in-background",
                *extra] + [a for s in SETTINGS for a in ("--set", s)]  # waits for them

    subprocess.run(train(tmp_path / "straight"), check=True, timeout=600)
    straight = run_files(tmp_path / "straight")
    out = tmp_path / "run"
    proc = subprocess.Popen(train(out), stderr=subprocess.PIPE, text=True)
    while proc.poll() is None and not (out / "checkpoint.npz").exists():
        time.sleep(0.01)
    proc.kill()
    proc.communicate(timeout=60)
    if proc.returncode == 0:
        pytest.skip("the run finished before it could be killed")
    done = subprocess.run([sys.executable, "-m", "navrl.cli", "train", "--out", str(out),
                           "--resume", "-q"], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    files = run_files(out)
    assert files.keys() == straight.keys()
    for name in straight:
        assert files[name] == straight[name], name
    again = subprocess.run([sys.executable, "-m", "navrl.cli", "train", "--out", str(out),
                            "--resume"], capture_output=True, text=True, timeout=60)
    assert again.returncode == 2 and "the run has finished" in again.stderr, again.stderr
    assert len(again.stderr.strip().splitlines()) == 1 and run_files(out) == straight


@pytest.mark.slow
def test_a_navigator_checkpoint_edited_by_hand_is_refused_by_name(tmp_path):
    out = tmp_path / "run"
    NavTrainer(_world(), out, should_stop=StopAfter(30)).run()
    keep = tmp_path / "kept.npz"
    shutil.copy(out / "checkpoint.npz", keep)

    def edited(change) -> str:
        with np.load(keep) as npz:
            arrays = dict(npz)
        meta = json.loads(arrays["meta"].tobytes().decode())
        change(arrays, meta)
        arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), np.uint8)
        np.savez(out / "checkpoint.npz", **arrays)
        with pytest.raises(NavrlError) as e:
            NavTrainer(_world(), out, resume=True)
        return str(e.value)

    def bad_group(a, m):
        m["groups"][1][0] = "own"

    assert "groups" in edited(bad_group)
    assert "swaps" in edited(lambda a, m: m.update(swaps=-3))
    assert "'group2.sensor.rays'" in edited(
        lambda a, m: a.update({"group2.sensor.rays": a["group2.sensor.rays"][:, :3]}))
    assert "'group0.env.zone'" in edited(
        lambda a, m: a["group0.env.zone"].__setitem__(0, 7))
    assert "'replay.obs'" in edited(lambda a, m: a.pop("replay.obs"))
    for name in NavTrainer.checkpoint_fields:  # each field of another kind, named
        assert name in edited(lambda a, m, name=name: m.update({name: "x"})), name
    assert "pending_validations" in edited(lambda a, m: m.update(pending_validations=[-1]))
    # and the checkpoint as it was still resumes
    shutil.copy(keep, out / "checkpoint.npz")
    assert not NavTrainer(_world(), out, resume=True).run().interrupted

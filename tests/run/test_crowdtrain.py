"""The crowd learner's run (``--profile crowd``): a tiny run is the same bytes twice, in line or
validating in the background, and writes weights ``navrl eval`` reads with no other option; the learners refuse the robots they do not
drive, each naming robot.kinematics."""

from __future__ import annotations

import numpy as np
import pytest
from support import WORLDS, run_files

from navrl.agent.registry import make_policy
from navrl.agent.weights import load_weights
from navrl.errors import WorldError
from navrl.run.evaluate import evaluate, summarize_eval
from navrl.run.learners import train
from navrl.world.loader import apply_overrides, load_world
from navrl.world.profiles import apply_preset

TINY = ["train.steps=960", "train.worlds=16", "train.validate_every=480",
        "train.validate_cases=8", "agent.learning_starts=128", "agent.hidden=16"]


def crowd_world(*extra):
    return apply_preset(load_world(WORLDS / "crowdnav.yaml"), "crowd", TINY + list(extra))


def test_a_tiny_run_is_the_same_twice_and_eval_reads_its_weights(tmp_path):
    world = crowd_world()
    train(world, tmp_path / "one")
    train(world, tmp_path / "two")
    p1, meta = load_weights(tmp_path / "one" / "weights.npz")
    p2, _ = load_weights(tmp_path / "two" / "weights.npz")
    assert all(np.array_equal(p1[k], p2[k]) for k in p1)
    assert meta["encoding"] == "crowd-value" and meta["crowd"]["k"] == 5
    assert (tmp_path / "one" / "best.npz").exists()
    rows = (tmp_path / "one" / "validation.csv").read_text().splitlines()
    assert len(rows) == 3  # a header and two validations
    plain = load_world(WORLDS / "crowdnav.yaml")  # no profile: the file carries what it needs
    policy = make_policy("learned", plain, tmp_path / "one" / "best.npz")
    s = summarize_eval(evaluate(plain, policy, 8, 5000, worlds=8))
    # best.npz is the network of the best validation, played on these same cases
    assert s["success_rate"] == max(float(r.split(",")[3]) for r in rows[1:])
    diff = apply_overrides(plain, ["robot.kinematics=diff-drive"])
    with pytest.raises(WorldError, match="drives holonomic robots"):
        make_policy("learned", diff, tmp_path / "one" / "weights.npz")


def test_a_crowd_run_validating_in_the_background_writes_the_bytes_of_one_in_line(
        tmp_path, monkeypatch):
    from navrl.run import runloop
    from navrl.run.learners import RunOptions

    sent = []

    class Counted(runloop.Background):  # that the background worker is the one validating
        def submit(self, fn, *args):
            sent.append(fn)
            super().submit(fn, *args)

    monkeypatch.setattr(runloop, "Background", Counted)
    world = crowd_world()
    files = {}
    for background in (False, True):
        out = tmp_path / str(background)
        assert not train(world, out, RunOptions(background=background)).interrupted
        files[background] = run_files(out)
    assert files[False]["validation.csv"].count(b"\n") == 1 + 2  # a row per validation
    assert len(sent) == 2  # both validations of the second run went to the worker
    assert files[True] == files[False]


def test_the_crowd_learner_refuses_a_diff_drive_robot(tmp_path):
    world = crowd_world("robot.kinematics=diff-drive")
    with pytest.raises(WorldError, match="drives holonomic robots") as e:
        train(world, tmp_path / "run")
    assert e.value.key == "robot.kinematics"
    assert not (tmp_path / "run" / "weights.npz").exists()


def test_the_paper_learner_still_refuses_a_holonomic_robot(tmp_path):
    world = apply_overrides(load_world(WORLDS / "crowdnav.yaml"), ["train.episodes=2"])
    with pytest.raises(WorldError, match="six arcs") as e:
        train(world, tmp_path / "run")
    assert e.value.key == "robot.kinematics"


@pytest.mark.parametrize("batched_steps", [5, 37])  # before learning starts; past a checkpoint
def test_a_stopped_crowd_run_resumes_to_the_bytes_of_one_never_stopped(tmp_path,
                                                                        batched_steps):
    from support import StopAfter

    from navrl.run.learners import RunOptions

    world = crowd_world("train.checkpoint_every_steps=320")
    train(world, tmp_path / "straight")
    out = tmp_path / "run"
    stopped = train(world, out, RunOptions(should_stop=StopAfter(batched_steps)))
    assert stopped.interrupted and stopped.env_steps == 16 * batched_steps
    assert (out / "checkpoint.npz").exists() and not (out / "weights.npz").exists()
    assert not train(world, out, RunOptions(resume=True)).interrupted
    names = {p.name for p in out.iterdir()} - {"timing.json"}
    assert names == {p.name for p in (tmp_path / "straight").iterdir()} - {"timing.json"}
    assert "checkpoint.npz" not in names  # a finished run keeps none
    for name in names:
        assert (out / name).read_bytes() == (tmp_path / "straight" / name).read_bytes(), name


def test_a_crowd_checkpoint_edited_by_hand_is_refused_naming_what(tmp_path):
    import json

    from support import StopAfter

    from navrl.errors import NavrlError
    from navrl.run.crowdtrain import CrowdTrainer
    from navrl.run.learners import RunOptions

    world = crowd_world()
    out = tmp_path / "run"
    train(world, out, RunOptions(should_stop=StopAfter(12)))
    with np.load(out / "checkpoint.npz") as npz:
        kept = dict(npz)

    def refusal(arrays: dict, meta_change: dict) -> str:
        meta = {**json.loads(kept["meta"].tobytes().decode()), **meta_change}
        np.savez(out / "checkpoint.npz", **{**arrays, "meta": np.frombuffer(
            json.dumps(meta).encode(), np.uint8)})
        with pytest.raises(NavrlError) as e:
            CrowdTrainer(world, out, resume=True)
        return str(e.value)

    for name in CrowdTrainer.checkpoint_fields:
        assert name in refusal(kept, {name: "x"}), name
    assert "'replay.s'" in refusal({**kept, "replay.s": kept["replay.s"][:, :3]}, {})
    assert "replay fill" in refusal({**kept, "replay.n": np.array(-5)}, {})

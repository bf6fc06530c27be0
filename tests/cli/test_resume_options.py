"""`navrl train --resume`: every setting not given comes from the run's folder, so the command
that started a run, with its options left out, continues it to the same files as a run never
stopped; an option, --set or --profile given and differing is refused by name."""

from __future__ import annotations

import pytest
from support import StopAfter, WORLDS, run_navrl

from navrl.cli import common
from navrl.cli.common import resolve_world
from navrl.run.train import Trainer

TINY = str(WORLDS / "tiny.yaml")
# the run: options that differ from tiny.yaml's own train section
STARTED = ["--episodes", "30", "--seed", "6", "--checkpoint-every", "5"]
FILES = ("weights.npz", "episodes.csv", "summary.json", "config.yaml")



def interrupted(out):
    """The folder `navrl train TINY STARTED --out out` leaves when stopped part way: the world
    resolved as the command line resolves it, the trainer stopped after 300 steps."""
    world = resolve_world(TINY, episodes=30, seed=6, checkpoint_every=5)
    assert world.train.episodes != resolve_world(TINY).train.episodes  # the options matter
    assert Trainer(world, out, should_stop=StopAfter(300)).run().interrupted
    assert (out / "checkpoint.npz").is_file() and not (out / "weights.npz").exists()
    return out


def train(capsys, monkeypatch, *args):
    monkeypatch.setattr(common.StopFlag, "install", lambda self: None)
    return run_navrl(["train", *args, "-q"], capsys)


@pytest.fixture(scope="module")
def whole(tmp_path_factory):
    """The same run, never stopped: the files a resumed run must end with."""
    from navrl.cli import main

    out = tmp_path_factory.mktemp("whole") / "run"
    with pytest.raises(SystemExit) as exc:
        main(["train", TINY, *STARTED, "--out", str(out), "-q"])
    assert not exc.value.code
    return {name: (out / name).read_bytes() for name in FILES}


@pytest.mark.parametrize("world", [[TINY], []], ids=["with-WORLD", "without-WORLD"])
def test_resume_without_the_options_continues_to_the_uninterrupted_files(
        tmp_path, capsys, monkeypatch, whole, world):
    out = interrupted(tmp_path / "run")
    code, _, err = train(capsys, monkeypatch, *world, "--out", str(out), "--resume")
    assert code == 0, err
    assert {name: (out / name).read_bytes() for name in FILES} == whole


@pytest.mark.parametrize("given, named", [
    (["--episodes", "40"], ["--episodes 40", "train.episodes: 30"]),
    (["--seed", "6", "--checkpoint-every", "7"], ["--checkpoint-every 7",
                                                  "train.checkpoint_every: 5"]),
    (["--set", "agent.lr=0.5"], ["--set agent.lr=0.5", "agent.lr: 0.01"]),
    (["--profile", "dqn"], ["--profile dqn", "agent.alpha: 0.5"]),
    ([str(WORLDS / "a.yaml")], ["WORLD", "tiny.yaml"]),
], ids=["episodes", "one-of-two", "set", "profile", "another-world"])
def test_resume_with_a_differing_option_is_refused_naming_it(tmp_path, capsys, monkeypatch,
                                                             given, named):
    out = interrupted(tmp_path / "run")
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    code, _, err = train(capsys, monkeypatch, "--out", str(out), "--resume", *given)
    assert code == 2
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in err, err
    for fragment in named:
        assert fragment in lines[0], (fragment, lines[0])
    assert "--seed" not in lines[0]  # given and agreeing: not named
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before


def test_overrides_that_agree_together_are_not_refused(tmp_path, capsys, monkeypatch):
    # --profile dqn sets agent.lr=0.001, the --set after it puts the run's value back: what the
    # command resolves to is the run's settings, so it continues
    out = tmp_path / "run"
    world = resolve_world(TINY, ("agent.lr=0.01",), profile="dqn", episodes=8)
    assert Trainer(world, out, should_stop=StopAfter(100)).run().interrupted
    code, _, err = train(capsys, monkeypatch, "--out", str(out), "--resume", "--profile", "dqn",
                         "--set", "agent.lr=0.01")
    assert code == 0, err
    assert (out / "weights.npz").is_file()

"""Presets (--profile): what they set, and that eval insists on the one weights were trained with."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner
from support import WORLDS

from navrl.cli import cli
from navrl.world.loader import load_world
from navrl.world.profiles import PRESETS, apply_preset


@pytest.mark.parametrize("name", list(PRESETS))
def test_every_preset_is_a_valid_override_list(name):
    world = apply_preset(load_world(str(WORLDS / "a.yaml")), name)
    assert world.train.profile == ("dqn" if "dqn" in name else "paper")


def test_shaped_sets_the_options_the_paper_profile_leaves_off():
    paper = apply_preset(load_world(str(WORLDS / "a.yaml")), "paper")
    shaped = apply_preset(load_world(str(WORLDS / "a.yaml")), "shaped")
    assert (paper.reward.r6, paper.reward.step_cost, paper.reward.progress) == (0.0, 0.0, 0.0)
    assert paper.perception.encoding == "scaled" and paper.robot.goal_turn_max_deg is None
    assert (shaped.reward.r6, shaped.reward.step_cost, shaped.reward.progress) == (-0.6, 0.05, 1.0)
    assert shaped.perception.encoding == "onehot" and shaped.robot.goal_turn_max_deg == 60


def test_set_wins_over_the_preset():
    world = apply_preset(load_world(str(WORLDS / "a.yaml")), "shaped", ["reward.progress=0.5"])
    assert world.reward.progress == 0.5


@pytest.mark.slow
def test_eval_needs_the_preset_the_weights_were_trained_with(tmp_path):
    run = tmp_path / "run"
    r = CliRunner().invoke(cli, ["train", str(WORLDS / "tiny.yaml"), "--profile", "shaped", "--episodes",
                                 "3", "--worlds", "2", "--out", str(run), "-q"])
    assert r.exit_code == 0, r.output
    w = str(run / "weights.npz")
    r = CliRunner().invoke(cli, ["eval", str(WORLDS / "tiny.yaml"), "--weights", w, "--episodes", "2"])
    assert r.exit_code != 0 and "--profile shaped" in str(r.exception)
    r = CliRunner().invoke(cli, ["eval", str(WORLDS / "tiny.yaml"), "--weights", w, "--episodes", "2",
                                 "--set", "perception.encoding=onehot"])
    assert r.exit_code != 0 and "goal_turn_max_deg" in str(r.exception)
    r = CliRunner().invoke(cli, ["eval", str(WORLDS / "tiny.yaml"), "--weights", w, "--episodes", "2",
                                 "--profile", "shaped", "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.output.splitlines()[0])["episodes"] == 2

"""Weights carry the settings their network depends on: applied to any world, contradictions
refused, old files read from their config."""

from __future__ import annotations

import numpy as np
import pytest
from support import WEIGHTS, WORLDS, make_world, run_navrl

from navrl.agent.registry import make_policy
from navrl.agent.settings import apply_weights_settings, carried_settings, settings_of
from navrl.agent.weights import load_weights
from navrl.errors import WeightsError
from navrl.run.evaluate import evaluate
from navrl.world.loader import load_world
from navrl.world.profiles import apply_preset

A = WORLDS / "a.yaml"


def meta_of(name):
    return load_weights(WEIGHTS / name)[1]


def test_the_shaped_weights_bring_the_shaped_robot_to_the_plain_world():
    world = apply_weights_settings(load_world(A), meta_of("a-shaped.npz"), "a-shaped.npz")
    shaped = apply_preset(load_world(A), "shaped")
    assert carried_settings(world) == carried_settings(shaped)
    assert world.perception.encoding == "onehot" and world.robot.goal_turn_max_deg == 60
    # what is not carried stays the world file's (the reward options, B)
    assert world.reward == load_world(A).reward and world.train.worlds == 1


@pytest.mark.slow
def test_carried_settings_act_exactly_as_the_preset_they_came_from():
    meta = meta_of("a-shaped.npz")
    carried = apply_weights_settings(load_world(A), meta, "f")
    preset = apply_preset(load_world(A), "shaped")
    run = [evaluate(w, make_policy("learned", w, WEIGHTS / "a-shaped.npz"), 6, seed=2026,
                    worlds=6, mission="A").records for w in (carried, preset)]
    np.testing.assert_array_equal(run[0].outcome, run[1].outcome)
    np.testing.assert_array_equal(run[0].steps, run[1].steps)


def test_a_setting_given_explicitly_with_the_same_value_is_fine():
    world = apply_preset(load_world(A), "shaped")
    apply_weights_settings(world, meta_of("a-shaped.npz"), "f",
                           ["perception.encoding", "robot.goal_turn_max_deg"])


@pytest.mark.parametrize("key, value", [("perception.encoding", "scaled"),
                                        ("robot.goal_turn_max_deg", 90),
                                        ("sensors.range", 3.0)])
def test_a_contradicting_set_is_refused_naming_the_field(key, value):
    from navrl.world.loader import apply_overrides

    world = apply_overrides(load_world(A), [f"{key}={value}"])
    with pytest.raises(WeightsError) as info:
        apply_weights_settings(world, meta_of("a-shaped.npz"), "a-shaped.npz", [key])
    assert key in str(info.value) and "\n" not in str(info.value)


def test_a_parent_section_set_counts_as_setting_its_keys():
    from navrl.world.loader import apply_overrides

    world = apply_overrides(load_world(A), ["sensors={range: 3.0}"])
    with pytest.raises(WeightsError, match="sensors.range"):
        apply_weights_settings(world, meta_of("a-paper.npz"), "f", ["sensors"])


def test_the_world_files_own_sensors_give_way_to_the_weights():
    world = make_world({"sensors": {"range": 3.0}})
    meta = {"config": {"sensors": {"range": 2.0}}}
    assert apply_weights_settings(world, meta, "f").sensors.range == 2.0


def test_a_file_without_config_carries_nothing():
    assert settings_of({"encoding": "scaled"}) == {}


@pytest.mark.slow
def test_cli_eval_needs_no_profile_and_refuses_a_contradicting_one(capsys):
    code, out, err = run_navrl(["eval", str(A), "--weights", str(WEIGHTS / "a-shaped.npz"),
                                "--episodes", "2", "--json"], capsys)
    assert code == 0, err
    code, out, err = run_navrl(["eval", str(A), "--weights", str(WEIGHTS / "a-paper.npz"),
                                "--profile", "shaped", "--episodes", "2"], capsys)
    assert code == 2 and "perception.encoding" in err and err.count("\n") == 1

"""VecEnv refuses bad arguments with one ValueError saying why, the same for both engines."""

from __future__ import annotations

import numpy as np
import pytest
from support import WORLDS

from navrl.engine.env import VecEnv
from navrl.world.loader import load_world

WORLD = load_world(WORLDS / "tiny.yaml")


@pytest.mark.parametrize("num_worlds, match", [
    (0, "num_worlds must be >= 1"), (-3, "num_worlds must be >= 1"),
    (1.5, "num_worlds must be an integer"), (True, "num_worlds must be an integer"),
    ("2", "num_worlds must be an integer")], ids=["zero", "negative", "float", "bool", "str"])
def test_a_bad_world_count_is_a_value_error(num_worlds, match):
    with pytest.raises(ValueError, match=match):
        VecEnv(WORLD, num_worlds)


def test_a_negative_seed_is_a_value_error():
    with pytest.raises(ValueError, match="seed must be >= 0"):
        VecEnv(WORLD, 1, seed=-1)


@pytest.mark.parametrize("engine", ["single", "batched"])
def test_step_before_reset_is_refused(engine):
    env = VecEnv(WORLD, 1, engine=engine)
    with pytest.raises(ValueError, match="reset"):
        env.step(np.array([0]))


BAD_ACTIONS = [
    (np.array([7]), r"in 0\.\.6 \(got 7 for world 0\)"),
    (np.array([-1]), r"in 0\.\.6 \(got -1"),
    (np.array([np.nan]), "dtype float64 with NaN"),
    (np.array([2.0]), "dtype float64"),
    (np.array([True]), "dtype bool"),
    (np.array(["F"]), "dtype <U1"),
    (np.array([0, 1]), r"shape \(1,\), one per world \(got shape \(2,\)\)"),
    (np.array([[0]]), r"got shape \(1, 1\)"),
    (np.int64(0), r"got shape \(\)"),
    (np.array([2**63 - 1], np.int64), "got 9223372036854775807"),
    (np.array([2**64 - 1], np.uint64), "got 18446744073709551615"),
]


@pytest.mark.parametrize("engine", ["single", "batched"])
@pytest.mark.parametrize("actions, match", BAD_ACTIONS,
                         ids=["7", "-1", "nan", "float", "bool", "str", "two", "2d", "scalar",
                              "int64-max", "uint64-max"])
def test_bad_actions_are_one_value_error_for_both_engines(engine, actions, match):
    env = VecEnv(WORLD, 1, engine=engine)
    env.reset()
    before = env.state_dict()
    with pytest.raises(ValueError, match=match):
        env.step(actions)
    after = env.state_dict()  # nothing moved
    for k in before:
        np.testing.assert_array_equal(before[k], after[k], err_msg=k)
    env.step(np.array([6], np.int32))  # any integer dtype of the right shape


def test_bad_actions_in_a_batch_name_the_world():
    env = VecEnv(WORLD, 3)
    env.reset()
    with pytest.raises(ValueError, match="got 9 for world 2"):
        env.step([0, 1, 9])

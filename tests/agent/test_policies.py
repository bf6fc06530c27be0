"""Policies: closed-form potential-field choices, random draws, the hybrid rule, weight checks."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from support import make_world

from navrl.agent.policies import (
    GoToGoalPolicy,
    LearnedPolicy,
    PotentialFieldPolicy,
    RandomPolicy,
)
from navrl.agent.registry import make_policy
from navrl.agent.weights import save_weights
from navrl.errors import NavrlError, WeightsError
from navrl.run.train import weights_metadata
from navrl.spaces import CS, DS, GOAL, NUM_ACTIONS, SS

F, L30, L60, R30, R60, B = range(6)
D_BOU = 2.0


def sensed(sector_range, bearing_deg, zone=None, obs=None, keys=None, steps=None):
    """A stand-in for VecEnv holding only what the robot senses: policies must need no more."""
    sector_range = np.atleast_2d(np.asarray(sector_range, float))
    n = sector_range.shape[0]
    return SimpleNamespace(
        num_worlds=n, sector_range=sector_range,
        wall=np.zeros((n, 7), bool),
        target_bearing=np.radians(np.broadcast_to(np.asarray(bearing_deg, float), (n,))),
        target_distance=np.full(n, 5.0),
        zone=np.full(n, SS) if zone is None else np.asarray(zone),
        obs=np.zeros((n, 16)) if obs is None else obs,
        steps=np.zeros(n, np.int64) if steps is None else np.asarray(steps, np.int64),
        sim=SimpleNamespace(keys=np.arange(n, dtype=np.uint64) if keys is None
                            else np.asarray(keys, np.uint64)))


def free(n=1):
    return np.full((n, 7), D_BOU)


PF = PotentialFieldPolicy(repulsion=1.0, influence=D_BOU, backoff=0.6)  # the formula test works at 1


@pytest.mark.parametrize("bearing, expected", [
    (0.0, F), (20.0, L30), (40.0, L30), (50.0, L60), (170.0, L60), (-10.0, F), (-35.0, R30),
    (-100.0, R60)], ids=["ahead", "20-left", "40-left", "50-left", "behind-left", "10-right",
                         "35-right", "100-right"])
def test_potential_field_with_nothing_sensed_turns_to_the_nearest_action(bearing, expected):
    assert PF(sensed(free(), bearing))[0] == expected


def test_potential_field_formula_by_hand_one_sector():
    # sector 5 (+60 deg) at 0.5 m, waypoint ahead: push = 1.0 * (1/0.5 - 1/2) = 1.5 away from
    # +60 deg, so F = (1 - 1.5 cos 60, -1.5 sin 60) = (0.25, -1.299): -79.1 deg, nearest R60
    r = free()
    r[0, 5] = 0.5
    expected = math.atan2(-1.5 * math.sin(math.radians(60)), 1 - 1.5 * math.cos(math.radians(60)))
    np.testing.assert_allclose(PF.heading_change(r, np.zeros(1)), [expected], rtol=1e-12)
    assert PF(sensed(r, 0.0))[0] == R60


def test_potential_field_obstacle_on_the_right_steers_left():
    r = free()
    r[0, 1] = 0.7  # -60 deg
    assert PF(sensed(r, 0.0))[0] in (L30, L60)


def test_potential_field_backs_off_when_the_front_is_closer_than_backoff():
    r = free(2)
    r[:, 3] = [0.59, 0.61]
    assert PF(sensed(r, 0.0)).tolist()[0] == B
    assert PF(sensed(r, 0.0)).tolist()[1] != B


def test_potential_field_for_world_takes_d_bou_and_d_warn():
    world = make_world({"thresholds.d_warn": 0.5})
    p = PotentialFieldPolicy.for_world(world)
    assert (p.influence, p.backoff) == (world.sensors.range, 0.5)


def test_random_policy_is_uniform_over_the_six_actions():
    env = sensed(free(4000), 0.0, keys=np.arange(4000) * 7919 + 13)
    counts = np.zeros(NUM_ACTIONS)
    for t in range(15):
        env.steps[:] = t
        counts += np.bincount(RandomPolicy()(env), minlength=NUM_ACTIONS)
    n = counts.sum()  # 60000 draws: each count's sd is sqrt(n p (1-p)) ~ 91, 5 sd ~ 456
    assert np.all(np.abs(counts - n / 6) < 5 * math.sqrt(n * (1 / 6) * (5 / 6)))
    assert GOAL not in counts.nonzero()[0]


def test_random_actions_of_a_case_do_not_depend_on_the_other_worlds():
    keys = np.array([11, 22, 33, 44], np.uint64)
    steps = np.array([0, 5, 9, 2])
    together = RandomPolicy()(sensed(free(4), 0.0, keys=keys, steps=steps))
    alone = [RandomPolicy()(sensed(free(1), 0.0, keys=keys[i:i + 1], steps=steps[i:i + 1]))[0]
             for i in range(4)]
    assert together.tolist() == alone
    # and the draw moves on with the episode's step: one case's first 60 actions vary
    one = [RandomPolicy()(sensed(free(1), 0.0, keys=keys[:1], steps=[t]))[0] for t in range(60)]
    assert len(set(one)) == NUM_ACTIONS


def test_go_to_goal_is_goal_everywhere():
    assert GoToGoalPolicy()(sensed(free(3), [0.0, 90.0, -170.0])).tolist() == [GOAL] * 3


def _params(best: int, d: int = 16, h: int = 4):
    """A network whose Q-values are b2 whatever the input: argmax = ``best``."""
    b2 = np.zeros(NUM_ACTIONS)
    b2[best] = 1.0
    return {"W1": np.zeros((d, h)), "b1": np.zeros(h), "W2": np.zeros((h, NUM_ACTIONS)),
            "b2": b2}


def test_learned_policy_is_greedy_and_safe_state_goes_to_goal():
    env = sensed(free(3), 0.0, zone=[SS, CS, DS])
    assert LearnedPolicy(_params(L60), "tanh")(env).tolist() == [GOAL, L60, L60]
    assert LearnedPolicy(_params(L60), "tanh", hybrid=False)(env).tolist() == [L60] * 3


def test_learned_policy_argmax_follows_the_inputs():
    # q_a = x . W1[:, a] through identity-like weights: a relu hidden layer copies x[0..5]
    params = {"W1": np.eye(16)[:, :6], "b1": np.zeros(6), "W2": np.eye(6), "b2": np.zeros(6)}
    obs = np.zeros((2, 16))
    obs[0, 4], obs[1, 1] = 0.9, 0.5
    env = sensed(free(2), 0.0, zone=[DS, DS], obs=obs)
    assert LearnedPolicy(params, "relu")(env).tolist() == [R60, L30]


def _save(path, world, **meta_over):
    meta = weights_metadata(world, 16 if world.perception.encoding == "scaled" else 24)
    meta.update(meta_over)
    d = 16 if meta["encoding"] == "scaled" else 24
    save_weights(path, _params(F, d=d), meta)


def test_make_policy_loads_matching_weights(tmp_path):
    world = make_world()
    _save(tmp_path / "w.npz", world)
    policy = make_policy("learned", world, tmp_path / "w.npz")
    assert isinstance(policy, LearnedPolicy) and policy.activation == world.agent.activation


def test_weights_for_another_encoding_are_refused_with_the_reason(tmp_path):
    _save(tmp_path / "w.npz", make_world())  # scaled, 16 inputs
    with pytest.raises(WeightsError, match="encoding 'scaled' \\(16 inputs\\).*onehot"):
        make_policy("learned", make_world({"perception.encoding": "onehot"}), tmp_path / "w.npz")


def test_weights_for_another_action_set_are_refused_with_the_reason(tmp_path):
    world = make_world()
    _save(tmp_path / "w.npz", world, actions=["F", "L45", "L90", "R45", "R90", "B"])
    with pytest.raises(WeightsError, match="trained for actions .*L45"):
        make_policy("learned", world, tmp_path / "w.npz")


def test_learned_without_weights_and_unknown_names_are_user_errors():
    with pytest.raises(NavrlError, match="--weights"):
        make_policy("learned", make_world())
    with pytest.raises(NavrlError, match="did you mean 'potential-field'"):
        make_policy("potential_field", make_world())


@pytest.mark.determinism
@pytest.mark.parametrize("dtype", ["float64", "float32"])
def test_learned_q_values_of_a_world_do_not_depend_on_the_batch_size(dtype):
    # bit for bit: one row alone takes BLAS's matrix-vector path, and float32 kernels change
    # with the batch size; either would let a near-tie argmax differ between eval (B = 64)
    # and render (B = 1)
    from navrl.agent.mlp import init_params

    rng = np.random.default_rng(7)
    policy = LearnedPolicy(init_params(16, 32, NUM_ACTIONS, "tanh", rng, dtype), "tanh")
    obs = rng.random((300, 16)).astype(dtype)
    whole = policy.q_values(obs)
    for n in (1, 2, 3, 5, 7, 64):
        parts = [policy.q_values(obs[s:s + n]) for s in range(0, 300, n)]
        np.testing.assert_array_equal(np.concatenate(parts), whole, err_msg=f"B={n}")

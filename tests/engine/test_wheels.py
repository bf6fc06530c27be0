"""``robot.wheel_base`` sets the wheel speeds navrl reports for each step, against the closed
form of a differential drive; it changes nothing simulated."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support import make_world

from navrl.engine.env import VecEnv
from navrl.kernels import geometry as geo
from navrl.spaces import ACTION_NAMES, ACTION_TRAVEL, ACTION_TURN_DEG, GOAL

L, DT = 0.2, 0.5  # step length [m] and dt [s] of the world below


def world(wheel_base=0.3, goal_turn_max_deg=None, target=(8, 5), **over):
    return make_world({"robot": {"start": {"x": 2, "y": 5, "heading_deg": 0},
                                 "wheel_base": wheel_base, "step_length": L,
                                 "goal_turn_max_deg": goal_turn_max_deg},
                       "episode": {"dt": DT}, "missions": {"A": [list(target)]}, **over},
                      base={"arena": {"width": 10, "height": 10}})


def speeds(env, action):
    vl, vr = env.sim.wheel_speeds(np.array([action]), env.target)
    return float(vl[0]), float(vr[0])


@pytest.mark.parametrize("wheel_base", [0.3, 0.55])
@pytest.mark.parametrize("action", range(len(ACTION_NAMES)), ids=ACTION_NAMES)
def test_each_actions_wheel_speeds_are_the_closed_form(action, wheel_base):
    env = VecEnv(world(wheel_base), 1)
    env.reset()
    vl, vr = speeds(env, action)
    theta = math.radians(ACTION_TURN_DEG[action])
    travel = ACTION_TRAVEL[action] * L
    # a turn of theta over travel L in dt: v_r - v_l = theta * wheel_base / dt, mean L / dt
    assert vr - vl == pytest.approx(theta * wheel_base / DT, abs=1e-12)
    assert (vl + vr) / 2 == pytest.approx(travel / DT, abs=1e-12)
    if ACTION_NAMES[action] == "F":
        assert vl == vr == L / DT


@pytest.mark.parametrize("limit, turn_deg", [(None, 90.0), (60.0, 60.0)])
def test_goal_turns_toward_the_waypoint_by_at_most_the_limit(limit, turn_deg):
    env = VecEnv(world(goal_turn_max_deg=limit, target=(2, 9)), 1)  # straight to the left
    env.reset()
    vl, vr = speeds(env, GOAL)
    assert vr - vl == pytest.approx(math.radians(turn_deg) * 0.3 / DT, abs=1e-12)
    assert (vl + vr) / 2 == pytest.approx(L / DT, abs=1e-12)


@pytest.mark.parametrize("action", [0, 1, 2, 3, 4, 5, GOAL])
def test_holding_the_wheel_speeds_for_dt_makes_the_step(action):
    # with a turn limit, GOAL is an arc too, so every action's speeds reproduce its move
    env = VecEnv(world(wheel_base=0.4, goal_turn_max_deg=60.0, target=(2, 9)), 1)
    env.reset()
    env.step(np.array([1]))  # off the start heading
    before = env.sim.pose[0].copy()
    vl, vr = speeds(env, action)
    env.step(np.array([action]))
    np.testing.assert_allclose(geo.integrate_wheels(*before, vl, vr, 0.4, DT), env.sim.pose[0],
                               atol=1e-12)


def test_the_wheel_base_changes_the_speeds_and_nothing_simulated():
    envs = [VecEnv(world(wb), 1, seed=3) for wb in (0.3, 0.6)]
    for e in envs:
        e.reset()
    for a in np.random.default_rng(0).integers(0, 7, 40):
        (vl1, vr1), (vl2, vr2) = (speeds(e, a) for e in envs)
        assert vr2 - vl2 == pytest.approx(2 * (vr1 - vl1), abs=1e-12)
        for e in envs:
            e.step(np.array([a]))
        s1, s2 = (e.state_dict() for e in envs)
        assert all(np.array_equal(s1[k], s2[k]) for k in s1)

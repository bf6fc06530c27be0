"""Obstacles keep moving as their motion says: a pair whose proposed moves close in holds only
the obstacle whose own move closes in on the other where it stands now."""

from __future__ import annotations

import numpy as np
import pytest
from support import make_world
from test_single import assert_same_step

from navrl.engine.env import VecEnv


def _patrol(y: float) -> dict:
    return {"shape": "cylinder", "center": [2, y], "radius": 0.3,
            "motion": {"kind": "patrol", "speed": 0.4, "points": [[2, y], [8, y]]}}


def _wanderer(x: float, y: float) -> dict:
    return {"shape": "cylinder", "center": [x, y], "radius": 0.3,
            "motion": {"kind": "wander", "speed": 0.1}}


# four patrols, each with a slower wanderer on its route
ROOM = make_world({
    "walls": [], "obstacles": [],
    "dynamic": {"obstacles": [_patrol(y) for y in (2, 4, 6, 8)]
                + [_wanderer(5, y) for y in (2, 4, 6, 8)]},
    "robot": {"start": {"x": 0.5, "y": 9.5, "heading_deg": 0}},
    "missions": {"A": [[9.5, 9.5]]}})


@pytest.mark.slow
def test_a_patrol_behind_a_slower_wanderer_does_not_park_for_good():
    env = VecEnv(ROOM, 50, seed=0, engine="batched")
    env.reset()
    tail = []
    for t in range(800):
        env.sim.move_obstacles()
        if t >= 600:
            tail.append(env.sim.center[:, :4].copy())
    h = np.stack(tail)  # (T, B, 4 patrols, 2)
    parked = np.all(h == h[-1], axis=(0, 3))  # (B, 4): not moved for 200 steps
    # before: every one of the 50 worlds had a patrol parked (both of the pair were held)
    assert parked.sum() == 0, f"{int(parked.any(1).sum())} of 50 worlds with a parked patrol"


def test_of_a_closing_pair_the_one_moving_away_goes():
    # a patrol closing in from behind on a wanderer that heads away from it
    world = make_world({
        "walls": [], "obstacles": [],
        "dynamic": {"obstacles": [_patrol(5), _wanderer(2.65, 5)]},
        "robot": {"start": {"x": 0.5, "y": 9.5, "heading_deg": 0}},
        "missions": {"A": [[9.5, 9.5]]}})
    env = VecEnv(world, 1, seed=0, engine="batched")
    env.reset()
    sim = env.sim
    sim.goal[0, 0] = (8.0, 5.0)  # the patrol heads for its route's far end
    sim.goal[0, 1] = (9.0, 5.0)  # the wanderer heads away along the patrol's route
    before = sim.center[0].copy()
    sim.move_obstacles()
    after = sim.center[0]
    # the proposals close in below the bounding distance: the patrol (0.2 m a step) is held,
    # the wanderer (0.05 m a step, away from the patrol) moves
    np.testing.assert_array_equal(after[0], before[0])
    np.testing.assert_allclose(after[1], before[1] + (0.05, 0.0))


@pytest.mark.slow
def test_both_engines_agree_on_crowded_patrols_and_wanderers():
    for seed in (1, 2):
        e1 = VecEnv(ROOM, 1, seed=seed, engine="batched")
        e2 = VecEnv(ROOM, 1, seed=seed, engine="single")
        np.testing.assert_array_equal(e1.reset(), e2.reset())
        rng = np.random.default_rng(seed)
        for t, a in enumerate(rng.integers(0, 7, (300, 1))):
            assert_same_step(e1.step(a), e2.step(a), e1, e2, f"seed {seed} step {t}")

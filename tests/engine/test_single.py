"""The one-world engine against the batched one: the same bits, step by step."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from support import WORLDS

from navrl.engine.env import VecEnv
from navrl.engine.single import trig_agrees
from navrl.kernels import rng as crng
from navrl.spaces import GOAL
from navrl.world.loader import apply_overrides, load_world

RESULT_FIELDS = ("obs", "final_obs", "reward", "terminated", "truncated", "state_class", "zone",
                 "final_zone")
EPISODE_FIELDS = ("rows", "episode", "mission", "outcome", "total_reward", "steps",
                  "waypoints_reached", "path_length", "optimal_length", "min_clearance",
                  "near_miss_steps")
SCAN_FIELDS = ("ray_range", "sector_range", "wall", "target_visible", "target_distance",
               "target_bearing")

CASES = [
    ("a.yaml", []),
    ("b.yaml", []),
    ("crowded.yaml", []),
    ("corridor.yaml", []),  # patrol and bounce between interior walls
    ("anchor.yaml", []),
    ("empty.yaml", []),
    ("a.yaml", ["dynamic.random.motion=bounce"]),  # reflections off walls and each other
    ("a.yaml", ["dynamic.random.count=30"]),  # crowded: many blocked moves
    ("a.yaml", ["sensors.noise_std=0.05", "robot.goal_turn_max_deg=60"]),
    ("a.yaml", ["perception.encoding=onehot", "perception.target_regions=uniform9",
                "perception.target_detection=range", "reward.step_cost=0.01",
                "reward.progress=0.5", "reward.r6=-0.6"]),
]


def assert_same_step(r1, r2, e1, e2, where: str) -> None:
    for f in RESULT_FIELDS:
        a, b = getattr(r1, f), getattr(r2, f)
        assert a.dtype == b.dtype and a.shape == b.shape, f"{where}: {f}"
        np.testing.assert_array_equal(a, b, err_msg=f"{where}: {f}")
    for k in r1.terms:
        np.testing.assert_array_equal(r1.terms[k], r2.terms[k], err_msg=f"{where}: {k}")
    assert (r1.episodes is None) == (r2.episodes is None), where
    if r1.episodes is not None:
        for f in EPISODE_FIELDS:
            np.testing.assert_array_equal(getattr(r1.episodes, f), getattr(r2.episodes, f),
                                          err_msg=f"{where}: episodes.{f}")
    s1, s2 = e1.state_dict(), e2.state_dict()
    for k in s1:
        np.testing.assert_array_equal(s1[k], s2[k], err_msg=f"{where}: state {k}")
    for f in SCAN_FIELDS:
        np.testing.assert_array_equal(getattr(e1.last_scan, f), getattr(e2.last_scan, f),
                                      err_msg=f"{where}: scan {f}")


def actions(seed: int, steps: int) -> np.ndarray:
    """Random actions, half of them the Safe-State move (long straight runs, waypoints)."""
    rng = np.random.default_rng(seed)
    a = rng.integers(0, 6, (steps, 1))
    a[rng.random(steps) < 0.5] = GOAL
    return a


def test_this_platform_runs_the_single_engine():
    assert trig_agrees()
    assert VecEnv(load_world(WORLDS / "tiny.yaml"), 1).engine == "single"
    assert VecEnv(load_world(WORLDS / "tiny.yaml"), 2).engine == "batched"


@pytest.mark.slow
@pytest.mark.parametrize("name,overrides", CASES)
def test_single_engine_gives_the_batched_engines_bits(name, overrides):
    world = apply_overrides(load_world(WORLDS / name), overrides)
    for seed in (3, 4):
        e1 = VecEnv(world, 1, seed=seed, engine="batched")
        e2 = VecEnv(world, 1, seed=seed, engine="single")
        np.testing.assert_array_equal(e1.reset(), e2.reset())
        for t, a in enumerate(actions(seed, 400)):
            assert_same_step(e1.step(a), e2.step(a), e1, e2, f"{name} {overrides} seed {seed} "
                                                             f"step {t}")


@pytest.mark.slow
def test_single_engine_reads_state_loaded_from_outside():
    # a checkpoint taken from a batched world mid-episode, loaded into a one-world env that
    # has already stepped elsewhere: both continue identically
    world = load_world(WORLDS / "a.yaml")
    acts = actions(7, 300)
    ref = VecEnv(world, 1, seed=2, engine="batched")
    ref.reset()
    for a in acts[:150]:
        ref.step(a)
    one = VecEnv(world, 1, seed=2, engine="single")
    one.reset(np.array([5]))
    for a in acts[:20]:
        one.step(a)
    one.load_state_dict(ref.state_dict())
    for t, a in enumerate(acts[150:]):
        assert_same_step(ref.step(a), one.step(a), ref, one, f"step {150 + t}")


@pytest.mark.slow
def test_single_engine_without_autoreset_stops_like_the_batched_one():
    world = load_world(WORLDS / "tiny.yaml")
    envs = [VecEnv(world, 1, seed=1, autoreset=False, engine=e) for e in ("batched", "single")]
    for e in envs:
        e.reset()
    ended = 0
    for t, a in enumerate(actions(1, 400)):
        r1, r2 = envs[0].step(a), envs[1].step(a)
        assert_same_step(r1, r2, *envs, f"step {t}")
        ended += r1.episodes is not None
    assert ended == 1 and envs[1].done[0]


@pytest.mark.parametrize("engine,b", [("single", 2), ("numba", 1)])
def test_unknown_or_misused_engines_are_refused(engine, b):
    with pytest.raises(ValueError, match="engine"):
        VecEnv(load_world(WORLDS / "tiny.yaml"), b, engine=engine)


def test_where_math_trig_differs_one_world_keeps_the_batched_engine(monkeypatch):
    import navrl.engine.env as env_module

    monkeypatch.setattr(env_module, "trig_agrees", lambda: False)
    world = load_world(WORLDS / "tiny.yaml")
    assert VecEnv(world, 1).engine == "batched"
    with pytest.raises(ValueError, match="NumPy's bits"):
        VecEnv(world, 1, engine="single")


@settings(max_examples=200, deadline=None)
@given(key=st.integers(0, 2**64 - 1), stream=st.integers(0, 5), counter=st.integers(0, 2**40))
def test_uniform1_is_uniform_for_one_draw(key, stream, counter):
    arr = crng.uniform(np.array([key], np.uint64), stream, np.array([counter], np.uint64))
    assert crng.uniform1(key, stream, counter) == arr[0]


@settings(max_examples=300, deadline=None)
@given(a=st.floats(-50, 50), b=st.floats(-50, 50))
def test_python_float_remainder_and_floor_are_numpys(a, b):
    # the scalar bearing and levels use Python's % and math.floor in place of np.remainder and
    # np.floor: both are fmod-based with the same sign rule, and floor is exact
    two_pi = 2 * math.pi
    assert (a + math.pi) % two_pi == np.remainder(np.float64(a) + math.pi, two_pi)
    assert math.floor(a / 0.2 + 1e-9) == np.floor(np.float64(a) / 0.2 + 1e-9)

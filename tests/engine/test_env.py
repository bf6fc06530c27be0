"""The batched environment: closed-form moves, determinism, batch independence, contact."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support import WORLDS, make_world

from navrl.engine.env import VecEnv
from navrl.spaces import FS, GOAL, SUCCESS, TIMEOUT
from navrl.world.loader import apply_overrides

EMPTY = {"arena": {"width": 10, "height": 10}, "robot": {"start": {"x": 2, "y": 5}},
         "missions": {"A": [[8, 5]]}}


def empty_world(**over):
    return make_world(over, base=EMPTY)


def test_forward_moves_one_step_length_straight():
    env = VecEnv(empty_world(), 1)
    env.reset()
    env.step(np.array([0]))
    np.testing.assert_allclose(env.sim.pose[0], [2.2, 5.0, 0.0], atol=1e-12)


def test_l30_is_an_arc_of_length_L_turning_30_degrees():
    env = VecEnv(empty_world(), 1)
    env.reset()
    env.step(np.array([1]))
    turn, L = math.radians(30), 0.2
    r = L / turn  # arc radius; centre at (2, 5 + r)
    np.testing.assert_allclose(env.sim.pose[0], [2 + r * math.sin(turn),
                                                 5 + r * (1 - math.cos(turn)), turn],
                               atol=1e-12)


def test_backward_reverses_without_turning():
    env = VecEnv(empty_world(), 1)
    env.reset()
    env.step(np.array([5]))
    np.testing.assert_allclose(env.sim.pose[0], [1.8, 5.0, 0.0], atol=1e-12)


def test_goal_move_faces_the_waypoint_then_steps():
    world = empty_world(**{"missions": {"A": [[5, 9]]}})  # bearing atan2(4, 3)
    env = VecEnv(world, 1)
    env.reset()
    env.step(np.array([GOAL]))
    h = math.atan2(4, 3)
    np.testing.assert_allclose(env.sim.pose[0], [2 + 0.2 * math.cos(h), 5 + 0.2 * math.sin(h), h],
                               atol=1e-12)


def test_go_to_goal_finishes_an_empty_tour_in_the_closed_form_number_of_steps():
    # 6 m straight, d_win 0.3 m: the first step that ends within 0.3 m is step ceil(5.7/0.2)=29
    env = VecEnv(empty_world(), 1, autoreset=False)
    env.reset()
    for _ in range(40):
        r = env.step(np.array([GOAL]))
        if r.episodes is not None:
            break
    assert r.episodes.outcome[0] == SUCCESS
    assert r.episodes.steps[0] == 29
    assert r.episodes.total_reward[0] == pytest.approx(1.0)  # R2 once, nothing else in SS


def test_step_cap_truncates_and_does_not_terminate():
    env = VecEnv(empty_world(**{"episode": {"step_cap": 5}}), 1, autoreset=False)
    env.reset()
    for t in range(5):
        r = env.step(np.array([1]))  # circle on the spot: never arrives, never crashes
    assert r.truncated[0] and not r.terminated[0]
    assert r.episodes.outcome[0] == TIMEOUT


def rollout(env, actions):
    env.reset()
    out = []
    for a in actions:
        r = env.step(a)
        out.append((r.obs.copy(), r.reward.copy(), r.terminated.copy(), r.truncated.copy(),
                    env.sim.center.copy(), env.sim.pose.copy()))
    return out


@pytest.mark.slow
def test_same_seed_same_actions_identical_arrays(room):
    acts = np.random.default_rng(5).integers(0, 7, (300, 3))
    a = rollout(VecEnv(room, 3, seed=11), acts)
    b = rollout(VecEnv(room, 3, seed=11), acts)
    for x, y in zip(a, b):
        for u, v in zip(x, y):
            np.testing.assert_array_equal(u, v)


def test_other_seed_other_layout(room):
    a = VecEnv(room, 2, seed=1)
    b = VecEnv(room, 2, seed=2)
    a.reset(), b.reset()
    assert not np.array_equal(a.sim.center, b.sim.center)


@pytest.mark.slow
def test_changing_world_0_action_leaves_world_1_untouched(room):
    rng = np.random.default_rng(3)
    acts = rng.integers(0, 7, (200, 2))
    other = acts.copy()
    other[:, 0] = (other[:, 0] + 1) % 7
    a = rollout(VecEnv(room, 2, seed=4, autoreset=False), acts)
    b = rollout(VecEnv(room, 2, seed=4, autoreset=False), other)
    for x, y in zip(a, b):
        for u, v in zip(x, y):
            np.testing.assert_array_equal(u[1], v[1])


def test_episode_depends_only_on_seed_and_episode_index(room):
    # episode 5 run as world 0 of a batch of 1 equals episode 5 run as world 2 of a batch of 4
    one = VecEnv(room, 1, seed=9, autoreset=False)
    one.reset(np.array([5]))
    four = VecEnv(room, 4, seed=9, autoreset=False)
    four.reset(np.array([3, 4, 5, 6]))
    np.testing.assert_array_equal(one.sim.center[0], four.sim.center[2])
    for _ in range(50):
        r = one.step(np.array([0]))
        four.step(np.array([3, 3, 0, 3]))
        np.testing.assert_array_equal(one.sim.center[0], four.sim.center[2])
        if r.terminated[0] or r.truncated[0]:
            break
        np.testing.assert_array_equal(one.obs[0], four.obs[2])


@pytest.mark.slow
def test_starts_drawn_ahead_equal_starts_drawn_at_reset(room):
    # autoreset draws episode starts PREFETCH at a time; a start is a pure function of its
    # key, so the run must equal one that draws each start when its episode begins
    acts = np.random.default_rng(6).integers(0, 7, (400, 6))
    ahead = VecEnv(room, 6, seed=12)
    ahead.PREFETCH = 5  # several prefetch batches, and starts left over between them
    plain = VecEnv(room, 6, seed=12)
    plain.PREFETCH = 0
    a, b = rollout(ahead, acts), rollout(plain, acts)
    assert ahead.next_episode > 30  # many resets happened
    for x, y in zip(a, b):
        for u, v in zip(x, y):
            np.testing.assert_array_equal(u, v)
    for k, v in plain.state_dict().items():
        np.testing.assert_array_equal(ahead.state_dict()[k], v, err_msg=k)
    # a reset to other episodes after drawing ahead starts exactly those episodes
    ahead.reset(np.arange(100, 106))
    fresh = VecEnv(room, 6, seed=12)
    fresh.reset(np.arange(100, 106))
    np.testing.assert_array_equal(ahead.sim.center, fresh.sim.center)
    np.testing.assert_array_equal(ahead.obs, fresh.obs)


@pytest.mark.slow
def test_final_zone_is_the_zone_of_the_state_reached_before_any_reset(room):
    from navrl.engine.perception import zone

    env = VecEnv(room, 16, seed=5)
    env.reset()
    rng = np.random.default_rng(2)
    ends = 0
    for _ in range(300):
        r = env.step(rng.integers(0, 6, 16))
        reached = zone(env.last_scan.sector_range.min(-1), room.sensors.range,
                       room.thresholds.d_cozy)
        np.testing.assert_array_equal(r.final_zone, reached)
        if r.episodes is not None:
            ends += len(r.episodes)
    assert ends > 10  # resets happened, so obs / zone and final_obs / final_zone differed


@pytest.mark.slow
def test_a_subset_steps_its_worlds_exactly_as_the_whole_batch(room):
    acts = np.random.default_rng(7).integers(0, 7, (160, 6))
    full = VecEnv(room, 6, seed=13, autoreset=False)
    full.reset()
    for a in acts[:40]:
        full.step(a)
    rows = np.array([1, 4, 5])
    part = full.subset(rows)
    for a in acts[40:]:
        r_full, r_part = full.step(a), part.step(a[rows])
        np.testing.assert_array_equal(r_part.obs, r_full.obs[rows])
        np.testing.assert_array_equal(r_part.reward, r_full.reward[rows])
        np.testing.assert_array_equal(part.sim.center, full.sim.center[rows])
        np.testing.assert_array_equal(part.done, full.done[rows])


def test_random_obstacles_never_overlap_and_keep_clear_of_start_and_waypoints(room):
    env = VecEnv(room, 256, seed=0)
    env.reset()
    c, b = env.sim.center, env.sim.bound
    gap = room.dynamic.random.clearance
    d = np.linalg.norm(c[:, :, None] - c[:, None], axis=-1) + np.eye(c.shape[1]) * 1e9
    assert (d - b[:, :, None] - b[:, None] >= gap - 1e-9).all()
    keep = np.array([[1, 1], [8, 2], [8, 8], [2, 8]])
    rand = env.layout.random
    dk = np.linalg.norm(c[:, rand, None] - keep, axis=-1)
    assert (dk - b[:, rand, None] >= gap + room.thresholds.d_win - 1e-9).all()


@pytest.mark.slow
def test_obstacles_move_and_stay_inside_the_arena(room):
    env = VecEnv(room, 64, seed=0)
    env.reset()
    c0 = env.sim.center.copy()
    for _ in range(200):
        env.step(np.full(64, 2))  # spin: the robot stays near the start
    moved = np.linalg.norm(env.sim.center - c0, axis=-1)[:, env.layout.random]
    assert moved.mean() > 0.5
    c, b = env.sim.center, env.sim.bound
    assert (c - b[..., None] >= -1e-9).all() and (c + b[..., None] <= 10 + 1e-9).all()


def test_a_thin_pole_between_two_rays_is_still_a_collision():
    # one ray per sector, 30 deg apart. After one F step the robot is at (2.2, 5); a 1 cm pole
    # 0.24 m away at 15 deg lies between the rays at 0 and 30 deg (it spans +-2.4 deg), so every
    # ray misses it, yet the robot's centre is 0.23 m <= d_col from its surface: a collision.
    pole = [2.2 + 0.24 * math.cos(math.radians(15)), 5 + 0.24 * math.sin(math.radians(15))]
    world = empty_world(**{"sensors": {"rays_per_sector": 1}, "obstacles": [
        {"shape": "cylinder", "radius": 0.01, "center": pole}]})
    env = VecEnv(world, 1, autoreset=False)
    env.reset()
    r = env.step(np.array([0]))
    assert (env.last_scan.ray_range[0] >= world.sensors.range).all()  # the rays see nothing
    assert env.clearance[0] == pytest.approx(0.23)
    assert r.state_class[0] == FS and r.terminated[0]


@pytest.mark.slow
def test_sector_range_below_d_col_means_failure(room):
    env = VecEnv(room, 128, seed=3)
    env.reset()
    rng = np.random.default_rng(0)
    seen = 0
    for _ in range(300):
        r = env.step(rng.integers(0, 6, 128))
        close = env.last_scan.sector_range.min(-1) <= room.thresholds.d_col
        seen += close.sum()
        assert (r.state_class[close] == FS).all()
    assert seen > 0  # the property was exercised


@pytest.mark.slow
@pytest.mark.parametrize("noise", [0.0, 0.1])
def test_culled_sensing_equals_casting_every_ray_at_every_shape(room, noise):
    # the scanner skips (world, shape) pairs beyond range when B >= cull_from; the observations,
    # sector ranges and wall flags must be exactly those of the dense cast. With range noise a
    # ray that sees nothing can read below range: its sector's wall flag must not depend on
    # which out-of-range shapes were cast (it once did: culled said wall, dense said not).
    room = apply_overrides(room, [f"sensors.noise_std={noise}"])
    acts = np.random.default_rng(8).integers(0, 7, (150, 32))
    dense = VecEnv(room, 32, seed=2)
    dense.scanner.cull_from = 10**9
    culled = VecEnv(room, 32, seed=2)
    assert culled.num_worlds >= culled.scanner.cull_from
    dense.reset(), culled.reset()
    for a in acts:
        r1, r2 = dense.step(a), culled.step(a)
        np.testing.assert_array_equal(r1.obs, r2.obs)
        np.testing.assert_array_equal(dense.sector_range, culled.sector_range)
        np.testing.assert_array_equal(dense.wall, culled.wall)
        np.testing.assert_array_equal(r1.reward, r2.reward)


def moving_world(motion: dict):
    return empty_world(**{"dynamic": {"obstacles": [
        {"shape": "cylinder", "center": [5, 8], "radius": 0.3, "motion": motion}]},
        "episode": {"dt": 0.25, "step_cap": 500}, "robot": {"start": {"x": 1, "y": 1}},
        "missions": {"A": [[9, 1]]}})


def test_bounce_reverses_at_the_arena_edge_and_keeps_its_speed():
    # 0.25 m/step toward +x from x = 5: steps 1..18 reach 9.5; the 19th would pass 9.7 = 10 - r
    env = VecEnv(moving_world({"kind": "bounce", "speed": 1.0, "heading_deg": 0}), 1,
                 autoreset=False)
    env.reset()
    slot = env.layout.random.size - 1
    xs = []
    for _ in range(40):
        env.step(np.array([2]))  # L60 keeps the robot circling near its start
        xs.append(env.sim.center[0, slot, 0])
    xs = np.array(xs)
    assert xs.max() == pytest.approx(9.5) and (xs <= 9.7 + 1e-12).all()
    moved = np.abs(np.diff(xs))
    assert ((np.isclose(moved, 0.25)) | (moved == 0)).all()  # full steps, or the refused one
    assert (moved == 0).sum() == 1 and xs[-1] < 9.5  # one refused step, then back leftwards
    np.testing.assert_allclose(np.abs(env.sim.velocity[0, slot]), [1.0, 0.0], atol=1e-12)


def test_bounce_off_the_arena_edge_keeps_the_other_component_with_a_wall_elsewhere():
    # heading 150 deg toward the left edge, under a wall it never reaches: only vx reverses.
    # (taking wall 0's normal when no wall blocked would flip vy too)
    world = make_world({"walls": [{"start": [0.5, 8], "end": [3, 8]}],
                        "dynamic": {"obstacles": [{"shape": "cylinder", "center": [1.5, 5],
                                                   "radius": 0.3, "motion": {
                                                       "kind": "bounce", "speed": 1.0,
                                                       "heading_deg": 150}}]},
                        "episode": {"dt": 0.25, "step_cap": 500},
                        "robot": {"start": {"x": 8, "y": 2}}, "missions": {"A": [[9, 1]]}},
                       base=EMPTY)
    env = VecEnv(world, 1, autoreset=False)
    env.reset()
    slot = env.layout.random.size - 1
    v0 = env.sim.velocity[0, slot].copy()
    for _ in range(8):  # x falls 0.2165 a step from 1.5: blocked at the 6th (x < 0.3)
        env.step(np.array([2]))
    np.testing.assert_allclose(env.sim.velocity[0, slot], [-v0[0], v0[1]], atol=1e-12)


def test_patrol_visits_its_points_in_a_loop():
    # (5, 8) -> (8, 8) -> (5, 8): 3 m each way at 0.25 m per step
    env = VecEnv(moving_world({"kind": "patrol", "speed": 1.0, "points": [[8, 8], [5, 8]]}), 1,
                 autoreset=False)
    env.reset()
    slot = env.layout.random.size - 1
    pos = []
    for _ in range(24):
        env.step(np.array([2]))
        pos.append(env.sim.center[0, slot].copy())
    np.testing.assert_allclose(pos[11], [8, 8], atol=1e-12)
    np.testing.assert_allclose(pos[23], [5, 8], atol=1e-12)


def test_limited_goal_move_turns_at_most_the_limit_along_an_arc():
    # waypoint straight behind: unlimited, the robot faces it and steps; limited to 60 deg,
    # it drives the same arc as L60 or R60 (which one: the wrap puts -180 deg on the right)
    behind = {"missions": {"A": [[0.5, 5]]}}
    env = VecEnv(empty_world(**behind, **{"robot": {"start": {"x": 2, "y": 5},
                                                     "goal_turn_max_deg": 60}}), 1)
    ref = VecEnv(empty_world(**behind), 1)
    env.reset(), ref.reset()
    env.step(np.array([GOAL]))
    ref.step(np.array([4]))  # R60
    np.testing.assert_allclose(env.sim.pose[0], ref.sim.pose[0], atol=1e-12)
    free = VecEnv(empty_world(**behind), 1)
    free.reset()
    free.step(np.array([GOAL]))
    np.testing.assert_allclose(free.sim.pose[0], [1.8, 5.0, -math.pi], atol=1e-12)


def test_episode_records_carry_their_missions_waypoint_count():
    world = make_world({"missions": {"A": [[8, 5]], "B": [[8, 5], [2, 8], [8, 8]]},
                        "episode": {"step_cap": 3}}, base=EMPTY)
    env = VecEnv(world, 4, schedule=[(0, "A"), (2, "B")])
    env.reset()
    totals = {}
    for _ in range(3):  # the step cap ends every episode at the third step
        r = env.step(np.zeros(4, np.int64))
        if r.episodes is not None:
            totals.update(zip(r.episodes.episode.tolist(), r.episodes.waypoints_total.tolist()))
    assert totals == {0: 1, 1: 1, 2: 3, 3: 3}


@pytest.mark.slow
@pytest.mark.parametrize("name,overrides", [
    ("a.yaml", ["dynamic.random.motion=bounce", "dynamic.random.speed=[1.0, 2.0]",
                "episode.dt=0.1"]),
    ("a.yaml", ["dynamic.random.count=30"]),
    ("crowded.yaml", ["dynamic.random.speed=[1.0, 2.0]", "episode.dt=0.1"]),
    ("corridor.yaml", []),
])
def test_skipped_obstacle_tests_change_nothing(name, overrides):
    # the reference forgets the test agendas before every step, so every wall and pair test
    # runs (the dense computation); skipping the ones that cannot come true must give the
    # same bits

    from navrl.world.loader import load_world

    world = apply_overrides(load_world(WORLDS / name),
                            overrides)
    fast, dense = VecEnv(world, 16, seed=5), VecEnv(world, 16, seed=5)
    fast.reset(), dense.reset()
    rng = np.random.default_rng(5)
    for t in range(250):
        a = rng.integers(0, 7, 16)
        dense.sim.forget_caches()
        r1, r2 = fast.step(a), dense.step(a)
        np.testing.assert_array_equal(r1.obs, r2.obs, err_msg=f"step {t}")
        np.testing.assert_array_equal(fast.sim.center, dense.sim.center, err_msg=f"step {t}")
        np.testing.assert_array_equal(fast.sim.velocity, dense.sim.velocity, err_msg=f"step {t}")
    assert fast.sim.obstacles.has_agenda  # the fast one did keep its agenda

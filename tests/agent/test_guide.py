"""The navigator's guide: sub-goals on the static map's shortest path. Against the unguided
sensor where nothing stands in the way, a closed-form path round a wall's end, a goal rule
that cannot pass a wall without it, and batching."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support import make_world

from navrl.agent import mlp
from navrl.agent.navigator.subgoals import Guide, align
from navrl.agent.navigator.policy import NavPolicy
from navrl.agent.navigator.observation import GOAL_OUTPUT, N_NAV_ACTIONS, NavSensor, obs_size
from navrl.engine.env import VecEnv
from navrl.run.evaluate import evaluate
from navrl.spaces import SUCCESS
from navrl.world import tour
from navrl.world.schema import Navigator

CLEARANCE = 0.3
# a 10 m room split by a wall from the floor to y = 7: the waypoint lies behind it
WALLED = {"arena": {"width": 10, "height": 10},
          "walls": [{"start": [5, 0], "end": [5, 7]}],
          "dynamic": {"random": {"count": 0}},
          "robot": {"start": {"x": 2, "y": 2, "heading_deg": 0}},
          "missions": {"A": [[8, 2]]}}


def walled(**changes):
    return make_world(changes, base=WALLED)


def test_align_finds_each_key_wherever_it_moved():
    src, hit = align(np.array([5, 9, 7], np.uint64), np.array([7, 1, 5], np.uint64))
    assert hit.tolist() == [True, False, True] and src.tolist() == [2, 0]
    assert not align(np.zeros(0, np.uint64), np.array([3], np.uint64))[1].any()


def test_with_nothing_in_the_way_the_guided_observation_is_the_unguided_one():
    world = make_world({"walls": [], "obstacles": []})
    env = VecEnv(world, 4, 7, engine="batched")
    env.reset()
    plain, guided = NavSensor(world, Navigator()), NavSensor(world, Navigator(guide=True))
    rng = np.random.default_rng(0)
    for _ in range(60):
        a, b = plain.observe(env), guided.observe(env)
        assert np.array_equal(a, b) and not guided.sub_goal.any()
        act = rng.integers(0, N_NAV_ACTIONS, env.num_worlds)
        plain.record(act)
        guided.record(act)
        assert np.array_equal(guided.executed(act), act)
        env.step(act)


def over_a_wall_end(p, c, q, r):
    """The shortest way from p to q round a disc of radius r at c, going round the side away
    from the wall that c ends (p and q below c, the wall between them): tangent, arc,
    tangent, where the arc spans the reflex angle between c->p and c->q less both tangents'."""
    p, c, q = map(np.asarray, (p, c, q))
    dp, dq = np.linalg.norm(p - c), np.linalg.norm(q - c)
    between = 2 * math.pi - math.acos(np.dot(p - c, q - c) / (dp * dq))
    arc = between - math.acos(r / dp) - math.acos(r / dq)
    return math.sqrt(dp * dp - r * r) + math.sqrt(dq * dq - r * r) + r * arc


def test_behind_a_wall_the_sub_goal_is_a_visible_corner_and_the_way_goes_round_its_end():
    world = walled()
    env = VecEnv(world, 1, 0, engine="batched")
    env.reset()
    guide = Guide(world, CLEARANCE)
    guide.update(env)
    assert guide.active[0]
    goal = guide.corners[0, guide.index[0]]
    here = env.sim.pose[0, :2]
    assert goal[1] > 7.0 - 1e-9 or np.hypot(*(goal - [5, 7])) < 1.0  # near the wall's end
    graph = tour.grown_graph(world, CLEARANCE)
    assert graph.clear(here[None], goal[None])[0]  # in sight, clear of the grown wall
    r = world.robot.radius + CLEARANCE
    exact = over_a_wall_end(here, (5.0, 7.0), (8.0, 2.0), r)
    # the graph's polygons circumscribe the round end: at most 0.5 % longer on the arc
    assert exact - 1e-9 <= guide.to_go[0] <= exact + 0.005 * r * math.pi
    assert guide.distance[0] < guide.to_go[0]
    bearing = math.atan2(goal[1] - here[1], goal[0] - here[0]) - env.sim.pose[0, 2]
    assert guide.bearing[0] == pytest.approx(math.remainder(bearing, 2 * math.pi), abs=1e-12)


class GoalRule:
    """GOAL every step, as the navigator's sensor executes it (guided or not)."""

    def __init__(self, world, guide: bool):
        self.sensor = NavSensor(world, Navigator(guide=guide, pf_hint=False))

    def __call__(self, env):
        self.sensor.observe(env)
        goal = np.full(env.num_worlds, GOAL_OUTPUT)
        self.sensor.record(goal)
        return self.sensor.executed(goal)


def test_the_goal_rule_passes_a_wall_with_the_guide_and_never_without_it():
    world = walled(**{"episode.step_cap": 400})
    for guide, expect in ((False, 0), (True, 4)):
        rec = evaluate(world, GoalRule(world, guide), 4, seed=1, worlds=4).records
        assert int((rec.outcome == SUCCESS).sum()) == expect, guide


@pytest.mark.determinism
def test_guided_cases_do_not_depend_on_how_many_run_at_once():
    # the guide's paths are keyed by episode, like the sensor's memory
    world = walled(**{"dynamic.random.count": 3, "episode.step_cap": 150})
    cfg = Navigator(guide=True)
    params = mlp.init_params(obs_size(world, cfg), 16, N_NAV_ACTIONS, "relu",
                             np.random.default_rng(0))
    a = evaluate(world, NavPolicy(params, "relu", cfg), 6, seed=100, worlds=6).records
    b = evaluate(world, NavPolicy(params, "relu", cfg), 6, seed=100, worlds=2).records
    assert np.array_equal(a.outcome, b.outcome) and np.array_equal(a.steps, b.steps)


def test_weights_from_before_the_guide_load_unguided_and_a_guided_file_keeps_it(tmp_path):
    import dataclasses

    from navrl.agent.navigator.policy import navigator_settings

    old = dataclasses.asdict(Navigator())
    del old["guide"], old["guide_clearance"]
    assert navigator_settings({"navigator": old}) == Navigator()
    world = walled()
    cfg = Navigator(guide=True, guide_clearance=0.4)
    params = mlp.init_params(obs_size(world, cfg), 8, N_NAV_ACTIONS, "relu",
                             np.random.default_rng(0))
    NavPolicy(params, "relu", cfg).save(tmp_path / "g.npz", world)
    assert NavPolicy.load(tmp_path / "g.npz").cfg == cfg


def test_the_field_heading_for_sub_goals_leaves_the_pocket_the_plain_field_stays_in():
    from navrl.agent.registry import make_policy

    world = walled(**{"episode.step_cap": 400})
    done = {name: int((evaluate(world, make_policy(name, world), 4, seed=1, worlds=4)
                       .records.outcome == SUCCESS).sum())
            for name in ("potential-field", "potential-field+guide")}
    assert done == {"potential-field": 0, "potential-field+guide": 4}


def _plan_one_row(graphs, p, q):
    """The slow reference: ``path_to`` for one robot on each graph in turn, else straight."""
    for graph in graphs:
        length, points = graph.path_to(tuple(p.tolist()), tuple(q.tolist()))
        if math.isfinite(length):
            return np.array(points[1:], float)
    return np.array([q], float)


@pytest.mark.parametrize("name", ["walled", "maze16"])
def test_planning_many_rows_at_once_gives_each_row_its_own_path(name):
    # every corner the same bits as planning the rows one at a time, on free and blocked
    # starts, waypoints and points off every path (inside walls, outside the arena)
    from support import WORLDS

    from navrl.world.loader import load_world

    world = walled() if name == "walled" else load_world(WORLDS / "heldout" / "maze16.yaml")
    guide = Guide(world, CLEARANCE)
    rng = np.random.default_rng(3)
    w, h = world.arena.width, world.arena.height
    starts = rng.uniform([-0.5, -0.5], [w + 0.5, h + 0.5], (240, 2))
    waypoints = np.array([wp for m in world.missions for wp in m.waypoints], float)
    goals = waypoints[rng.integers(0, len(waypoints), 240)]
    goals[:40] = rng.uniform([0, 0], [w, h], (40, 2))
    corners, count = guide._plan(starts, goals)
    lengths = []
    for r in range(240):
        ref = _plan_one_row(guide.graphs, starts[r], goals[r])
        np.testing.assert_array_equal(corners[r, :count[r]], ref, err_msg=f"row {r}")
        assert np.isnan(corners[r, count[r]:]).all()
        lengths.append(len(ref))
    assert max(lengths) > 3  # some paths turn round several corners

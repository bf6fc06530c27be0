"""The navigator's pieces: the shield against closed-form geometry, its sensing memory against
batching, the world generator, weights that carry their settings, and a short run that learns."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support import WORLDS, make_world

from navrl.agent import mlp
from navrl.agent.navigator.policy import NavPolicy
from navrl.agent.navigator.observation import N_NAV_ACTIONS, NavSensor, cast, obs_size, ray_angles
from navrl.agent.policies import GoToGoalPolicy
from navrl.agent.registry import make_policy
from navrl.agent.settings import apply_weights_settings
from navrl.agent.navigator.shield import Shield
from navrl.agent.weights import load_weights
from navrl.engine.env import VecEnv
from navrl.errors import WeightsError
from navrl.kernels.geometry import arc_endpoint
from navrl.run.evaluate import evaluate, summarize_eval
from navrl.spaces import ACTION_TRAVEL, ACTION_TURN_DEG
from navrl.world import load_world, tour, worldgen
from navrl.world.loader import apply_overrides
from navrl.world.schema import Navigator

F, B, G = 0, 5, 6


def untrained(world, seed=0, hidden=16, **settings):
    cfg = Navigator(**settings)
    params = mlp.init_params(obs_size(world, cfg), hidden, N_NAV_ACTIONS, "relu",
                             np.random.default_rng(seed))
    return NavPolicy(params, "relu", cfg)


def test_shield_refuses_stepping_into_a_hit_and_always_allows_one():
    world = load_world(WORLDS / "a.yaml")
    angles = np.radians(np.concatenate([-90 + 10 * np.arange(19), [180.0]]))
    shield = Shield(world, angles, Navigator(depth=1, prefer=0.0))
    rays = np.full((3, angles.size), world.sensors.range)
    # 0.45 m dead ahead: F's end point (0.2 m ahead) is 0.25 m from it, within d_col + margin
    rays[0, 9] = 0.45
    rays[1] = 0.26  # boxed in all round: nothing keeps the margin, one action is allowed
    mask = shield.mask(rays, np.zeros(3))
    assert not mask[0, F] and mask[0, B]  # no F into it; B (the rear ray sees free) is fine
    assert mask[1].sum() == 1
    assert mask[2].all()


def test_shield_clearance_is_the_distance_from_the_predicted_pose():
    # one hit 1 m dead ahead: F ends 0.2 m ahead (0.8 m from it), B 0.2 m behind (1.2 m)
    world = load_world(WORLDS / "a.yaml")
    angles = np.radians([0.0, 180.0])
    shield = Shield(world, angles, Navigator())
    rays = np.array([[1.0, world.sensors.range]])
    clear = shield.clearance(rays, np.zeros(1))[0]
    assert clear[F] == pytest.approx(0.8) and clear[B] == pytest.approx(1.1)  # B's midpoint


def _escape_by_loop(rays, angles, world, bearing):
    """The depth-2 escape for one row, pose by pose: each first action's end pose, then each
    fixed second action's end point from there, its nearest hit; the best second action."""
    L, rng = world.robot.step_length, world.sensors.range
    hits = [(r * math.cos(a), r * math.sin(a)) for r, a in zip(rays, angles) if r < rng - 1e-9]
    firsts = [(math.radians(t), d * L) for t, d in zip(ACTION_TURN_DEG, ACTION_TRAVEL)]
    firsts.append((bearing, L))  # GOAL: face the waypoint (no turn limit), a straight step
    out = []
    for k, (turn, travel) in enumerate(firsts):
        if k == len(firsts) - 1:
            x1, y1, h1 = travel * math.cos(turn), travel * math.sin(turn), turn
        else:
            x1, y1, h1 = (float(v) for v in arc_endpoint(0.0, 0.0, 0.0, turn, travel))
        best = 0.0
        for turn2, travel2 in firsts[:-1]:
            x2, y2, _ = (float(v) for v in arc_endpoint(x1, y1, h1, turn2, travel2))
            best = max(best, min(math.hypot(x2 - hx, y2 - hy) for hx, hy in hits))
        out.append(best)
    return np.array(out)


def test_shield_escape_prefer_keeps_the_actions_with_room_two_steps_on():
    world = load_world(WORLDS / "a.yaml")
    angles = np.radians(np.concatenate([-105 + 15 * np.arange(15), [150.0, 180.0, 210.0]]))
    rng = np.random.default_rng(5)
    rays = np.where(rng.random((60, angles.size)) < 0.3, rng.uniform(0.4, 1.0, (60, angles.size)),
                    world.sensors.range)  # a few near hits, the rest free
    bearing = rng.uniform(-math.pi, math.pi, 60)
    plain = Shield(world, angles, Navigator(prefer=0.0))
    cfg = Navigator(prefer=0.0, escape_prefer=0.3)
    picky = Shield(world, angles, cfg)
    base, got = plain.mask(rays, bearing), picky.mask(rays, bearing)
    need = world.thresholds.d_col + 2 * cfg.margin + cfg.escape_prefer
    narrowed = 0
    for row in range(rays.shape[0]):
        esc = _escape_by_loop(rays[row], angles, world, bearing[row])
        roomy = base[row] & (esc > need)
        want = roomy if roomy.any() else base[row]
        np.testing.assert_array_equal(got[row], want)
        narrowed += int(want.sum() < base[row].sum())
    assert narrowed >= 3  # the case set exercises the rule


def test_shield_escape_prefer_range_prefers_escapes_only_near_hits_off_the_map():
    """With escape_prefer_range, a row keeps the whole escape preference where a hit the map
    does not explain is within the range, and is masked as with no preference elsewhere."""
    world = make_world({"walls": [], "obstacles": [], "dynamic": {}})  # the map 5 m away
    angles = np.radians(np.concatenate([-105 + 15 * np.arange(15), [150.0, 180.0, 210.0]]))
    rng = np.random.default_rng(7)
    n = 200
    rays = np.where(rng.random((n, angles.size)) < 0.3, rng.uniform(0.4, 1.6, (n, angles.size)),
                    world.sensors.range)
    off = rng.random((n, angles.size)) < 0.5
    bearing = rng.uniform(-math.pi, math.pi, n)
    pose = np.tile([5.0, 5.0, 0.0], (n, 1))

    def mask(**cfg):
        nav = Navigator(prefer=0.0, static_margin=0.05, **cfg)
        return Shield(world, angles, nav).mask(rays, bearing, pose, off)

    everywhere = mask(escape_prefer=0.3)
    nowhere = mask(escape_prefer=0.0)
    # 0.7 m: nearer than the hits the preference reads (two steps on, up to about 1.1 m)
    got = mask(escape_prefer=0.3, escape_prefer_range=0.7)
    near = (off & (rays < 0.7)).any(1)
    np.testing.assert_array_equal(got[near], everywhere[near])
    np.testing.assert_array_equal(got[~near], nowhere[~near])
    differs = (everywhere != nowhere).any(1)
    assert (differs & near).sum() >= 3 and (differs & ~near).sum() >= 3  # both sides tested


def test_shield_escape_prefer_range_without_the_map_reads_every_hit_as_one_that_may_move():
    world = make_world({"walls": [], "obstacles": [], "dynamic": {}})
    angles = np.radians(np.concatenate([-105 + 15 * np.arange(15), [150.0, 180.0, 210.0]]))
    rng = np.random.default_rng(8)
    n = 200
    rays = np.where(rng.random((n, angles.size)) < 0.3, rng.uniform(0.4, 1.6, (n, angles.size)),
                    world.sensors.range)
    bearing = rng.uniform(-math.pi, math.pi, n)

    def mask(**cfg):
        return Shield(world, angles, Navigator(prefer=0.0, **cfg)).mask(rays, bearing)

    everywhere, nowhere = mask(escape_prefer=0.3), mask(escape_prefer=0.0)
    got = mask(escape_prefer=0.3, escape_prefer_range=0.7)
    near = (rays < 0.7).any(1)
    np.testing.assert_array_equal(got[near], everywhere[near])
    np.testing.assert_array_equal(got[~near], nowhere[~near])
    differs = (everywhere != nowhere).any(1)
    assert (differs & near).sum() >= 3 and (differs & ~near).sum() >= 3


def _map_shield(walls, static_margin):
    """A depth-1 shield without buffer in a 10 m room with ``walls``, one ray at ``angle``."""
    world = make_world({"walls": walls, "obstacles": [], "dynamic": {}})
    cfg = Navigator(depth=1, prefer=0.0, margin=0.25, static_margin=static_margin)
    return world, cfg


def test_shield_with_the_map_keeps_from_a_wall_seen_end_on():
    # a wall along the robot's heading line starts 0.4 m ahead: no ray sees its end, F's end
    # point (0.2 m ahead) is 0.2 m from it, inside d_col (0.25 m) + any margin
    world, cfg = _map_shield([{"start": [2.9, 5.0], "end": [6.0, 5.0]}], 0.05)
    angles = np.radians([-15.0, 15.0])  # F is within blind_deg of a ray
    rays = np.full((1, 2), world.sensors.range)
    pose = np.array([[2.5, 5.0, 0.0]])
    on_map = Shield(world, angles, cfg).mask(rays, np.zeros(1), pose)
    blind = Shield(world, angles, Navigator(depth=1, prefer=0.0, margin=0.25))
    assert blind.mask(rays, np.zeros(1))[0, F] and not on_map[0, F]
    # 0.6 m ahead: F's end point keeps 0.4 m > d_col + static_margin (0.3 m)
    assert Shield(world, angles, cfg).mask(rays, np.zeros(1), pose + [[-0.2, 0, 0]])[0, F]


def test_shield_hits_on_the_map_need_the_static_margin_and_others_the_full_one():
    # one ray hits (0.2, 0.45) in the robot's frame: 0.45 m from F's end point (0.2, 0), less
    # than d_col + margin (0.5 m), more than d_col + static_margin (0.3 m)
    pose = np.array([[5.0, 5.0, 0.0]])
    angle, r = math.atan2(0.45, 0.2), math.hypot(0.2, 0.45)
    angles, rays = [0.0, angle], np.array([[8.0, r]])  # a free ray ahead: F is not blind
    wall = [{"start": [3.0, 5.45], "end": [7.0, 5.45]}]  # through the hit point, along x
    world, cfg = _map_shield(wall, 0.05)
    assert Shield(world, angles, cfg).mask(rays, np.zeros(1), pose)[0, F]
    world, cfg = _map_shield(wall, None)  # no map: the wall's hit needs the full margin
    assert not Shield(world, angles, cfg).mask(rays, np.zeros(1))[0, F]
    world, cfg = _map_shield([], 0.05)  # nothing on the map there: a moving obstacle
    assert not Shield(world, angles, cfg).mask(rays, np.zeros(1), pose)[0, F]


def test_shield_clearance_on_the_map_is_the_distance_plus_the_margins_difference():
    # the wall 1 m dead ahead, seen by the one ray: F ends 0.8 m from it, credited
    # margin - static_margin = 0.15 m
    world, cfg = _map_shield([{"start": [6.0, 0.0], "end": [6.0, 10.0]}], 0.1)
    shield = Shield(world, np.radians([0.0]), cfg)
    clear = shield.clearance(np.array([[1.0]]), np.zeros(1), np.array([[5.0, 5.0, 0.0]]))[0]
    assert clear[F] == pytest.approx(0.8 + 0.15)


def test_the_dynamic_hint_repels_from_what_is_off_the_map_only():
    # a wall 1 m to the robot's left and a moving cylinder 1.5 m ahead: the hint's sectors
    # see the cylinder where the env's do and nothing where only the wall is
    world = make_world({"walls": [{"start": [1.0, 6.0], "end": [9.0, 6.0]}], "obstacles": [],
                        "dynamic": {"obstacles": [{"shape": "cylinder", "center": [6.5, 5.0],
                                                   "radius": 0.3,
                                                   "motion": {"kind": "bounce", "speed": 0.1,
                                                              "heading_deg": 90}}]},
                        "robot": {"start": {"x": 5.0, "y": 5.0, "heading_deg": 0}},
                        "missions": {"A": [[8.5, 3.0]]}})
    env = VecEnv(world, 1, 0, engine="batched")
    env.reset()
    sensor = NavSensor(world, Navigator(hint_dynamic=True, guide=True))
    sensor.observe(env)
    hint = sensor._hint_sectors(env, sensor.rays)[0]
    seen = env.sector_range[0]
    ahead = 3  # the middle sector
    assert hint[ahead] == seen[ahead] < world.sensors.range  # the cylinder
    left = seen < world.sensors.range
    left[ahead] = False
    assert left.any() and np.all(hint[left] == world.sensors.range)  # the wall, unseen
    plain = NavSensor(world, Navigator(guide=True))
    plain.observe(env)
    assert np.array_equal(plain._hint_sectors(env, plain.rays), env.sector_range)


def test_without_rear_rays_reverse_is_blind_and_refused():
    world = load_world(WORLDS / "a.yaml")
    cfg = Navigator(rear_deg=())
    shield = Shield(world, ray_angles(world, cfg), cfg)
    assert not shield.mask(np.full((1, 21), world.sensors.range), np.zeros(1))[0, B]


def test_rear_rays_are_cast_like_the_front_fan():
    # the env's own scan of its front rays, and this module's cast of the same angles, agree
    world = load_world(WORLDS / "a.yaml")
    env = VecEnv(world, 5, 3, engine="batched")
    env.reset()
    for _ in range(30):
        env.step(np.full(5, G))
    front = ray_angles(world, Navigator(rear_deg=()))
    np.testing.assert_allclose(cast(env, np.arange(5), front), env.last_scan.ray_range,
                               rtol=0, atol=1e-12)


def test_sensor_memory_gives_the_range_change_and_previous_action():
    world = load_world(WORLDS / "tiny.yaml")
    env = VecEnv(world, 2, 0, engine="batched")
    env.reset()
    cfg = Navigator(pf_hint=False)
    sensor = NavSensor(world, cfg)
    first = sensor.observe(env)
    n = len(sensor.angles)
    assert (first[:, n:2 * n] == 0).all()  # no change seen at an episode's first step
    before = sensor.rays.copy()
    sensor.record(np.array([F, G]))
    env.step(np.array([F, G]))
    obs = sensor.observe(env)
    want = np.clip((before - sensor.rays) / (2 * world.robot.step_length), -1, 1)
    np.testing.assert_array_equal(obs[:, n:2 * n], want)
    prev = obs[:, -N_NAV_ACTIONS:]
    assert prev[0, F] == 1 and prev[1, G] == 1 and prev.sum() == 2


@pytest.mark.determinism
@pytest.mark.slow
@pytest.mark.parametrize("settings", [{}, {"predict": True, "static_margin": 0.05}])
def test_navigator_cases_do_not_depend_on_how_many_run_at_once(settings):
    # the memory (range changes, previous action, the hits the motion is measured from) is
    # keyed by episode: evaluate's batching and its shrinking of the env cannot change a case
    world = load_world(WORLDS / "tiny.yaml")
    a = evaluate(world, untrained(world, **settings), 6, seed=100, worlds=6).records
    b = evaluate(world, untrained(world, **settings), 6, seed=100, worlds=2).records
    assert np.array_equal(a.outcome, b.outcome) and np.array_equal(a.steps, b.steps)


def test_worldgen_is_seeded_and_valid():
    w1, w2 = worldgen.generate(7), worldgen.generate(7)
    assert w1 == w2 and worldgen.generate(8) != w1
    for s in range(4):
        w = worldgen.generate(s)
        assert 10 <= w.arena.width <= 32 and math.isfinite(tour.tour_length(w, "T"))
    room = worldgen.room_of(load_world(WORLDS / "a.yaml"), 3)
    assert room.walls == load_world(WORLDS / "a.yaml").walls


def test_generated_partitions_span_the_room_with_doorways_the_robot_fits_through():
    for s in range(40):
        walls = worldgen.partitions(np.random.default_rng(s), 20.0, 15.0)
        lines: dict = {}
        for wall in walls:
            across_x = wall["start"][1] == wall["end"][1]  # at fixed y
            axis = 0 if across_x else 1
            lines.setdefault((across_x, wall["start"][1 - axis]), []).append(
                sorted((wall["start"][axis], wall["end"][axis])))
        assert 1 <= len(lines) <= 2
        for (across_x, _), pieces in lines.items():
            pieces.sort()
            ends = [0.0] + [v for p in pieces for v in p] + [20.0 if across_x else 15.0]
            gaps = [q - p for p, q in zip(ends[::2], ends[1::2])]  # before, between, after
            doors = [g for g in gaps if g > 0.3 + 1e-9]
            assert doors and all(g >= 1.3 - 1e-3 for g in doors)
    for s in range(3):  # and a generated world with them is valid and its tour reachable
        w = worldgen.generate(s, doorways=1.0)
        assert math.isfinite(tour.tour_length(w, "T"))


def test_generated_tours_never_use_whole_metre_waypoints():
    # the held-out worlds use whole-metre waypoints; the generator draws them continuously
    for s in range(5):
        pts = np.array(worldgen.generate(s).missions[0].waypoints)
        assert not np.all(pts == np.round(pts))


def test_navigator_weights_carry_their_settings(tmp_path):
    world = apply_overrides(load_world(WORLDS / "a.yaml"), ["sensors.rays_per_sector=5"])
    pol = untrained(world, margin=0.2, rear_deg=(150.0, 210.0))
    path = tmp_path / "nav.npz"
    pol.save(path, world)
    _, meta = load_weights(path)
    plain = apply_weights_settings(load_world(WORLDS / "a.yaml"), meta, str(path))
    assert plain.sensors.rays_per_sector == 5  # the robot it was trained as
    back = make_policy("learned", plain, path)
    assert isinstance(back, NavPolicy) and back.cfg == pol.cfg


@pytest.mark.parametrize("key, value", [("navigator.margin", "0.1"),
                                        ("navigator.static_margin", "0.1"),
                                        ("navigator.predict", "true"),
                                        ("navigator.guide", "false")])
def test_a_set_contradicting_a_navigators_own_settings_is_refused(tmp_path, key, value):
    world = load_world(WORLDS / "a.yaml")
    path = tmp_path / "nav.npz"
    untrained(world, margin=0.25, static_margin=0.05, guide=True).save(path, world)
    _, meta = load_weights(path)
    changed = apply_overrides(world, [f"{key}={value}"])
    with pytest.raises(WeightsError) as info:
        apply_weights_settings(changed, meta, str(path), [key])
    assert key in str(info.value) and "\n" not in str(info.value)
    # the same values given again, and a key that shapes training only, are fine
    same = apply_overrides(world, ["navigator.margin=0.25", "navigator.doorways=0.5"])
    apply_weights_settings(same, meta, str(path), ["navigator.margin", "navigator.doorways"])


# A 10 m room with six wanderers and a two-waypoint tour: the goal rule drives into the
# wanderers (0.10 success on the cases below), untrained networks behind the shield reach the
# tour's end 0.00-0.73 of the time (four initialisations), and 8,000 env steps with the teacher
# throughout learned 0.98-1.00 (training seeds 0-2, about 15 s each).
LEARNING_ROOM = {"arena": {"width": 10, "height": 10},
                 "dynamic": {"random": {"count": 6, "speed": [0.15, 0.3]}},
                 "robot": {"start": {"x": 1.5, "y": 1.5, "heading_deg": 45}},
                 "missions": {"hop": [[8.5, 8.5], [1.5, 8.5]]}}


@pytest.mark.slow
def test_a_short_navigator_run_beats_its_untrained_self_and_the_goal_rule(tmp_path):
    from navrl.run.navtrain import NavTrainer
    from navrl.world.profiles import apply_preset

    world = apply_preset(make_world({}, base=LEARNING_ROOM), "navigator", [
        "train.steps=8000", "navigator.slot_worlds=8", "navigator.slots_generated=0",
        "navigator.slots_room=0", "navigator.teacher_start=1.0", "navigator.teacher_fraction=1.0",
        "agent.hidden=64", "agent.lr=0.001", "agent.batch_size=64", "agent.updates_per_step=1",
        "agent.learning_starts=1000", "agent.explore_decay_steps=4000",
        "train.validate_every=4000", "train.validate_cases=16"])
    NavTrainer(world, tmp_path / "run").run()
    cases = {"episodes": 60, "seed": 777, "worlds": 60}

    def success(policy):
        return summarize_eval(evaluate(world, policy, **cases))["success_rate"]
    trained = success(make_policy("learned", world, tmp_path / "run" / "best.npz"))
    best_untrained = max(success(untrained(world, seed=s, hidden=h))
                         for s in range(4) for h in (16, 64))
    assert trained >= best_untrained + 0.15
    assert trained >= success(GoToGoalPolicy()) + 0.6


# docs/profiles.md quotes this run of the shipped weights; the test holds the two together.
SHIPPED_RUN = ["eval", "a", "--weights", "navigator", "--episodes", "40", "--mission", "A",
               "--seed", "6000"]


@pytest.mark.slow
def test_the_shipped_navigator_reproduces_the_figure_the_docs_quote(capsys, tmp_path):
    import csv
    import json
    import re

    from support import ROOT, run_navrl

    from navrl.cli.common import policy_world
    from navrl.world import bundled

    readme = " ".join((ROOT / "docs" / "profiles.md").read_text().split())
    quoted = re.search(re.escape(f"`navrl {' '.join(SHIPPED_RUN)}`") +
                       r" finishes all (\d+) tours with an SPL of (\d\.\d+)", readme)
    assert quoted, "docs/profiles.md no longer quotes the run"
    tours, spl_text = int(quoted[1]), quoted[2]
    table = tmp_path / "cases.csv"
    code, out, _ = run_navrl(SHIPPED_RUN + ["--json", "--csv", str(table)], capsys)
    got = json.loads(out.splitlines()[0])
    assert code == 0 and got["policy"] == "learned"
    assert (got["success_count"], got["failed_cases"]) == (tours, [])
    # SPL from its definition, by hand: every case succeeded, so it is the mean of
    # optimal / max(path, optimal), the path being the steps times the step length and the
    # optimum the tour's length on the visibility graph (world/tour.py, not the simulator)
    world = policy_world("a", (), None, str(bundled.weights_path("navigator")), ["learned"])
    optimal = tour.tour_length(world, "A")
    with table.open() as f:
        steps = [int(r["steps"]) for r in csv.DictReader(f)]
    assert len(steps) == tours
    spl = math.fsum(optimal / max(n * world.robot.step_length, optimal) for n in steps) / tours
    assert got["spl"] == pytest.approx(spl, rel=1e-12)
    assert round(spl, len(spl_text) - 2) == float(spl_text)  # what the docs say, to its digits

"""The ray caster: its batched form against a slow per-ray reference, its one-world form
against the batched one bit for bit, culling against casting at everything, and the sensors'
range noise on the navigator's rays."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from support import WORLDS
from test_sensors import ray_box, ray_circle, ray_segment

from navrl.agent.navigator.observation import NavSensor, cast, ray_angles
from navrl.engine.env import VecEnv
from navrl.engine.rays import RayCaster, fan_directions, fan_directions1
from navrl.kernels import geometry as geo
from navrl.kernels import rng as crng
from navrl.kernels.geometry import BOX_WIDEN
from navrl.world import load_world
from navrl.world.schema import Navigator

coord = st.floats(0.0, 6.0).map(lambda v: round(v, 9))
angle = st.floats(-math.pi, math.pi).map(lambda v: round(v, 9))
circle = st.tuples(coord, coord, st.floats(0.05, 1.0))
box = st.tuples(coord, coord, st.floats(0.05, 0.8), st.floats(0.05, 0.8), angle)
wall = st.tuples(st.tuples(coord, coord), st.tuples(coord, coord))


@st.composite
def scenes(draw):
    """B worlds of one layout (shared walls, Mc circle slots then Mb box slots, placed per
    world), a robot pose per world and K ray offsets."""
    b = draw(st.integers(1, 4))
    mc, mb = draw(st.integers(0, 4)), draw(st.integers(0, 3))
    walls = draw(st.lists(wall, min_size=0, max_size=4))
    worlds = [(draw(st.lists(circle, min_size=mc, max_size=mc)),
               draw(st.lists(box, min_size=mb, max_size=mb))) for _ in range(b)]
    pose = np.array([draw(st.tuples(coord, coord, angle)) for _ in range(b)])
    offsets = np.array(draw(st.lists(angle, min_size=1, max_size=6)))
    center = np.zeros((b, mc + mb, 2))
    radius, half, heading = np.zeros((b, mc + mb)), np.zeros((b, mc + mb, 2)), \
        np.zeros((b, mc + mb))
    for w, (cs, bs) in enumerate(worlds):
        for i, (x, y, r) in enumerate(cs):
            center[w, i], radius[w, i] = (x, y), r
        for i, (x, y, hx, hy, h) in enumerate(bs):
            center[w, mc + i], half[w, mc + i], heading[w, mc + i] = (x, y), (hx, hy), h
    wa = np.array([a for a, _ in walls], float).reshape(-1, 2)
    wb = np.array([e for _, e in walls], float).reshape(-1, 2)
    caster = RayCaster(wa, wb, slice(0, mc), slice(mc, mc + mb), reach=2.0)
    return dict(caster=caster, walls=walls, worlds=worlds, pose=pose, offsets=offsets,
                center=center, radius=radius, half=half, heading=heading)


def batched(sc, near=None):
    dirs = fan_directions(sc["pose"][:, 2:3], np.cos(sc["offsets"]), np.sin(sc["offsets"]))
    return sc["caster"].cast(sc["pose"][:, :2], dirs, sc["center"], sc["radius"], sc["half"],
                             sc["heading"], near)


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(sc=scenes())
def test_batched_cast_equals_the_per_ray_reference(sc):
    wall_hit, obst_hit = batched(sc)
    dirs = fan_directions(sc["pose"][:, 2:3], np.cos(sc["offsets"]), np.sin(sc["offsets"]))
    far = 100.0  # beyond every distance in the scene: a miss on both sides compares equal
    for w, (circles, boxes) in enumerate(sc["worlds"]):
        x, y, _ = sc["pose"][w]
        for r, (dx, dy) in enumerate(dirs[w]):
            ref_w = min([ray_segment(x, y, dx, dy, *a, *e) for a, e in sc["walls"]],
                        default=math.inf)
            ref_o = min([ray_circle(x, y, dx, dy, *c) for c in circles]
                        + [ray_box(x, y, dx, dy, *bx) for bx in boxes], default=math.inf)
            assert min(wall_hit[w, r], far) == pytest.approx(min(ref_w, far), abs=1e-9)
            assert min(obst_hit[w, r], far) == pytest.approx(min(ref_o, far), abs=1e-9)


def test_a_ray_from_a_point_on_two_walls_hits_at_plus_zero_in_both_forms():
    """From the origin along +x, the wall (0,0)-(0,1) is hit at 0 / 1 = 0.0 and the wall
    (1,1)-(0,0) at 0 / -1 = -0.0 (hypothesis found it): the least of the two is 0.0 in both
    forms, bit for bit."""
    caster = RayCaster(np.array([[0.0, 0.0], [1.0, 1.0]]), np.array([[0.0, 1.0], [0.0, 0.0]]),
                       slice(0, 0), slice(0, 0), reach=2.0)
    empty = np.zeros((1, 0))
    wall_hit, _ = caster.cast(np.zeros((1, 2)), np.array([[[1.0, 0.0]]]), np.zeros((1, 0, 2)),
                              empty, np.zeros((1, 0, 2)), empty)
    one_w, _ = caster.cast1(0.0, 0.0, [1.0], [0.0], range(2), range(0), range(0),
                            [], [], [], [], [], [], [])
    assert np.array(one_w).tobytes() == wall_hit[0].tobytes() == np.zeros(1).tobytes()


@pytest.mark.slow
@settings(max_examples=200, deadline=None)
@given(sc=scenes(), data=st.data())
def test_one_world_cast_is_the_batched_cast_bit_for_bit(sc, data):
    caster, b = sc["caster"], sc["pose"].shape[0]
    wall_hit, obst_hit = batched(sc)
    mc = caster.circles.stop
    m = caster.boxes.stop
    for w in range(b):
        x, y, h = sc["pose"][w].tolist()
        dxs, dys = fan_directions1(h, list(zip(np.cos(sc["offsets"]).tolist(),
                                                np.sin(sc["offsets"]).tolist())))
        hx = (sc["half"][w, :, 0] * BOX_WIDEN).tolist()
        hy = (sc["half"][w, :, 1] * BOX_WIDEN).tolist()
        args = (sc["center"][w, :, 0].tolist(), sc["center"][w, :, 1].tolist(),
                sc["radius"][w].tolist(), np.cos(sc["heading"][w]).tolist(),
                np.sin(sc["heading"][w]).tolist(), hx, hy)
        ws, cs, bs = range(len(sc["walls"])), range(mc), range(mc, m)
        one_w, one_o = caster.cast1(x, y, dxs, dys, ws, cs, bs, *args)
        assert np.array(one_w).tobytes() == wall_hit[w].tobytes()
        assert np.array(one_o).tobytes() == obst_hit[w].tobytes()
        # a subset of the shapes: the nearest hit among those alone
        keep_w = data.draw(st.lists(st.sampled_from(ws), unique=True)) if ws else []
        keep_c = data.draw(st.lists(st.sampled_from(cs), unique=True)) if cs else []
        keep_b = data.draw(st.lists(st.sampled_from(bs), unique=True)) if bs else []
        sub_w, sub_o = caster.cast1(x, y, dxs, dys, keep_w, keep_c, keep_b, *args)
        dirs = np.array([dxs, dys]).T[None]
        ref_w = geo.ray_segments(np.array([[x, y]]), dirs, caster.wall_a[keep_w],
                                 caster.wall_b[keep_w]).min(-1, initial=np.inf)[0]
        ref_o = geo.ray_circles(np.array([[x, y]]), dirs, sc["center"][w:w + 1, keep_c],
                                sc["radius"][w:w + 1, keep_c]).min(-1, initial=np.inf)[0]
        np.minimum(ref_o, geo.ray_boxes(np.array([[x, y]]), dirs, sc["center"][w:w + 1, keep_b],
                                        sc["half"][w:w + 1, keep_b],
                                        sc["heading"][w:w + 1, keep_b]).min(-1, initial=np.inf)[0],
                   out=ref_o)
        ref_w += 0.0  # the caster's zero is +0.0 (a kernel's t = 0 / -1 is -0.0)
        ref_o += 0.0
        assert np.array(sub_w).tobytes() == ref_w.tobytes()
        assert np.array(sub_o).tobytes() == ref_o.tobytes()


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(sc=scenes())
def test_culling_changes_no_hit_within_reach(sc):
    caster = sc["caster"]
    origin = sc["pose"][:, :2]
    mc = caster.circles.stop
    near = (geo.point_segments(origin, caster.wall_a, caster.wall_b)
            if caster.wall_a.size else np.zeros((origin.shape[0], 0)),
            geo.point_circles(origin, sc["center"][:, :mc], sc["radius"][:, :mc]),
            geo.point_boxes(origin, sc["center"][:, mc:], sc["half"][:, mc:],
                            sc["heading"][:, mc:]))
    for culled, dense in zip(batched(sc, near), batched(sc)):
        within = dense <= caster.reach
        assert np.array_equal(culled[within], dense[within])
        assert (culled[~within] > caster.reach).all()


def _noisy(world, std: float, **sensors):
    return dataclasses.replace(world, sensors=dataclasses.replace(world.sensors,
                                                                  noise_std=std, **sensors))


def test_front_rays_cast_after_a_reset_carry_the_sensors_own_noise():
    # after a reset the navigator casts its front fan itself; its sector minima must be what
    # the env's (noisy) sensors reported
    world = _noisy(load_world(WORLDS / "a.yaml"), 0.05)
    env = VecEnv(world, 16, 1, engine="batched")
    env.reset()
    sensor = NavSensor(world, Navigator())
    sensor.observe(env)
    k = sensor.k
    sectors = sensor.rays[:, :k].reshape(16, 7, -1).min(-1)
    assert np.array_equal(sectors, env.sector_range)


def test_rear_rays_get_the_sensors_noise_on_their_own_stream():
    # a range past the arena's diagonal, so that nearly every ray hits a wall within it
    world = _noisy(load_world(WORLDS / "a.yaml"), 0.0, range=30.0)
    std = 0.05
    env = VecEnv(_noisy(world, std), 64, 2, engine="batched")
    clean_env = VecEnv(world, 64, 2, engine="batched")
    env.reset()
    rng = np.random.default_rng(0)
    sensor = NavSensor(env.world, Navigator())
    rear = ray_angles(world, Navigator())[sensor.k:]
    residuals, fronts = [], []
    for _ in range(12):
        env.step(rng.integers(0, 6, 64))
        clean_env.load_state_dict(env.state_dict())
        sensor.observe(env)
        clean = cast(clean_env, np.arange(64), rear)
        ok = (clean > 5 * std) & (clean < world.sensors.range - 5 * std)  # never clipped
        residuals.append((sensor.rays[:, sensor.k:] - clean)[ok])
        # the front fan's noise for the same step and the first rear.size rays
        front_clean = cast(clean_env, np.arange(64), sensor.angles[: rear.size])
        fronts.append(((env.last_scan.ray_range[:, : rear.size] - front_clean),
                       sensor.rays[:, sensor.k:] - clean, ok))
    e = np.concatenate(residuals)
    assert e.size > 2000
    # Gaussian of std 0.05: mean within 4 standard errors of 0, sample std within 10 %
    assert abs(e.mean()) < 4 * std / math.sqrt(e.size)
    assert abs(e.std() / std - 1) < 0.1
    # drawn apart from the front fan's (not the same counters of one stream): uncorrelated
    f = np.concatenate([fr[ok & (np.abs(fr) > 0)] for fr, _, ok in fronts])
    r = np.concatenate([re[ok & (np.abs(fr) > 0)] for fr, re, ok in fronts])
    assert abs(np.corrcoef(f, r)[0, 1]) < 0.15
    # a pure function of (episode, step, ray): a subset of the worlds draws the same
    rows = np.array([3, 17, 40])
    small = env.subset(rows)
    assert np.array_equal(cast(small, np.arange(3), rear, crng.REAR_NOISE),
                          sensor.rays[rows, sensor.k:])


def test_without_noise_the_rear_rays_are_the_noiseless_cast():
    world = load_world(WORLDS / "a.yaml")
    assert world.sensors.noise_std == 0
    env = VecEnv(world, 8, 3, engine="batched")
    env.reset()
    for _ in range(5):
        env.step(np.zeros(8, np.int64))
    rear = ray_angles(world, Navigator())[21:]
    s = env.sim
    ref = np.full((8, rear.size), world.sensors.range)
    for w in range(8):
        x, y, h = s.pose[w]
        for r, a in enumerate(rear):
            dx, dy = math.cos(h + a), math.sin(h + a)
            hits = [ray_segment(x, y, dx, dy, *p, *q)
                    for p, q in zip(env.layout.wall_a, env.layout.wall_b)]
            for i in range(s.center.shape[1]):
                if env.layout.is_circle[i]:
                    hits.append(ray_circle(x, y, dx, dy, *s.center[w, i], s.radius[w, i]))
                else:
                    hits.append(ray_box(x, y, dx, dy, *s.center[w, i], *s.half[w, i],
                                        s.heading[w, i]))
            ref[w, r] = min(min(hits, default=math.inf), world.sensors.range)
    np.testing.assert_allclose(cast(env, np.arange(8), rear, crng.REAR_NOISE), ref,
                               rtol=0, atol=1e-9)


def test_navigator_rays_with_noise_are_the_same_on_both_engines():
    # the one-world engine keeps the keys and step counts the noise is drawn from in the
    # VecEnv's arrays, so the navigator's noisy rays match the batched engine's bit for bit
    world = _noisy(load_world(WORLDS / "a.yaml"), 0.05)
    envs = [VecEnv(world, 1, 4, engine=e) for e in ("single", "batched")]
    sensors = [NavSensor(world, Navigator()) for _ in envs]
    rng = np.random.default_rng(1)
    for env in envs:
        env.reset()
    for _ in range(60):
        a = rng.integers(0, 6, 1)
        obs = [s.observe(env) for s, env in zip(sensors, envs)]
        assert obs[0].tobytes() == obs[1].tobytes()
        for env in envs:
            env.step(a)

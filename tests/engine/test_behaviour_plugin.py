"""Adding an obstacle behaviour without editing navrl/: a toy ``orbit`` defined here, registered,
named by a world file, evaluated with `navrl eval` on both engines (docs/design.md, "Adding an
obstacle behaviour", walks through this file).

``orbit`` turns its velocity by ``speed x dt / RADIUS`` every step, so it circles (a regular
polygon of circumradius about RADIUS) through its start point. ``orbit-batched`` is the same
motion with no one-world form: a single world that uses it runs on the batched engine.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from test_single import assert_same_step

from navrl.cli import cli
from navrl.engine.behaviours import Behaviour, lookup, names, register
from navrl.engine.env import VecEnv
from navrl.engine.single import OneWorld
from navrl.world.loader import load_world, parse_world
from navrl.world.motions import MotionRule

RADIUS = 1.0  # [m] the circle an orbit runs along


class Orbit(Behaviour):
    """Circles through its start point: the velocity turns by speed x dt / RADIUS a step."""

    rule = MotionRule("orbit", doc="circles through its start point")

    def start(self, keys, st):
        # heading_deg (east when not given) at the obstacle's speed
        h = np.nan_to_num(self.layout.travel_heading0[self.cols])
        st["velocity"][:, self.cols] = st["speed"][:, self.cols][..., None] * np.stack(
            [np.cos(h), np.sin(h)], -1)

    def propose(self, sim, cols):
        turn = sim.speed[:, cols] * (sim.dt / RADIUS)
        c, s = np.cos(turn), np.sin(turn)
        v = sim.velocity[:, cols]
        vx, vy = v[..., 0], v[..., 1]
        v = np.stack([c * vx - s * vy, s * vx + c * vy], -1)
        sim.velocity[:, cols] = v
        return sim.center[:, cols] + v * sim.dt, None  # no goal, no arrivals

    def propose1(self, w, nx, ny, arrive):
        k = w.dt / RADIUS
        for i in self.slots1:
            turn = w.speed[i] * k
            c, s = math.cos(turn), math.sin(turn)  # np.cos's bits here (single.trig_agrees)
            vx, vy = w.vx[i], w.vy[i]
            w.vx[i] = rx = c * vx - s * vy
            w.vy[i] = ry = s * vx + c * vy
            w.sim.velocity[0, i] = (rx, ry)  # the one-world engine writes back what it changes
            nx[i] = w.cx[i] + rx * w.dt
            ny[i] = w.cy[i] + ry * w.dt


class OrbitBatched(Orbit):
    """The same motion, batched form only."""

    rule = MotionRule("orbit-batched", doc="orbit, without a one-world form")
    propose1 = None


register(Orbit)
register(OrbitBatched)


def world_file(tmp_path, motion: str = "orbit", random: int = 4) -> str:
    """A room with one listed orbit (heading north) and ``random`` drawn ones."""
    data = {
        "arena": {"width": 10, "height": 10},
        "walls": [{"start": [5, 0], "end": [5, 3]}],
        "dynamic": {
            "obstacles": [{"shape": "cylinder", "center": [7, 5], "radius": 0.3,
                           "motion": {"kind": motion, "speed": 0.3, "heading_deg": 90}}],
            "random": {"count": random, "motion": motion, "speed": [0.2, 0.4]}},
        "robot": {"start": {"x": 1, "y": 1, "heading_deg": 0}},
        "missions": {"A": [[8, 2], [8, 8], [2, 8]]},
        "episode": {"step_cap": 300},
    }
    path = tmp_path / f"{motion}.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


def test_registered_names_are_world_file_motions(tmp_path):
    assert {"static", "bounce", "wander", "patrol", "orbit", "orbit-batched"} <= set(names())
    assert lookup("orbit") is Orbit
    world = load_world(world_file(tmp_path))
    assert world.dynamic.obstacles[0].motion.kind == "orbit"
    assert world.dynamic.random.motion == "orbit"


def test_a_misspelt_motion_gets_a_did_you_mean(tmp_path):
    good = Path(world_file(tmp_path))
    path = str(tmp_path / "orbt.yaml")
    Path(path).write_text(good.read_text().replace("kind: orbit", "kind: orbt"))
    result = CliRunner().invoke(cli, ["check", path])
    assert result.exit_code == 2
    assert "dynamic.obstacles[0].motion.kind" in result.output
    assert "did you mean 'orbit'?" in result.output
    with pytest.raises(KeyError, match="did you mean 'orbit'"):
        lookup("orbt")


def test_an_unhindered_orbit_follows_the_closed_form_polygon():
    # far from everything: centre after k steps = start + dt * sum_t R(t theta) v0, a geometric
    # series in the complex plane
    world = parse_world({
        "arena": {"width": 40, "height": 40},
        "dynamic": {"obstacles": [{"shape": "cylinder", "center": [20, 20], "radius": 0.3,
                                   "motion": {"kind": "orbit", "speed": 0.3,
                                              "heading_deg": 90}}]},
        "robot": {"start": {"x": 2, "y": 2, "heading_deg": 0}},
        "missions": {"A": [[3, 2]]}}, "<test>")
    env = VecEnv(world, 1, engine="batched")
    env.reset()
    dt, speed = world.episode.dt, 0.3
    z = np.exp(1j * speed * dt / RADIUS)  # the turn of a step
    b = dt * speed * 1j * z / (1 - z)  # p_k = p_0 + b (1 - z^k): heading north at the start
    assert abs(b) == pytest.approx(RADIUS, rel=1e-3)  # the polygon's circumradius
    for k in range(1, 60):
        env.sim.move_obstacles()
        expect = 20 + 20j + b * (1 - z ** k)
        assert env.sim.center[0, 0] == pytest.approx([expect.real, expect.imag], abs=1e-9), k


def test_both_engines_give_the_same_bits(tmp_path):
    world = load_world(world_file(tmp_path))
    for seed in (1, 2):
        e1 = VecEnv(world, 1, seed=seed, engine="batched")
        e2 = VecEnv(world, 1, seed=seed, engine="single")
        assert e2.engine == "single"
        np.testing.assert_array_equal(e1.reset(), e2.reset())
        rng = np.random.default_rng(seed)
        moved = False
        for t, a in enumerate(rng.integers(0, 7, (400, 1))):
            assert_same_step(e1.step(a), e2.step(a), e1, e2, f"seed {seed} step {t}")
            moved |= bool(np.any(e1.sim.velocity != 0))
        assert moved


def eval_json(path: str, worlds: int, monkeypatch) -> tuple[dict, int]:
    """`navrl eval PATH --policy goal --episodes 6 --worlds N --json` in this process: its
    summary (without the wall time) and how many steps the one-world engine took."""
    calls = []
    step = OneWorld.step
    monkeypatch.setattr(OneWorld, "step", lambda self, a: (calls.append(1), step(self, a))[1])
    result = CliRunner().invoke(cli, ["eval", path, "--policy", "goal", "--episodes", "6",
                                      "--worlds", str(worlds), "--json"])
    monkeypatch.undo()
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    summary.pop("elapsed_s")
    return summary, len(calls)


def test_navrl_eval_gives_the_same_cases_on_either_engine(tmp_path, monkeypatch):
    path = world_file(tmp_path)
    one, one_world_steps = eval_json(path, 1, monkeypatch)  # one world: the one-world engine
    batched, batched_steps = eval_json(path, 3, monkeypatch)
    assert one_world_steps > 0 and batched_steps == 0
    assert one == batched
    assert one["episodes"] == 6


def test_without_a_one_world_form_one_world_runs_batched_and_check_says_so(tmp_path,
                                                                         monkeypatch):
    path = world_file(tmp_path, "orbit-batched")
    world = load_world(path)
    assert VecEnv(world, 1).engine == "batched"
    with pytest.raises(ValueError, match="'orbit-batched' has none"):
        VecEnv(world, 1, engine="single")
    result = CliRunner().invoke(cli, ["check", path])
    assert result.exit_code == 0, result.output
    assert "one world runs on the batched engine (no one-world form for motion " \
           "orbit-batched)" in result.output
    result = CliRunner().invoke(cli, ["check", "--json", path])
    summary = json.loads(result.stdout)
    assert summary["one_world_engine"] is False
    assert summary["batched_only_motions"] == ["orbit-batched"]
    # the same motion as orbit: the same cases, with no step on the one-world engine
    fallback, one_world_steps = eval_json(path, 1, monkeypatch)
    orbit, _ = eval_json(world_file(tmp_path), 1, monkeypatch)
    assert one_world_steps == 0
    assert fallback == orbit


def test_check_says_nothing_of_engines_for_worlds_with_one_world_forms(tmp_path):
    result = CliRunner().invoke(cli, ["check", world_file(tmp_path)])
    assert result.exit_code == 0 and "batched engine" not in result.output
    assert json.loads(CliRunner().invoke(cli, ["check", "--json", world_file(tmp_path)]
                                         ).stdout)["one_world_engine"] is True

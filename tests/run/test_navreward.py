"""The navigator's reward (run/navtrain.py) term by term on hand-computed cases:

    reward_waypoint [waypoint reached] + reward_collision [collision]
    + reward_progress * progress [no collision] - reward_step
    - reward_discomfort * clip((discomfort_range - nearest) / (discomfort_range - d_col), 0, 1)
      [no collision]

progress: the metres gained toward the waypoint (all the way, where it was reached: the
distance before the step); with the guide, along its path, and 0 on an episode's last step
unless a waypoint was reached. nearest: the nearest sensed range of the state reached, the
front sectors and, where the episode goes on, the rear rays too (after a reset they are the
next episode's).
"""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from support import make_world

from navrl.run.navmix import Group, reward_sum, reward_terms
from navrl.run.navtrain import NavTrainer
from navrl.spaces import CS, FS, WS
from navrl.world.schema import Navigator

NAV = Navigator()
D_COL = 0.25  # the thresholds' default; discomfort falls from 1 at d_col to 0 at 0.8 m


def terms(nav=NAV, *, reached=False, collided=False, terminated=False, truncated=False,
          before, after, sectors=5.0, rays=5.0, guide_to_go=None) -> dict:
    """The trainer's reward terms of one world's step, from what that step's scan and sensor say:
    distance to go ``before`` / ``after`` the step (the scan's waypoint distance, or with
    ``guide_to_go`` the guide's way to go after it), the nearest sector range and the nearest
    of the navigator's rays."""
    cls = WS if reached else FS if collided else CS
    res = SimpleNamespace(state_class=np.array([cls]), terminated=np.array([terminated]),
                          truncated=np.array([truncated]))
    scan = SimpleNamespace(target_distance=np.array([after]),
                           sector_range=np.array([[5.0, 5.0, sectors, 5.0, 5.0, 5.0, 5.0]]))
    guided = guide_to_go is not None
    sensor = SimpleNamespace(guide=object() if guided else None,
                             to_go=np.array([guide_to_go if guided else after]),
                             rays=np.array([[5.0, rays, 5.0]]))
    group = SimpleNamespace(world=SimpleNamespace(thresholds=SimpleNamespace(d_col=D_COL)),
                            env=SimpleNamespace(last_scan=scan), sensor=sensor)
    return reward_terms(nav, group, res, np.array([before]))


def reward(nav=NAV, **case) -> float:
    """The trainer's reward of one world's step: its terms' sum."""
    return float(reward_sum(terms(nav, **case))[0])


STEP = 0.02  # reward_step's default
CASES = {
    # progress: 3.0 m to go, then 2.85 m
    "progress": (dict(before=3.0, after=2.85), 0.15 - STEP),
    "moving away": (dict(before=3.0, after=3.1), -0.1 - STEP),
    # a waypoint 0.3 m away reached: the scan already measures the next one, 6 m on
    "waypoint": (dict(reached=True, before=0.3, after=6.0), 10 + 0.3 - STEP),
    # the tour's last waypoint ends the episode: the rear rays are the next episode's
    "last waypoint": (dict(reached=True, terminated=True, before=0.3, after=0.1, rays=0.3),
                      10 + 0.3 - STEP),
    # a collision replaces progress and discomfort
    "collision": (dict(collided=True, terminated=True, before=3.0, after=2.9, sectors=0.2),
                  -20 - STEP),
    # nearest 0.525 m: (0.8 - 0.525) / (0.8 - 0.25) = 0.5
    "discomfort, front sector": (dict(before=3.0, after=3.0, sectors=0.525), -STEP - 0.5),
    "discomfort, rear ray": (dict(before=3.0, after=3.0, rays=0.525), -STEP - 0.5),
    "discomfort, the nearer of both": (dict(before=3.0, after=3.0, sectors=0.69, rays=0.525),
                                       -STEP - 0.5),
    "discomfort at most 1": (dict(before=3.0, after=3.0, sectors=0.1), -STEP - 1.0),
    "no discomfort beyond its range": (dict(before=3.0, after=3.0, sectors=0.81, rays=0.9),
                                       -STEP),
    # the cap ends the episode: the rear rays (the next episode's) are not read
    "timeout": (dict(truncated=True, before=3.0, after=2.9, rays=0.3), 0.1 - STEP),
    # with the guide: the way to go along its path, 4.0 m then 3.8 m (the straight-line
    # distance to the waypoint, 3.0 m, is not it)
    "guide: progress along the path": (dict(before=4.0, after=3.0, guide_to_go=3.8),
                                       0.2 - STEP),
    # the guide's way after an episode's end is the next episode's
    "guide: timeout": (dict(truncated=True, before=4.0, after=3.0, guide_to_go=9.0), -STEP),
    "guide: waypoint": (dict(reached=True, before=0.3, after=6.0, guide_to_go=7.5),
                        10 + 0.3 - STEP),
    "guide: collision": (dict(collided=True, terminated=True, before=4.0, after=3.0,
                              guide_to_go=9.0), -20 - STEP),
}


@pytest.mark.parametrize("case", CASES)
def test_the_default_reward_on_hand_computed_steps(case):
    kwargs, want = CASES[case]
    assert reward(**kwargs) == pytest.approx(want, abs=1e-12)


# every weight set off its default; discomfort_range 1.25 makes its denominator 1.0
OWN = replace(NAV, reward_waypoint=5.0, reward_collision=-7.0, reward_progress=2.0,
              reward_step=0.1, reward_discomfort=3.0, discomfort_range=1.25)


@pytest.mark.parametrize("kwargs, want", [
    (dict(reached=True, before=0.3, after=6.0, sectors=0.75), 5 + 2 * 0.3 - 0.1 - 3 * 0.5),
    (dict(before=2.0, after=1.75, rays=1.0), 2 * 0.25 - 0.1 - 3 * 0.25),
    (dict(collided=True, terminated=True, before=2.0, after=1.9, sectors=0.2), -7 - 0.1),
], ids=["waypoint", "progress and discomfort", "collision"])
def test_each_weight_scales_its_own_term(kwargs, want):
    assert reward(OWN, **kwargs) == pytest.approx(want, abs=1e-12)


def test_a_step_the_cap_cuts_is_rewarded_as_the_same_step_uncut():
    """The waypoint distance after a timeout step is the state reached's, not the next
    episode's start: two copies of one open world, one with a step cap of 3, get the same
    reward for the third step."""
    open_room = {"arena": {"width": 20, "height": 20}, "robot": {"start": {"x": 3, "y": 10,
                                                                          "heading_deg": 0}},
                 "missions": {"A": [[17, 10]]}}
    rewards = []
    for cap in (3, None):
        world = make_world({"episode.step_cap": cap} if cap else {}, base=open_room)
        group = Group("own", world, 1, seed=0, mission="A")
        for _ in range(3):
            before = group.sensor.to_go.copy()
            act = np.array([0])  # forward, along the line to the waypoint
            group.sensor.record(act)
            res = group.env.step(group.sensor.executed(act))
            group.obs = group.sensor.observe(group.env)
            r = reward_sum(reward_terms(world.navigator, group, res, before))
        assert bool(res.truncated[0]) == (cap == 3)
        rewards.append(float(r[0]))
    step_length = world.robot.step_length
    # straight at the waypoint in open space: each step gains one step length, no discomfort
    assert rewards[0] == rewards[1] == pytest.approx(step_length - world.navigator.reward_step)


@pytest.mark.parametrize("case, want", [
    (dict(before=3.0, after=2.85), {"progress": 0.15, "step": -STEP}),
    (dict(reached=True, before=0.3, after=6.0), {"waypoint": 10.0, "progress": 0.3,
                                                   "step": -STEP}),
    (dict(collided=True, terminated=True, before=3.0, after=2.9, sectors=0.2),
     {"collision": NAV.reward_collision, "step": -STEP}),
    # discomfort at 0.525 m: halfway from 0.8 m down to d_col = 0.25 m
    (dict(before=3.0, after=3.0, rays=0.525), {"step": -STEP,
                                                "discomfort": -0.5 * NAV.reward_discomfort}),
], ids=["progress", "waypoint", "collision", "discomfort"])
def test_each_term_is_its_rule_alone_and_the_rest_are_zero(case, want):
    from navrl.run.navmix import REWARD_TERMS

    got = {name: float(np.sum(v)) for name, v in terms(**case).items()}
    assert list(got) == list(REWARD_TERMS)
    for name in REWARD_TERMS:
        assert got[name] == pytest.approx(want.get(name, 0.0), abs=1e-12), name


def test_progress_csv_sums_each_term_over_its_steps_and_worlds(tmp_path):
    """The r_ columns add up what the run's steps earned: their sum over the rows is the sum
    of every step's reward, which the replay grid keeps."""
    import csv

    from navrl.run.navmix import REWARD_TERMS
    from navrl.world.profiles import apply_preset

    room = {"arena": {"width": 10, "height": 10}, "dynamic": {"random": {"count": 2}},
            "robot": {"start": {"x": 1.5, "y": 1.5, "heading_deg": 45}},
            "missions": {"hop": [[8.5, 8.5], [1.5, 8.5]]}}
    world = apply_preset(make_world({}, base=room), "navigator", [
        "train.steps=800", "navigator.slot_worlds=2", "navigator.slots_generated=0",
        "navigator.slots_room=0", "agent.hidden=8", "agent.batch_size=8",
        "agent.learning_starts=100000", "train.validate_every=null"])
    trainer = NavTrainer(world, tmp_path / "run", background=False)
    trainer.run()
    with (tmp_path / "run" / "progress.csv").open() as f:
        rows = list(csv.DictReader(f))
    logged = sum(float(r[f"r_{t}"]) for r in rows for t in REWARD_TERMS)
    steps = int(rows[-1]["env_steps"]) // trainer.n_worlds
    stored = float(np.sum(trainer.replay.rew[:steps], dtype=np.float64))
    assert logged == pytest.approx(stored, rel=1e-5)
    assert any(float(r["r_step"]) < 0 for r in rows)

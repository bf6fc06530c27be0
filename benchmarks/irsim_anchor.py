"""ir-sim's anchor scenario, timed: the peer that ``sim_speed.py`` holds navrl against.

The scenario (worlds/anchor.yaml is the same room in navrl's terms): a 10 x 10 m world with
its four boundary walls, steps of 0.1 s; one diff-drive robot (circle, r 0.2 m, from (1, 1),
speeds up to 1 m/s and 1.5 rad/s) with a 7-beam lidar over 180 deg and 3 m; 7 moving
obstacles, 4 omnidirectional circles (r 0.4 m, 0.5 m/s) and 3 diff-drive rectangles
(0.6 x 0.4 m), each wandering to random goals in [0.5, 9.5]^2 (ir-sim's ``dash`` behaviour),
started at random places at least 0.8 m apart; a robot that collides stops, the obstacles never
do. The timed loop is what an RL loop does with it: step with a pre-drawn random (v, w), read
the lidar, reset when the robot collides. Needs ``pip install ir-sim``.

    python benchmarks/irsim_anchor.py --steps 2000 --repeats 3    # one JSON line
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

MOVING = 7


def scenario(moving: int = MOVING) -> dict:
    """The ir-sim world file as data."""
    wander = {"name": "dash", "wander": True,
              "range_low": [0.5, 0.5, -3.14], "range_high": [9.5, 9.5, 3.14]}
    spread = {"name": "random", "range_low": [1.5, 1.5, -3.14],
              "range_high": [8.5, 8.5, 3.14], "min_distance": 0.8}
    corners = [[0, 0], [10, 0], [10, 10], [0, 10]]
    walls = [{"shape": {"name": "linestring", "vertices": [a, b]}, "state": [0, 0, 0]}
             for a, b in zip(corners, corners[1:] + corners[:1])]
    circles = {"number": (moving + 1) // 2, "kinematics": {"name": "omni"},
               "distribution": spread, "behavior": wander, "vel_max": [0.5, 0.5],
               "vel_min": [-0.5, -0.5], "shape": {"name": "circle", "radius": 0.4}}
    boxes = {"number": moving // 2, "kinematics": {"name": "diff"}, "distribution": spread,
             "behavior": wander, "vel_max": [0.5, 1.0],
             "shape": {"name": "rectangle", "length": 0.6, "width": 0.4}}
    lidar = {"type": "lidar2d", "range_min": 0, "range_max": 3, "angle_range": math.pi,
             "number": 7, "noise": False}
    return {
        "world": {"height": 10, "width": 10, "step_time": 0.1, "sample_time": 0.1,
                  "offset": [0, 0], "collision_mode": "unobstructed_obstacles",
                  "control_mode": "auto"},
        "robot": [{"kinematics": {"name": "diff"}, "shape": {"name": "circle", "radius": 0.2},
                   "state": [1, 1, 0], "goal": [9, 9, 0], "vel_max": [1.0, 1.5],
                   "sensors": [lidar]}],
        "obstacle": walls + [group for group in (circles, boxes) if group["number"]],
    }


def timed(steps: int, repeats: int) -> dict:
    """env-steps/s of the loop, ``repeats`` runs of ``steps`` after a warm-up of 50."""
    import irsim

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "anchor.yaml"
        path.write_text(yaml.safe_dump(scenario()))
        env = irsim.make(str(path), headless=True, log_level="ERROR", seed=1)
    draws = np.random.default_rng(0)
    actions = np.stack([draws.uniform(0.0, 1.0, steps), draws.uniform(-1.5, 1.5, steps)], 1)
    actions = [a.reshape(2, 1) for a in actions]

    def run(n: int) -> None:
        for action in actions[:n]:
            env.step(action)
            env.get_lidar_scan()
            if env.robot.collision:
                env.reset()

    run(50)
    rates = []
    for _ in range(repeats):
        env.reset()
        t0 = time.perf_counter()
        run(steps)
        rates.append(steps / (time.perf_counter() - t0))
    return {"bench": "irsim", "steps": steps, "steps_per_s": rates,
            "median": statistics.median(rates), "beams": len(env.get_lidar_scan()["ranges"]),
            "moving_obstacles": len(env.dynamic_objects) - 1}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(json.dumps(timed(args.steps, args.repeats)))


if __name__ == "__main__":
    main()

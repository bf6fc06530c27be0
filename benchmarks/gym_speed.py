"""Steps per second through the gymnasium adapter: ``gym.make("navrl/A-v0")`` (one world, as an
external learner such as stable-baselines3 drives it, gymnasium's default wrappers included)
and ``gym.make_vec`` (one batched navrl step for all the worlds). Random actions, resets
included, median of the repeats. Needs the ``gym`` extra (``pip install -e '.[gym]'``).

    python benchmarks/gym_speed.py
    python benchmarks/gym_speed.py --json
"""

from __future__ import annotations

import argparse
import json

from speed_common import seconds_of, spread


def single(env_id: str, steps: int) -> float:
    import gymnasium as gym
    import numpy as np

    env = gym.make(env_id)
    env.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, 6, steps).tolist()

    def step(t: int) -> None:
        _, _, terminated, truncated, _ = env.step(actions[t])
        if terminated or truncated:
            env.reset()
    return steps / seconds_of(step, steps)


def vector(env_id: str, num_envs: int, steps: int) -> float:
    import gymnasium as gym
    import numpy as np

    env = gym.make_vec(env_id, num_envs=num_envs)
    env.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, 6, (steps, num_envs))
    # the vector env resets finished worlds itself
    return steps * num_envs / seconds_of(lambda t: env.step(actions[t]), steps)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--id", default="navrl/A-v0")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", action="store_true", help="one JSON object per line")
    args = ap.parse_args()
    import navrl.gym  # noqa: F401  (registers the ids)

    rows = []
    for num_envs, steps in ((1, 5000), (8, 2000), (64, 500)):
        runs = [single(args.id, steps) if num_envs == 1 else vector(args.id, num_envs, steps)
                for _ in range(args.repeats)]
        rate = spread(runs)
        rows.append({"bench": "gym_speed", "id": args.id,
                     "api": "make" if num_envs == 1 else "make_vec", "num_envs": num_envs,
                     "env_steps_per_s": rate["median"], "min": rate["min"],
                     "max": rate["max"]})
    for r in rows:
        if args.json:
            print(json.dumps(r))
        else:
            print(f"{r['id']:<12} {r['api']:<9} num_envs={r['num_envs']:<4} "
                  f"{r['env_steps_per_s']:>10,.0f} env-steps/s "
                  f"(min {r['min']:,.0f}, max {r['max']:,.0f})")


if __name__ == "__main__":
    main()

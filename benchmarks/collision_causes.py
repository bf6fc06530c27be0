"""Which action, in which state, ends each collision of a policy: a diagnosis for the learner.

    python benchmarks/collision_causes.py --weights worlds/weights/a-shaped.npz --profile shaped
    python benchmarks/collision_causes.py --policy potential-field --cases 500

Runs cases 0..N-1 of mission A (seed --seed) and counts collisions by (who acted: the
Safe-State rule or the policy, the zone before the step, the action).
"""

from __future__ import annotations

import argparse
import os
from collections import Counter
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    from navrl.agent.policies import make_policy
    from navrl.engine.env import VecEnv
    from navrl.spaces import ACTION_NAMES, CLASS_NAMES, COLLISION, GOAL, GOAL_NAME
    from navrl.world import load_world
    from navrl.world.profiles import PRESETS, apply_preset

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default=str(ROOT / "worlds" / "a.yaml"))
    ap.add_argument("--weights")
    ap.add_argument("--policy", default="learned")
    ap.add_argument("--profile", choices=list(PRESETS))
    ap.add_argument("--cases", type=int, default=200)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--mission", default="A")
    args = ap.parse_args()

    world = load_world(args.world)
    if args.profile:
        world = apply_preset(world, args.profile)
    policy = make_policy(args.policy, world, args.weights)
    env = VecEnv(world, min(args.cases, 500), args.seed, mission=args.mission,
                 episode_limit=args.cases)
    env.reset()
    causes: Counter = Counter()
    episodes = 0
    while env.active.any():
        zone = env.zone.copy()
        actions = policy(env)
        res = env.step(actions)
        if res.episodes is not None:
            episodes += len(res.episodes)
            for i, row in enumerate(res.episodes.rows):
                if res.episodes.outcome[i] == COLLISION:
                    a = int(actions[row])
                    who = "Safe-State rule" if a == GOAL else "policy"
                    name = GOAL_NAME if a == GOAL else ACTION_NAMES[a]
                    causes[(who, CLASS_NAMES[zone[row]], name)] += 1
    total = sum(causes.values())
    print(f"{total} collisions in {episodes} cases ({args.policy}, mission {args.mission}, "
          f"seed {args.seed})")
    print(f"{'acting':16} {'zone':5} {'action':7} {'count':>6} {'share':>6}")
    for (who, zone, name), n in causes.most_common():
        print(f"{who:16} {zone:5} {name:7} {n:6d} {100 * n / total:5.1f}%")


if __name__ == "__main__":
    main()

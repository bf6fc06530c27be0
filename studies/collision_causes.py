"""Which action, in which state, ends each collision of a policy: a diagnosis for the learner.

    python studies/collision_causes.py --weights worlds/weights/a-shaped.npz --profile shaped
    python studies/collision_causes.py --policy potential-field --cases 500
    python studies/collision_causes.py --weights worlds/weights/navigator.npz --seed 100 \\
        --mission B --cases 400 --trace 10

Runs cases 0..N-1 of one mission (seed --seed) and counts collisions by who acted (the
Safe-State rule or the policy; the navigator's network and rule are one policy), the zone
before the step, the action, and what was nearest the robot before the step: a wall, a static
obstacle or a moving one. A weights file's own settings apply (as in ``navrl eval``). For the
navigator it also counts how many actions the shield allowed before the colliding step (1: it
had refused all but one, or all and kept the roomiest), and ``--trace K`` prints each collided
case's last K steps: clearance, the nearest moving obstacle's distance, the action and the
shield's mask (F L30 L60 R30 R60 B GOAL).
"""

from __future__ import annotations

import argparse
import os
from collections import Counter

from study_common import ROOT

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def nearest_kind(lay, moving, walls, circles, boxes, row: int) -> tuple[str, float]:
    """What surface was nearest the robot of ``row`` (Sim.contact's distances): wall, static
    or moving, and its distance [m]."""
    import numpy as np

    best = ("wall", float(walls[row].min())) if walls.shape[1] else ("none", float("inf"))
    slots = np.arange(lay.motion.size)
    for idx, d in ((slots[lay.circle_slots], circles), (slots[lay.box_slots], boxes)):
        for j, k in enumerate(idx):
            if d[row, j] < best[1]:
                best = ("moving" if moving[k] else "static", float(d[row, j]))
    return best


def moving_distance(lay, moving, circles, boxes):
    """(B,) each robot's distance to the nearest moving obstacle (inf without one)."""
    import numpy as np

    slots = np.arange(lay.motion.size)
    out = np.full(circles.shape[0], np.inf)
    for idx, d in ((slots[lay.circle_slots], circles), (slots[lay.box_slots], boxes)):
        mv = moving[idx]
        if mv.any():
            out = np.minimum(out, d[:, mv].min(1))
    return out


def main() -> None:
    from navrl.agent.navigator.policy import NavPolicy
    from navrl.agent.navigator.observation import NAV_ACTIONS
    from navrl.agent.registry import make_policy
    from navrl.agent.settings import apply_weights_settings
    from navrl.agent.weights import load_weights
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
    ap.add_argument("--trace", type=int, default=0, help="print each collided case's last K "
                    "steps (the navigator)")
    args = ap.parse_args()

    world = load_world(args.world)
    if args.profile:
        world = apply_preset(world, args.profile)
    if args.weights:
        world = apply_weights_settings(world, load_weights(args.weights)[1], args.weights)
    policy = make_policy(args.policy, world, args.weights)
    nav = isinstance(policy, NavPolicy)
    env = VecEnv(world, min(args.cases, 500), args.seed, mission=args.mission,
                 episode_limit=args.cases)
    env.reset()
    lay, moving = env.sim.layout, env.sim.obstacles.moving
    causes: Counter = Counter()
    history: dict[int, list[str]] = {}
    episodes = 0
    while env.active.any():
        zone = env.zone.copy()
        actions = policy(env)
        clear, walls, circles, boxes = env.sim.contact()
        if nav:
            parts = policy.parts(env)
            mask, chosen = parts.shield.mask_for(parts.sensor), parts.sensor.prev_action
            if args.trace:
                near = moving_distance(lay, moving, circles, boxes)
                for r, key in enumerate(env.sim.keys.tolist()):
                    steps = history.setdefault(key, [])
                    steps.append(f"    clear {clear[r]:5.2f}  moving {near[r]:5.2f}  "
                                 f"{NAV_ACTIONS[chosen[r]]:4} "
                                 f"{''.join('x' if m else '.' for m in mask[r])}")
                    del steps[:-args.trace]
        keys = env.sim.keys.copy()
        res = env.step(actions)
        if res.episodes is None:
            continue
        episodes += len(res.episodes)
        for i, row in enumerate(res.episodes.rows):
            if res.episodes.outcome[i] != COLLISION:
                continue
            a = int(actions[row])
            who = "navigator" if nav else "Safe-State rule" if a == GOAL else "policy"
            name = GOAL_NAME if a == GOAL else ACTION_NAMES[a]
            kind, _ = nearest_kind(lay, moving, walls, circles, boxes, row)
            allowed = str(int(mask[row].sum())) if nav else "-"
            causes[(who, CLASS_NAMES[zone[row]], name, kind, allowed)] += 1
            if args.trace and nav:
                print(f"case {res.episodes.episode[i]}: {kind}")
                print("\n".join(history[int(keys[row])]))
    total = sum(causes.values())
    print(f"{total} collisions in {episodes} cases ({args.weights or args.policy}, mission "
          f"{args.mission}, seed {args.seed})")
    print(f"{'acting':16} {'zone':5} {'action':7} {'nearest':8} {'allowed':>7} {'count':>6} "
          f"{'share':>6}")
    for (who, zone, name, kind, allowed), n in causes.most_common():
        print(f"{who:16} {zone:5} {name:7} {kind:8} {allowed:>7} {n:6d} "
              f"{100 * n / total:5.1f}%")


if __name__ == "__main__":
    main()

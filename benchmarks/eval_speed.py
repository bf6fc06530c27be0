"""Time evaluating 1,000 episodes of worlds/a.yaml per policy at a few numbers of worlds B.

    python benchmarks/eval_speed.py [--episodes 1000] [--worlds 64,256,1000] [--json]
        [--policy random --policy goal ...] [--weights PATH] [--world worlds/a.yaml]

Prints a table (or JSON lines with policy, worlds, episodes, seconds, episodes_per_s,
env_steps, world_steps_per_s and the outcome rates). The target is 1,000 episodes in <= 10 s.
"""

from __future__ import annotations

import argparse
import json
import time

from navrl.agent.registry import baselines, make_policy
from navrl.run.evaluate import evaluate, summarize_eval
from navrl.world import load_world

from speed_common import WORLD


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default=str(WORLD))
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--worlds", default="64,256,1000", help="comma-separated B values")
    ap.add_argument("--policy", action="append", help="repeatable; default: the baselines")
    ap.add_argument("--weights", help="weights file for --policy learned")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--mission", default=None)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    world = load_world(args.world)
    names = args.policy or list(baselines())
    rows = []
    for name in names:
        policy = make_policy(name, world, args.weights)
        for b in (int(v) for v in args.worlds.split(",")):
            t0 = time.perf_counter()
            res = evaluate(world, policy, args.episodes, seed=args.seed, worlds=b,
                           mission=args.mission)
            seconds = time.perf_counter() - t0
            s = summarize_eval(res)
            row = {"policy": name, "worlds": b, "episodes": args.episodes,
                   "seconds": round(seconds, 3),
                   "episodes_per_s": round(args.episodes / seconds, 1),
                   "env_steps": res.env_steps,
                   "world_steps_per_s": round(res.env_steps / seconds),
                   "success_rate": s["success_rate"], "collision_rate": s["collision_rate"],
                   "timeout_rate": s["timeout_rate"]}
            rows.append(row)
            if args.json:
                print(json.dumps(row), flush=True)
    if not args.json:
        head = (f"{'policy':<16}{'B':>6}{'episodes':>10}{'seconds':>9}{'ep/s':>9}"
                f"{'world-steps/s':>15}{'success':>9}{'collision':>10}{'timeout':>9}")
        print(head)
        for r in rows:
            print(f"{r['policy']:<16}{r['worlds']:>6}{r['episodes']:>10}{r['seconds']:>9.2f}"
                  f"{r['episodes_per_s']:>9.1f}{r['world_steps_per_s']:>15}"
                  f"{r['success_rate']:>9.3f}{r['collision_rate']:>10.3f}"
                  f"{r['timeout_rate']:>9.3f}")


if __name__ == "__main__":
    main()

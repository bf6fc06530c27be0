"""Time evaluating 1,000 episodes of worlds/a.yaml per policy at a few numbers of worlds B.

    python benchmarks/eval_speed.py [--episodes 1000] [--worlds 64,256,1000] [--json]
        [--policy random --policy goal ...] [--weights PATH] [--world worlds/a.yaml]
        [--processes 1,2]

Prints a table (or JSON lines with policy, worlds, processes, episodes, seconds, cpu_seconds
(the CPU time of this process and its evaluation workers: on a shared machine, steadier than
the wall's), episodes_per_s, env_steps, world_steps_per_s and the outcome rates). The target
is 1,000 episodes in <= 10 s. ``--processes`` runs each row's cases in that many processes
(``navrl eval --processes``; B worlds in each), with the same outcomes.

The navigator (``--weights navigator --policy learned``, its world settings taken from the
weights as ``navrl eval`` takes them) also gets its time split by parts: the simulator's
step, then rays, sub-goals, the field's hint, measured motion, shield, forward pass and the
rest of the encoding (``speed_common.wrap_navigator``), as shares of the row's seconds (in
one process: the clock does not see the workers):

    python benchmarks/eval_speed.py --weights navigator --policy learned \
        --policy potential-field --worlds 1000 --mission A --seed 6000
"""

from __future__ import annotations

import argparse
import json
import os
import time

from navrl.agent.navigator.policy import NavPolicy
from navrl.agent.registry import baselines, make_policy
from navrl.cli.common import policy_world
from navrl.engine.env import VecEnv
from navrl.run.evaluate import evaluate, summarize_eval
from navrl.world import bundled

from speed_common import NAV_ACT_PHASES, WORLD, Clock, wrap_navigator

SPLIT = ("sim",) + NAV_ACT_PHASES


def cpu_time() -> float:
    """CPU seconds of this process and of its children that have ended (the workers)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default=str(WORLD))
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--worlds", default="64,256,1000", help="comma-separated B values")
    ap.add_argument("--policy", action="append", help="repeatable; default: the baselines")
    ap.add_argument("--weights", help="weights file for --policy learned")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--mission", default=None)
    ap.add_argument("--processes", default="1", help="comma-separated process counts")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    weights = str(bundled.weights_path(args.weights)) if args.weights else None
    names = args.policy or list(baselines())
    world = policy_world(args.world, (), None, weights, names)
    clock = Clock(SPLIT)
    wrap_navigator(clock, (NavPolicy, "q_values"))
    clock.wrap(VecEnv, "step", "sim")
    rows = []
    for name in names:
        policy = make_policy(name, world, weights)
        for b, p in ((int(v), int(q)) for v in args.worlds.split(",")
                     for q in args.processes.split(",")):
            clock.reset()
            t0, c0 = time.perf_counter(), cpu_time()
            res = evaluate(world, policy, args.episodes, seed=args.seed, worlds=b,
                           mission=args.mission, processes=p)
            seconds = time.perf_counter() - t0
            cpu = cpu_time() - c0
            s = summarize_eval(res)
            row = {"policy": name, "worlds": b, "processes": p, "episodes": args.episodes,
                   "seconds": round(seconds, 3), "cpu_seconds": round(cpu, 3),
                   "episodes_per_s": round(args.episodes / seconds, 1),
                   "env_steps": res.env_steps,
                   "world_steps_per_s": round(res.env_steps / seconds),
                   "success_rate": s["success_rate"], "collision_rate": s["collision_rate"],
                   "timeout_rate": s["timeout_rate"]}
            if isinstance(policy, NavPolicy) and p == 1:
                row["phases"] = clock.shares(seconds)
            rows.append(row)
            if args.json:
                print(json.dumps(row), flush=True)
    if not args.json:
        head = (f"{'policy':<16}{'B':>6}{'procs':>6}{'episodes':>10}{'seconds':>9}{'CPU s':>9}{'ep/s':>9}"
                f"{'world-steps/s':>15}{'success':>9}{'collision':>10}{'timeout':>9}")
        print(head)
        for r in rows:
            print(f"{r['policy']:<16}{r['worlds']:>6}{r['processes']:>6}{r['episodes']:>10}{r['seconds']:>9.2f}"
                  f"{r['cpu_seconds']:>9.2f}"
                  f"{r['episodes_per_s']:>9.1f}{r['world_steps_per_s']:>15}"
                  f"{r['success_rate']:>9.3f}{r['collision_rate']:>10.3f}"
                  f"{r['timeout_rate']:>9.3f}")
        split = [r for r in rows if "phases" in r]
        if split:
            print("\nthe navigator's seconds by part:")
            print(f"{'policy':<16}{'B':>6}" + "".join(f"{k:>10}" for k in SPLIT + ("other",)))
            for r in split:
                print(f"{r['policy']:<16}{r['worlds']:>6}"
                      + "".join(f"{100 * r['phases'][k]:>9.1f}%" for k in SPLIT + ("other",)))


if __name__ == "__main__":
    main()

"""Stable-Baselines3 DQN on a navrl world through navrl.gym, beside navrl's own learners.

Trains SB3's DQN (default hyperparameters, MlpPolicy) on the world through ``NavrlEnv`` with
the Safe-State rule inside the env (as navrl's learned policy acts), for the same number of
environment steps as a navrl training run, then evaluates it greedily on navrl's eval cases
(seed S, cases 0..N-1, one mission): case i is episode i of seed S, run here as row i of one
``NavrlVectorEnv`` reset with ``options={"episodes": range(N)}`` and read up to its first end
(identical to ``NavrlEnv.reset(seed=S, options={"episode": i})``, see tests/test_gym.py).
navrl's trained runs (``--navrl-run DIR``) and baselines are evaluated with
``navrl.run.evaluate`` on the same cases. Prints one Markdown table.

Needs ``pip install stable-baselines3 torch==2.13.0`` (the CPU wheel) besides navrl[gym];
not run in CI. Example (a navrl run folder from ``navrl train worlds/a.yaml --out runs/a``)::

    nice -n 10 python studies/sb3_baseline.py worlds/a.yaml --navrl-run runs/a --cases 100
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

DEFAULT_STEPS = 200_000  # about what `navrl train worlds/a.yaml` steps (195 504 for seed 0)


def run_budget(run_dir: Path) -> tuple[int, float | None]:
    """(world-steps, training wall time [s]) of a navrl run folder."""
    summary = json.loads((run_dir / "summary.json").read_text())
    steps = int(summary["env_steps"])  # world-steps, all worlds counted
    elapsed = summary.get("elapsed_s")
    timing = run_dir / "timing.json"
    if timing.exists():
        elapsed = json.loads(timing.read_text()).get("elapsed_s", elapsed)
    return steps, elapsed


def evaluate_sb3(model, world, cases: int, seed: int, mission: str) -> dict:
    """Greedy SB3 policy on cases 0..cases-1; outcome counts, SPL and wall time."""
    from navrl.gym import NavrlVectorEnv

    t0 = time.perf_counter()
    venv = NavrlVectorEnv(world, cases, mission=mission, safe_state_rule=True)
    obs, _ = venv.reset(seed=seed, options={"episodes": np.arange(cases)})
    outcome = np.full(cases, None, dtype=object)
    spl = np.zeros(cases)
    while (outcome == None).any():  # noqa: E711 (object array)
        actions, _ = model.predict(obs, deterministic=True)
        obs, _, _, _, info = venv.step(actions)
        if "final_info" not in info:
            continue
        final = info["final_info"]
        for i in np.flatnonzero(info["_final_info"]):
            if outcome[i] is not None or final["episode_index"][i] != i:
                continue  # a row's later episodes are not cases
            outcome[i] = final["outcome"][i]
            stats = final["episode_stats"]
            opt, path = stats["optimal_length"][i], stats["path_length"][i]
            spl[i] = opt / max(path, opt) if outcome[i] == "success" else 0.0
    rates = {k: float((outcome == k).mean()) for k in ("success", "collision", "timeout")}
    return {**rates, "spl": float(spl.mean()), "eval_s": time.perf_counter() - t0}


def evaluate_navrl(world, policy, cases: int, seed: int, mission: str) -> dict:
    from navrl.run.evaluate import evaluate, summarize_eval

    s = summarize_eval(evaluate(world, policy, cases, seed=seed, mission=mission))
    return {"success": s["success_rate"], "collision": s["collision_rate"],
            "timeout": s["timeout_rate"], "spl": s["spl"], "eval_s": s["elapsed_s"]}


def fmt(x, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("world", nargs="?", default="worlds/a.yaml")
    ap.add_argument("--steps", type=int, help="SB3 environment steps (default: the first "
                    f"--navrl-run's world-steps, else {DEFAULT_STEPS})")
    ap.add_argument("--navrl-run", type=Path, action="append", default=[],
                    help="navrl run folder (weights.npz, summary.json) to show beside SB3")
    ap.add_argument("--baselines", default="goal,potential-field",
                    help="navrl baselines to show too (comma list, '' for none)")
    ap.add_argument("--seed", type=int, default=0, help="SB3 training seed (also its env's)")
    ap.add_argument("--eval-seed", type=int, default=0, help="navrl eval --seed")
    ap.add_argument("--cases", type=int, default=100, help="navrl eval --episodes")
    ap.add_argument("--mission", default="A", help="mission of every eval case")
    ap.add_argument("--save", type=Path, help="save the SB3 model here (.zip)")
    args = ap.parse_args(argv)

    try:
        from stable_baselines3 import DQN
    except ImportError:
        print("needs stable-baselines3 and torch: pip install stable-baselines3 "
              "torch==2.13.0", file=sys.stderr)
        return 2
    import torch

    from navrl.agent.registry import make_policy
    from navrl.gym import NavrlEnv
    from navrl.world import load_world

    torch.set_num_threads(1)
    world = load_world(args.world)
    budget = args.steps
    if budget is None:
        budget = run_budget(args.navrl_run[0])[0] if args.navrl_run else DEFAULT_STEPS

    # SB3: train through the adapter (the world's own mission schedule, as navrl train)
    env = NavrlEnv(world, safe_state_rule=True)
    model = DQN("MlpPolicy", env, seed=args.seed, verbose=0, device="cpu")
    t0 = time.perf_counter()
    model.learn(total_timesteps=budget)
    train_s = time.perf_counter() - t0
    if args.save:
        model.save(args.save)
    rows = [("SB3 DQN (MlpPolicy 64x64, defaults)", budget, train_s,
             evaluate_sb3(model, world, args.cases, args.eval_seed, args.mission))]

    for run in args.navrl_run:
        steps, elapsed = run_budget(run)
        profile = json.loads((run / "summary.json").read_text()).get("profile", "?")
        policy = make_policy("learned", world, run / "weights.npz")
        rows.append((f"navrl {profile} ({run})", steps, elapsed,
                     evaluate_navrl(world, policy, args.cases, args.eval_seed, args.mission)))
    for name in filter(None, args.baselines.split(",")):
        rows.append((f"navrl baseline: {name}", 0, None,
                     evaluate_navrl(world, make_policy(name, world), args.cases,
                                    args.eval_seed, args.mission)))

    print(f"world {args.world}, mission {args.mission}, eval seed {args.eval_seed}, "
          f"cases 0..{args.cases - 1}; SB3 seed {args.seed}, torch {torch.__version__}\n")
    print("| policy | train env steps | success | collision | timeout | SPL | train wall [s] "
          "| eval wall [s] |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for name, steps, train, r in rows:
        print(f"| {name} | {steps:,} | {r['success']:.2f} | {r['collision']:.2f} | "
              f"{r['timeout']:.2f} | {r['spl']:.3f} | {fmt(train, '.1f')} | "
              f"{r['eval_s']:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())

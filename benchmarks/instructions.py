"""Instructions per env-step of VecEnv.step, counted by valgrind's callgrind: deterministic where
wall time on a shared machine is not, so two versions of the code can be compared exactly.

Runs the same stepping loop for ``--from`` and for ``--to`` steps (random actions, seed 0,
resets included) under ``valgrind --tool=callgrind`` and divides the difference of the two
totals by the env-steps between them, so start-up and warm-up cancel out. Needs valgrind on
the PATH (it is not a Python package); slow: about a minute per configuration at B = 1,024.

    python benchmarks/instructions.py                                  # a.yaml, B = 1 and 1,024
    python benchmarks/instructions.py --worlds 1 --engine batched      # one world, NumPy engine
    python benchmarks/instructions.py --world worlds/anchor.yaml --json
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

from speed_common import WORLD


def loop(world: str, worlds: int, steps: int, engine: str) -> None:
    """The measured loop (run inside valgrind)."""
    import numpy as np

    from navrl.engine.env import VecEnv
    from navrl.world import load_world

    env = VecEnv(load_world(world), worlds, seed=0, engine=engine)
    env.reset()
    actions = np.random.default_rng(0).integers(0, 6, (steps, worlds))
    for a in actions:
        env.step(a)


def collected(world: str, worlds: int, steps: int, engine: str) -> int:
    cmd = ["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", sys.executable,
           __file__, "--loop", world, str(worlds), str(steps), engine]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stderr
    return int(re.search(r"Collected : (\d+)", out).group(1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default=str(WORLD))
    ap.add_argument("--worlds", type=int, action="append", help="B (repeatable; default 1 "
                    "and 1024)")
    ap.add_argument("--engine", default="auto", choices=("auto", "batched", "single"))
    ap.add_argument("--from", dest="start", type=int, default=None,
                    help="steps of the shorter run (default: 200 at B = 1, 60 otherwise)")
    ap.add_argument("--to", dest="stop", type=int, default=None,
                    help="steps of the longer run (default: 1,200 at B = 1, 160 otherwise)")
    ap.add_argument("--json", action="store_true", help="one JSON object per line")
    ap.add_argument("--loop", nargs=4, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.loop:
        world, worlds, steps, engine = args.loop
        loop(world, int(worlds), int(steps), engine)
        return
    if shutil.which("valgrind") is None:
        sys.exit("valgrind is not installed (e.g. apt install valgrind): nothing to count")
    for b in args.worlds or [1, 1024]:
        lo = args.start if args.start is not None else (200 if b == 1 else 60)
        hi = args.stop if args.stop is not None else (1200 if b == 1 else 160)
        per = (collected(args.world, b, hi, args.engine)
               - collected(args.world, b, lo, args.engine)) / ((hi - lo) * b)
        row = {"bench": "instructions", "world": Path(args.world).name, "worlds": b,
               "engine": args.engine, "steps": [lo, hi], "instructions_per_env_step": per}
        if args.json:
            print(json.dumps(row))
        else:
            print(f"{row['world']:<12} B={b:<5} engine={args.engine:<8} "
                  f"{per:>12,.0f} instructions per env-step (steps {lo} -> {hi})")


if __name__ == "__main__":
    main()

"""A trained navigator's weights evaluated with some of its settings changed: a quick look at
an evaluation-time change (the guide, the shield's margin) before training with it.

    python studies/navigator_variants.py --weights worlds/weights/navigator.npz \\
        --vary guide=false,true --world a --mission B --cases 60
    python studies/navigator_variants.py --weights runs/nav/best.npz \\
        --vary margin=0.15,0.2,0.25 --mission A --mission B --cases 200

Use validation case seeds only (the default, 100): the report seed is 6000. Prints one line per
setting, world and mission: success, collision and timeout rates.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def parse_vary(items: list[str]) -> list[tuple[str, list[str]]]:
    out = []
    for item in items:
        key, _, values = item.partition("=")
        out.append((key, values.split(",")))
    return out


def typed(cfg, key: str, text: str):
    current = getattr(cfg, key)
    if text.lower() in ("none", "null"):
        return None
    if current is None:  # an optional number (static_margin)
        return float(text)
    if isinstance(current, bool):
        return text.lower() in ("1", "true", "yes")
    return type(current)(text)


def main() -> None:
    import numpy as np

    from navrl.agent.navigator.policy import NavPolicy
    from navrl.run.evaluate import evaluate
    from navrl.world import load_world
    from navrl.world.bundled import world_path

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--weights", required=True)
    ap.add_argument("--vary", action="append", default=[], metavar="KEY=V1,V2",
                    help="a navigator setting and its values (repeatable: crossed)")
    ap.add_argument("--world", action="append", default=[])
    ap.add_argument("--mission", action="append", default=[])
    ap.add_argument("--cases", type=int, default=200)
    ap.add_argument("--seed", type=int, default=100)
    args = ap.parse_args()

    base = NavPolicy.load(args.weights)
    vary = parse_vary(args.vary)
    for world_name in args.world or ["a"]:
        world = load_world(world_path(world_name))
        for values in itertools.product(*[v for _, v in vary]):
            change = {k: typed(base.cfg, k, v) for (k, _), v in zip(vary, values)}
            cfg = dataclasses.replace(base.cfg, **change)
            for mission in args.mission or [None]:
                policy = NavPolicy(base.params, base.activation, cfg, base.hybrid)
                t = time.perf_counter()
                rec = evaluate(world, policy, args.cases, seed=args.seed,
                               worlds=min(args.cases, 100), mission=mission).records
                rate = np.bincount(rec.outcome, minlength=4) / args.cases
                print(f"{world_name} mission {mission or '-'} {change}: success {rate[1]:.3f} "
                      f"collision {rate[2]:.3f} timeout {rate[3]:.3f} "
                      f"({time.perf_counter() - t:.0f} s)", flush=True)


if __name__ == "__main__":
    main()

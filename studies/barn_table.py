"""docs/results.md's "BARN-like worlds" part: the navigator (three training seeds) and DWA on
300 generated clutter worlds, one run each, as BARN counts its benchmark.

    python studies/barn_table.py             # needs studies/maps_table.py's seeds
    python studies/barn_table.py --print     # print the part instead of writing it

The worlds are ``python studies/barn_worlds.py runs/barn-heldout --seeds 6000-6299`` (30 x 30
cells of 0.15 m, fill 0.5, two rounds of smoothing: the script's defaults), seeds no study
trains or tunes on. A world whose way across is too narrow for the robot's radius is refused
by ``load_world`` and counted apart, for every policy alike. Each world is one case (case
seed 6000, case 0): the clutter stands still, so a case differs from another only by the
sensors' noise. The "escape near motion" rows are the same networks with the shield's escape
preference only within 1 m of a hit off the map (studies/maps_table.py says how).
"""

from __future__ import annotations

import statistics
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor

from maps_table import ESCAPE_RANGE, escape_variant, networks
from study_common import ROOT, pct, section_main

from navrl.agent.registry import make_policy
from navrl.cli.common import policy_world
from navrl.errors import NavrlError
from navrl.run.evaluate import evaluate
from navrl.spaces import COLLISION, SUCCESS
from navrl.world.loader import load_world
from navrl.world.tour import tour_length

BEGIN = "<!-- barn: written by studies/barn_table.py -->"
END = "<!-- /barn -->"
SEEDS = range(6000, 6300)
FOLDER = ROOT / "runs" / "barn-heldout"
CASE_SEED = 6000


def worlds() -> list[str]:
    """The world files, written first where missing."""
    files = [FOLDER / f"barn{s:04d}.yaml" for s in SEEDS]
    if not all(f.is_file() for f in files):
        subprocess.run([sys.executable, str(ROOT / "studies" / "barn_worlds.py"), str(FOLDER),
                        "--seeds", f"{SEEDS[0]}-{SEEDS[-1]}"], check=True)
    return [str(f) for f in files]


def crossable(world_file: str) -> bool:
    """Whether the world's way across is wide enough for the robot (its tour has a length)."""
    try:
        world = load_world(world_file)
        for m in world.missions:
            tour_length(world, m.name)
    except NavrlError:
        return False
    return True


def outcome(world_file: str, policy: str, weights: str | None) -> str:
    """'success', 'collision' or 'timeout' of the world's one case ('first step' for a
    collision on its first step)."""
    world = policy_world(world_file, (), None, weights, [policy])
    records = evaluate(world, make_policy(policy, world, weights), 1, CASE_SEED,
                       worlds=1).records
    if records.outcome[0] == COLLISION:
        return "first step" if records.steps[0] <= 1 else "collision"
    return "success" if records.outcome[0] == SUCCESS else "timeout"


def section() -> str:
    files = worlds()
    nets = networks()
    runs = {f"navigator seed {s}": ("learned", w) for s, w in nets.items()}
    runs.update({f"navigator seed {s}, escape near motion ({ESCAPE_RANGE:g} m)":
                 ("learned", escape_variant(w, s)) for s, w in nets.items()})
    runs["dwa"] = ("dwa", None)
    ok = [f for f in files if crossable(f)]
    with ProcessPoolExecutor(2) as pool:  # one world a core
        jobs = {name: [pool.submit(outcome, f, p, w) for f in ok]
                for name, (p, w) in runs.items()}
        got = {name: [j.result() for j in js] for name, js in jobs.items()}
    n = len(ok)
    lines = [BEGIN, "",
             f"{len(files)} worlds (seeds {SEEDS[0]}-{SEEDS[-1]}), {n} of which have a way "
             "across wide enough for the robot; one case each (case seed "
             f"{CASE_SEED}).", "",
             "| policy | success | collision | of which on the first step | timeout |",
             "|---|---|---|---|---|"]
    rates = {}
    for name in runs:
        out = got[name]
        first = out.count("first step") / max(n, 1)
        r = [out.count(k) / max(n, 1) for k in ("success", "collision", "timeout")]
        r[1] += first
        rates[name] = r
        lines.append(f"| {name} | {pct(r[0])} | {pct(r[1])} | {pct(first)} | {pct(r[2])} |")
    nav = [rates[k][0] for k in rates if k.startswith("navigator") and "escape" not in k]
    near = [rates[k][0] for k in rates if "escape" in k]
    lines += ["", f"The navigator's mean success over its seeds: {pct(statistics.fmean(nav))} "
              f"(worst seed {pct(min(nav))}); with the escape preference near motion only: "
              f"{pct(statistics.fmean(near))} (worst seed {pct(min(near))}); DWA's: "
              f"{pct(rates['dwa'][0])}.", "",
              "    python studies/barn_worlds.py runs/barn-heldout --seeds 6000-6299",
              "    navrl eval runs/barn-heldout/barnSEED.yaml --weights W --policy learned "
              "--episodes 1 --seed 6000", "", END]
    return "\n".join(lines)


def main() -> None:
    section_main(__doc__, section, BEGIN, END, "BARN-like")


if __name__ == "__main__":
    main()
